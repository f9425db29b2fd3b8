"""MHT track-segment association: identities kept across occlusions and out-of-view gaps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from navkit.tracking import kalman
from navkit.tracking.base import make_tracker
from navkit.tracking.segment_association import segment_association

DT = 0.05


def walk(streams, tracker, frames, gap, sensor=lambda k: (0.0, 0.0, 0.0), fov=2 * math.pi,
         start=(-4.0, 2.0), vel=(1.0, 0.0), noise=0.05, seed=0):
    """One person walking at ``vel`` [m/s]; detected except in the frames of ``gap``.

    Returns the output ids of every frame."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(frames):
        t = k * DT
        pos = np.array(start) + np.array(vel) * t
        pts = [] if k in gap else [pos + rng.normal(0.0, noise, 2)]
        det = streams.frame(pts, t, noise, sensor=sensor(k), fov=fov, range_max=30.0)
        out.append(tracker.update(det, t).ids.tolist())
    return out


@pytest.mark.parametrize("gap_s", [2.0, 3.0])
def test_person_hidden_in_view_keeps_its_id(streams, gap_s):
    """Hidden (in the footprint, no detections) long enough for its track to be deleted."""
    gap = range(60, 60 + int(gap_s / DT))
    ids = {name: walk(streams, make_tracker(name), 60 + len(gap) + 40, gap)
           for name in ("mht", "gnn")}
    for name, seq in ids.items():
        before, after = seq[59], seq[-1]
        assert len(before) == 1 and len(after) == 1
        assert any(frame == [] for frame in seq[60:60 + len(gap)]), f"{name} never lost it"
    assert ids["mht"][-1] == ids["mht"][59]
    assert ids["gnn"][-1] != ids["gnn"][59]


def test_person_out_of_view_keeps_its_id(streams):
    """The sensor turns away for 4 s (the track coasts without penalty until ``max_coast``
    deletes it), then back."""
    away = range(60, 140)

    def sensor(k):
        return (0.0, 0.0, math.pi if k in away else 0.0)

    seqs = {name: walk(streams, make_tracker(name), 180, away, sensor=sensor,
                       fov=math.radians(90), start=(4.0, -1.0), vel=(0.3, 0.3))
            for name in ("mht", "gnn")}
    for seq in seqs.values():
        assert len(seq[59]) == 1 and len(seq[-1]) == 1
        assert any(frame == [] for frame in seq[60:140])
    assert seqs["mht"][-1] == seqs["mht"][59]
    assert seqs["gnn"][-1] != seqs["gnn"][59]


def test_someone_else_far_away_gets_a_new_id(streams):
    """A track appearing far from where the lost one can be is a new person."""
    tracker = make_tracker("mht")
    first = walk(streams, tracker, 60, set())
    rng = np.random.default_rng(1)
    last = []
    for k in range(60, 160):
        t = k * DT
        pts = [] if k < 100 else [np.array([8.0, -6.0]) + rng.normal(0.0, 0.05, 2)]
        last = tracker.update(streams.frame(pts, t, 0.05, range_max=30.0), t).ids.tolist()
    assert len(first[-1]) == 1 and len(last) == 1
    assert last != first[-1]


def test_reid_window_zero_shows_tree_ids(streams):
    stream = streams.crowd(seed=3, n=8, steps=100, clutter=2.0, p_detect=0.6)
    tracker = make_tracker("mht", reid_window=0)
    for det in stream.detections:
        tracks = tracker.update(det, det.time)
        best = tracker.hypotheses[0][1]
        assert set(tracks.ids.tolist()) <= set(best.tolist())


def test_ids_stay_unique_with_reidentification(streams):
    stream = streams.crowd(seed=5, n=12, steps=200, clutter=3.0, p_detect=0.5, noise=0.2,
                           size=10.0)
    tracker = make_tracker("mht")
    for det in stream.detections:
        ids = tracker.update(det, det.time).ids.tolist()
        assert len(set(ids)) == len(ids)


def _state(x, y, vx, vy, pos_std=0.1, vel_std=0.2):
    return (np.array([x, y, vx, vy], dtype=float),
            np.diag([pos_std ** 2, pos_std ** 2, vel_std ** 2, vel_std ** 2]))


def test_segment_association_pairs_by_predicted_state():
    gate = float(chi2.ppf(0.999, df=4))
    # Two people lost 1 s ago at the same spot, walking apart; the young tracks are where
    # each one's constant-velocity prediction puts it, listed in the other order.
    lost = [_state(0.0, 0.0, 1.0, 0.0), _state(0.0, 0.0, -1.0, 0.0)]
    new = [_state(-1.0, 0.0, -1.0, 0.0, vel_std=0.5), _state(1.0, 0.0, 1.0, 0.0, vel_std=0.5),
           _state(6.0, 6.0, 0.0, 1.0, vel_std=0.5)]
    lx, lP = np.array([s[0] for s in lost]), np.array([s[1] for s in lost])
    nx, nP = np.array([s[0] for s in new]), np.array([s[1] for s in new])
    rows, cols = segment_association(nx, nP, lx, lP, np.array([1.0, 1.0]), 1.0, gate,
                                     math.log(3e-3), 1.0)
    assert dict(zip(rows.tolist(), cols.tolist(), strict=True)) == {0: 1, 1: 0}


def test_segment_association_weakens_with_time():
    """The same offset is a continuation after a short gap and a new person once the lost
    segment's prediction has spread over many square metres."""
    gate = float(chi2.ppf(0.999, df=4))
    lx, lP = _state(0.0, 0.0, 1.0, 0.0)
    nx, nP = _state(2.5, 0.5, 1.0, 0.0, vel_std=0.5)
    args = (nx[None], nP[None], lx[None], lP[None])
    short, _ = segment_association(*args, np.array([2.0]), 1.0, gate, math.log(3e-3), 1.0)
    long_, _ = segment_association(*args, np.array([15.0]), 1.0, gate, math.log(3e-3), 1.0)
    assert short.tolist() == [0] and long_.tolist() == []
    # Consistent with the filter: the prediction is kalman.predict's.
    xp, _ = kalman.predict(lx[None], lP[None], 2.0, 1.0)
    assert xp[0, 0] == pytest.approx(2.0)
