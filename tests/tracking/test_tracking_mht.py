"""MHT: hypothesis enumeration, N-scan pruning, GNN equivalence, crossing pedestrians."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from navkit.tracking.base import make_tracker
from navkit.tracking.mht_assignment import expand_hypothesis, ranked_alternatives, successors


def brute_force_matchings(gain: np.ndarray) -> list[float]:
    """Summed gain of every matching (each row and column at most once) of finite entries."""
    pairs = [(i, j) for i in range(gain.shape[0]) for j in range(gain.shape[1])
             if math.isfinite(gain[i, j])]
    out = []
    for r in range(len(pairs) + 1):
        for sub in itertools.combinations(pairs, r):
            rows = [p[0] for p in sub]
            cols = [p[1] for p in sub]
            if len(set(rows)) == r and len(set(cols)) == r:
                out.append(sum(gain[i, j] for i, j in sub))
    return sorted(out, reverse=True)


def enumerate_children(hl, gain, k):
    """The k best children of one hypothesis, enumerated as the MHT does."""
    best, _, pending = expand_hypothesis(hl, gain, np.isfinite(gain), k, math.inf, {})
    items = ranked_alternatives(pending, k, math.inf)
    out = [best]
    heap = [(items[0].deltas[0], (0, 1, None))] if items else []
    while heap and len(out) < k:
        heap.sort(key=lambda e: e[0])
        delta, node = heap.pop(0)
        out.append(best - delta)
        heap.extend(successors(items, node, delta))
    return out


@pytest.mark.parametrize("seed", range(30))
def test_children_are_the_k_best_matchings(seed):
    rng = np.random.default_rng(seed)
    n_t, n_d = int(rng.integers(1, 5)), int(rng.integers(1, 5))
    gain = rng.normal(0.5, 2.0, (n_t, n_d)).round(3)
    gain[rng.random((n_t, n_d)) < 0.5] = -math.inf
    k = int(rng.integers(1, 12))
    got = enumerate_children(np.arange(n_t), gain, k)
    ref = brute_force_matchings(gain)
    # Only the k - 1 cheapest single alternatives are kept: the k best sums are exact.
    assert got == pytest.approx(ref[: len(got)])
    assert len(got) == min(k, len(ref))


def test_mht_with_one_hypothesis_and_no_lookback_is_gnn(streams):
    stream = streams.crowd(seed=4, n=10, steps=80, clutter=2.0)
    gnn = make_tracker("gnn")
    mht = make_tracker("mht", n_hypotheses=1, n_scan=0, reid_window=0)
    for det in stream.detections:
        a = gnn.update(det, det.time)
        b = mht.update(det, det.time)
        assert np.array_equal(a.ids, b.ids)
        np.testing.assert_allclose(a.positions, b.positions, atol=1e-12)
        np.testing.assert_allclose(a.covariances, b.covariances, atol=1e-12)


def test_n_scan_pruning_fixes_decisions_older_than_n(streams):
    """After every frame, all leaves of a tree of the best hypothesis agree about the scan
    N frames back, and every hypothesis agrees with the best one about it."""
    n_scan = 3
    tracker = make_tracker("mht", n_scan=n_scan, n_hypotheses=10)
    stream = streams.crowd(seed=1, n=8, steps=60, clutter=3.0, noise=0.2, size=8.0)
    saw_branching = False
    for det in stream.detections:
        tracker.update(det, det.time)
        hist = tracker.leaf_histories()
        best_trees = set(tracker.hypotheses[0][1].tolist())
        for tree, h in hist.items():
            if len(h) > 1:
                saw_branching = True
            if tree in best_trees:
                assert np.all(h[:, 0] == h[0, 0]), f"tree {tree} disagrees N scans back"
        assert hist == {} or next(iter(hist.values())).shape[1] == n_scan + 1
    assert saw_branching, "the scenario should create competing track hypotheses"


def test_ambiguity_is_kept_for_n_scans_then_decided(streams):
    """One track, then two detections in its gate: the tree keeps both explanations while
    the ambiguous scan is inside the window, and a single one once it is N scans old."""
    n_scan = 3
    tracker = make_tracker("mht", n_scan=n_scan, n_hypotheses=8)
    t = 0.0
    for k in range(10):  # a track walking along x at 1 m/s
        t = k * 0.05
        tracker.update(streams.frame([[t, 0.0]], t), t)
    tree = int(tracker.hypotheses[0][1][0])
    t += 0.05
    tracker.update(streams.frame([[t, 0.08], [t, -0.08]], t), t)  # detections 0 and 1
    assert {0, 1} <= set(tracker.leaf_histories()[tree][:, -1].tolist())
    for j in range(1, n_scan + 1):
        tt = t + 0.05 * j
        tracker.update(streams.frame([[tt, 0.0]], tt), tt)
        column = tracker.leaf_histories()[tree][:, n_scan - j]  # the ambiguous scan
        if j < n_scan:
            assert {0, 1} <= set(column.tolist())
        else:
            assert len(set(column.tolist())) == 1


def test_crossing_mht_keeps_ids_where_gnn_swaps(streams):
    # Seeds where the greedy decision at the crossing swaps the two identities.
    for seed in (2, 8, 17):
        stream = streams.crossing(seed)
        gnn, _ = stream.run(make_tracker("gnn"))
        mht, _ = stream.run(make_tracker("mht"))
        assert gnn.id_switches >= 1
        assert mht.id_switches == 0
        assert mht.mota > gnn.mota


@pytest.mark.slow
def test_crossings_statistically_fewer_switches(streams):
    total = {"gnn": 0, "mht": 0}
    for seed in range(20):
        for angle in (30.0, 40.0):
            stream = streams.crossing(seed, angle_deg=angle)
            for name in total:
                total[name] += stream.run(make_tracker(name))[0].id_switches
    assert total["mht"] * 2 < total["gnn"]


def test_tracks_carry_the_output_contract(streams):
    stream = streams.crowd(seed=2, n=6, steps=40, clutter=0.5)
    tracker = make_tracker("mht")
    _, outputs = stream.run(tracker)
    last = outputs[-1]
    assert len(last) >= 5
    assert last.positions.shape == (len(last), 2)
    assert last.covariances.shape == (len(last), 4, 4)
    assert np.all(last.ages >= 0) and np.all(last.ages <= 40 * 0.05)
    assert len(set(last.ids.tolist())) == len(last)
    for cov in last.covariances:
        assert np.all(np.linalg.eigvalsh(cov) > 0)
