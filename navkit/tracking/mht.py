"""Multiple hypothesis tracker: track trees, k best global hypotheses, N-scan pruning.

Sources:

* D. B. Reid, "An algorithm for tracking multiple targets", IEEE Trans. Automatic Control
  24(6), 1979: hypotheses over measurement-to-target assignments, scored by likelihood.
* S. S. Blackman, "Multiple hypothesis tracking for multiple target tracking", IEEE AES
  Magazine 19(1), 2004: the track-oriented formulation, log-likelihood-ratio track scores,
  tentative/confirmed/deleted track states, N-scan pruning.
* C. Kim, F. Li, A. Ciptadi & J. M. Rehg, "Multiple hypothesis tracking revisited", ICCV
  2015: one track tree per target whose leaves are that target's track hypotheses, pruned
  N scans back to the branch of the best global hypothesis.
* I. J. Cox & S. L. Hingorani, "An efficient implementation of Reid's multiple hypothesis
  tracking algorithm and its evaluation for the purpose of visual tracking", IEEE PAMI
  18(2), 1996: the k best global hypotheses of a scan are found, per parent hypothesis,
  with Murty's ranked assignments (:mod:`navkit.tracking.murty`).
* S. J. Yeom, T. Kirubarajan & Y. Bar-Shalom, "Track segment association, fine-step IMM and
  initialization with Doppler for improved track performance", IEEE Trans. AES 40(1), 2004:
  terminated track segments predicted forward and associated with young tracks.

How one frame is processed:

1. Every leaf (track hypothesis) of every tree is predicted with the batched
   constant-velocity filter and gated against every detection (chi-square gate).
2. For each parent global hypothesis, in order of decreasing score, the assignment of its
   tracks to the detections is split into independent components of the gating graph. A
   component with one gated pair has two solutions (update, or miss plus new track), a star
   (one track or one detection) is ranked directly, and other components are ranked with
   Murty's algorithm, down to ``hypothesis_drop`` below their best. One lazy best-first
   enumeration over the combinations of component solutions of all parents yields the k best
   children, which become the new global hypotheses. A detection that a child
   leaves unassigned starts a new tree (a tentative track), shared by all children that
   leave it unassigned; a leaf that several children extend the same way is created once.
3. Scores are log-likelihood ratios (:class:`navkit.tracking.base.TrackScorer`); a global
   hypothesis scores the sum of its increments.
4. N-scan pruning: the decisions of the scan N frames back are fixed to those of the best
   hypothesis. A leaf whose tree took a different decision then, or which claims a detection
   of that scan that the best hypothesis gave to another tree, is pruned together with every
   global hypothesis that holds it. Hypotheses scoring ``hypothesis_drop`` below the best
   are dropped; leaves no hypothesis holds are discarded.
5. Tracks are deleted by the shared rules; the output is the confirmed tracks of the best
   hypothesis, with the tree id as track id unless the tree continues a lost identity:
6. Track-segment association (``reid_window`` > 0): a shown track that leaves the output
   stays a lost segment for ``reid_window`` seconds; a tree shown for the first time takes
   over the identity of the lost segment its state fits best, by a track-to-track
   likelihood-ratio test (:func:`~navkit.tracking.segment_association.segment_association`).

The hot path is batched: one predict, one gating kernel and one batched update per frame
over all leaves, whatever the number of hypotheses; only components with two or more
tracks and detections go through Murty.

This module holds the tracker: the leaves of every tree, the frame's steps and the track
management (growth, pruning, deletion, output identities). Step 2's assignment of one
hypothesis is :mod:`navkit.tracking.mht_assignment`, step 6's test
:mod:`navkit.tracking.segment_association`.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
from pydantic import Field
from scipy.stats import chi2

from navkit.contract import Tracks
from navkit.sensors.detector import Detections
from navkit.tracking import kalman
from navkit.tracking.base import Tracker, TrackerConfig, TrackScorer, make_tracks
from navkit.tracking.mht_assignment import expand_hypothesis, ranked_alternatives, successors
from navkit.tracking.segment_association import segment_association

UNBORN = -2  # history entry of a scan before the tree existed


class MHTConfig(TrackerConfig):
    """:class:`TrackerConfig` plus the hypothesis management of the MHT."""

    n_hypotheses: int = Field(8, ge=1, le=1000, description="global hypotheses kept (k)")
    n_scan: int = Field(10, ge=0, le=100, description="decisions older than this many frames "
                                                      "are fixed (N-scan pruning) [frames]")
    hypothesis_drop: float = Field(12.0, gt=0, description="global hypotheses scoring this "
                                   "far below the best are dropped [LLR]")
    reid_window: float = Field(8.0, ge=0, description="a confirmed track that leaves the "
                               "output stays this long a candidate for track-segment "
                               "association with a new track; 0 disables it [s]")
    reid_density: float = Field(3e-2, gt=0, description="density of a new target's position "
                                "against which the continuation of a lost track is weighed "
                                "(larger: stricter re-identification) [1/m^2]")


@njit(cache=True)
def _child_leaves(parent: np.ndarray, choice: np.ndarray, sizes: np.ndarray, m: int):
    """Deduplicate the extensions chosen by the children of one frame.

    Child c holds ``sizes[c]`` consecutive entries of ``parent`` (leaf) and ``choice``
    (detection or MISS). Returns the distinct extensions ``u_par``, ``u_choice`` (sorted by
    parent leaf, then choice), the detections that start a tree (unassigned in some child),
    and each child's new leaves as ``flat[offsets[c]:offsets[c + 1]]``: its extensions, then
    the trees of the detections it leaves unassigned (new leaves ``len(u_par) + rank``). Both
    parts come out sorted, since parents are listed in increasing order.
    """
    n = parent.shape[0]
    n_child = sizes.shape[0]
    keys = parent * (m + 1) + choice + 1
    order = np.argsort(keys)
    inv = np.empty(n, dtype=np.int64)
    u_key = np.empty(n, dtype=np.int64)
    n_u = 0
    for idx in order:
        if n_u == 0 or keys[idx] != u_key[n_u - 1]:
            u_key[n_u] = keys[idx]
            n_u += 1
        inv[idx] = n_u - 1
    u_par = u_key[:n_u] // (m + 1)
    u_choice = u_key[:n_u] % (m + 1) - 1
    start = np.zeros(n_child + 1, dtype=np.int64)
    for c in range(n_child):
        start[c + 1] = start[c] + sizes[c]
    assigned = np.zeros((n_child, m), dtype=np.bool_)
    for c in range(n_child):
        for e in range(start[c], start[c + 1]):
            if choice[e] >= 0:
                assigned[c, choice[e]] = True
    births = np.empty(m, dtype=np.int64)
    birth_leaf = np.full(m, -1, dtype=np.int64)
    n_b = 0
    for j in range(m):
        for c in range(n_child):
            if not assigned[c, j]:
                birth_leaf[j] = n_u + n_b
                births[n_b] = j
                n_b += 1
                break
    offsets = np.zeros(n_child + 1, dtype=np.int64)
    for c in range(n_child):
        unassigned = 0
        for j in range(m):
            if not assigned[c, j]:
                unassigned += 1
        offsets[c + 1] = offsets[c] + sizes[c] + unassigned
    flat = np.empty(offsets[n_child], dtype=np.int64)
    for c in range(n_child):
        w = offsets[c]
        for e in range(start[c], start[c + 1]):
            flat[w] = inv[e]
            w += 1
        for j in range(m):
            if not assigned[c, j]:
                flat[w] = birth_leaf[j]
                w += 1
    return u_par, u_choice, births[:n_b], flat, offsets


class _Leaves:
    """Every track hypothesis (leaf) of every tree, packed into two tables so that gathering,
    extending and compacting leaves take a few array operations.

    ``f`` (L, 24) floats: state (x, y, vx, vy), covariance (16, row-major), score, peak
    score [LLR], time of the last detection and birth time of the tree [s]. ``i`` (L, 2 + H)
    ints: tree id, confirmed flag, and the detection history of the last H = n_scan + 1
    frames, oldest first (detection index, MISS or UNBORN).
    """

    X, COV, SCORE, PEAK, LAST_HIT, BORN = slice(0, 4), slice(4, 20), 20, 21, 22, 23
    TREE, CONFIRMED, HIST = 0, 1, 2

    def __init__(self, f: np.ndarray, i: np.ndarray):
        self.f = f
        self.i = i

    @classmethod
    def empty(cls, n_hist: int) -> _Leaves:
        return cls(np.zeros((0, 24)), np.zeros((0, 2 + n_hist), dtype=np.int64))

    def __len__(self) -> int:
        return int(self.f.shape[0])

    def take(self, rows: np.ndarray) -> _Leaves:
        """The leaves ``rows`` (a copy)."""
        return _Leaves(self.f[rows], self.i[rows])

    @property
    def x(self) -> np.ndarray:
        return self.f[:, self.X]

    @property
    def P(self) -> np.ndarray:
        return self.f[:, self.COV].reshape(-1, 4, 4)

    @property
    def score(self) -> np.ndarray:
        return self.f[:, self.SCORE]

    @property
    def tree(self) -> np.ndarray:
        return self.i[:, self.TREE]

    @property
    def confirmed(self) -> np.ndarray:
        return self.i[:, self.CONFIRMED].astype(bool)

    @property
    def hist(self) -> np.ndarray:
        return self.i[:, self.HIST:]


class MHTTracker(Tracker):
    """Track-oriented multiple hypothesis tracker, see the module docstring."""

    name = "mht"
    config_class = MHTConfig

    def _reset(self) -> None:
        self.scorer = TrackScorer(self.config)
        self._leaves = _Leaves.empty(self.config.n_scan + 1)
        self._hyps: list[np.ndarray] = [np.zeros(0, dtype=np.int64)]
        self._hyp_score = np.zeros(1)
        self._time: float | None = None
        self._next_tree = 0
        # Output identities (track-segment association, see _output_ids): display id per
        # tree; what was shown last frame (display id -> tree, state, covariance, time);
        # the lost segments (display id -> state, covariance, time [s], tree).
        self._display: dict[int, int] = {}
        self._shown: dict[int, tuple[int, np.ndarray, np.ndarray, float]] = {}
        self._lost: dict[int, tuple[np.ndarray, np.ndarray, float, int]] = {}
        self._superseded: set[int] = set()  # trees whose display id another tree continues
        self._reid_gate = float(chi2.ppf(self.config.gate_probability, df=4))

    # Introspection (tests, diagnostics).
    @property
    def n_leaves(self) -> int:
        """Number of track hypotheses (leaves over all trees)."""
        return len(self._leaves)

    @property
    def hypotheses(self) -> list[tuple[float, np.ndarray]]:
        """Global hypotheses, best first: (score relative to the best [LLR], tree ids)."""
        order = np.argsort(-self._hyp_score, kind="stable")
        tree = self._leaves.tree
        return [(float(self._hyp_score[h]), tree[self._hyps[h]]) for h in order]

    def leaf_histories(self) -> dict[int, np.ndarray]:
        """Per tree id, the detection histories (leaves, n_scan + 1) of its leaves over the
        last frames, oldest first (detection index, -1 miss, -2 not yet born)."""
        tree, hist = self._leaves.tree, self._leaves.hist
        return {int(t): hist[tree == t] for t in np.unique(tree)}

    def _update(self, det: Detections, t: float) -> Tracks:
        cfg, sc = self.config, self.scorer
        dt = 0.0 if self._time is None else max(det.time - self._time, 0.0)
        now = det.time if self._time is None else self._time + dt
        self._time = now
        m = len(det)
        x, P = kalman.predict(self._leaves.x, self._leaves.P, dt, cfg.accel_var)
        miss = sc.miss(sc.detection_probability(det, x[:, :2]))
        _, ll = kalman.gate(x, P, det.positions, det.covariances, sc.gate_threshold)
        hit = sc.hit(ll)
        gain = hit - miss[:, None] - sc.birth
        gated = np.isfinite(gain)

        children = self._best_children(gain, gated, miss, m)
        self._grow(children, x, P, hit, miss, det, now)
        self._n_scan_prune()
        self._delete(now)
        self._select()

        best = self._hyps[int(np.argmax(self._hyp_score))]
        out = self._leaves.take(best[self._leaves.confirmed[best]])
        ids = self._output_ids(out, now) if cfg.reid_window > 0 else out.tree
        return make_tracks(ids, out.x, out.P, t - out.f[:, _Leaves.BORN], t - now,
                           cfg.accel_var)

    def _output_ids(self, out: _Leaves, now: float) -> np.ndarray:
        """Display ids of the output tracks ``out`` at time ``now`` [s], kept across gaps.

        A tree keeps its display id while it is shown. When a shown track leaves the output
        (deleted, or no longer a confirmed track of the best hypothesis) its last state
        becomes a lost track segment for ``reid_window`` seconds, unless its tree comes
        back first (it then keeps its id). A tree shown for the first time is matched
        against the lost segments by :func:`segment_association`: a match continues the
        lost identity (the lost segment's tree, if it ever returns, gets a new one); a tree
        that matches nothing is shown under its own tree id.
        """
        cfg = self.config
        trees = out.tree.tolist()
        ids = np.full(len(trees), -1, dtype=np.int64)
        fresh = []
        for r, tree in enumerate(trees):
            d = self._display.get(tree)
            if d is None:
                fresh.append(r)
            else:
                ids[r] = d
                self._lost.pop(d, None)
        shown = set(ids.tolist())
        for d, (tree, x, P, when) in self._shown.items():
            if d not in shown and self._display.get(tree) == d:
                self._lost[d] = (x, P, when, tree)
        for d in [d for d, v in self._lost.items() if now - v[2] > cfg.reid_window]:
            del self._lost[d]
        if fresh:
            fr = np.array(fresh)
            lost = list(self._lost.items())
            matched: dict[int, int] = {}
            if lost:
                rows, cols = segment_association(
                    out.x[fr], out.P[fr], np.array([v[0] for _, v in lost]),
                    np.array([v[1] for _, v in lost]),
                    np.array([now - v[2] for _, v in lost]), cfg.accel_var,
                    self._reid_gate, math.log(cfg.reid_density), cfg.init_speed_std ** 2)
                matched = dict(zip(rows.tolist(), cols.tolist(), strict=True))
            for i, r in enumerate(fresh):
                tree = trees[r]
                if i in matched:
                    d, (_, _, _, old_tree) = lost[matched[i]]
                    del self._lost[d]
                    self._display.pop(old_tree, None)
                    self._superseded.add(old_tree)
                elif tree in self._superseded:  # its own id went to another tree
                    d = self._next_tree
                    self._next_tree += 1
                else:
                    d = tree
                self._display[tree] = d
                ids[r] = d
        self._shown = {d: (trees[r], out.x[r].copy(), out.P[r].copy(), now)
                       for r, d in enumerate(ids.tolist())}
        if len(self._display) > 4 * len(self._leaves) + 64:  # forget trees gone for good
            keep = set(self._leaves.tree.tolist()) | {v[3] for v in self._lost.values()}
            self._display = {k: v for k, v in self._display.items() if k in keep}
            self._superseded &= keep
        return ids

    def _best_children(self, gain: np.ndarray, gated: np.ndarray, miss: np.ndarray,
                       m: int) -> list[tuple[float, int, np.ndarray]]:
        """The k best children over all parents, best first: (score, parent, assignment).

        Every parent's best child enters one priority queue; popping a child pushes its
        successors within the same parent, so only about k children are ever built.
        """
        k = self.config.n_hypotheses
        cache: dict = {}
        birth_all = m * self.scorer.birth
        expanded = []
        queue: list = []
        gap = self.config.hypothesis_drop
        for h, leaves in enumerate(self._hyps):
            gain_h, assign, pending = expand_hypothesis(leaves, gain, gated, k, gap, cache)
            best = float(self._hyp_score[h] + miss[leaves].sum() + birth_all + gain_h)
            expanded.append((best, assign, pending))
            queue.append((-best, h, 0, None))
        heapq.heapify(queue)
        counter = 0
        out = []
        while queue and len(out) < k:
            neg, h, _, node = heapq.heappop(queue)
            best, assign, items = expanded[h]
            if node is None:  # the parent's best child: rank its alternatives now
                items = ranked_alternatives(items, k, gap)
                expanded[h] = (best, assign, items)
            child = assign.copy()
            n = node
            while n is not None:
                items[n[0]].apply(child, n[1])
                n = n[2]
            out.append((-neg, h, child))
            if node is None:
                nxt = [(items[0].deltas[0], (0, 1, None))] if items else []
            else:
                nxt = successors(items, node, best + neg)
            for delta, succ in nxt:
                counter += 1
                heapq.heappush(queue, (delta - best, h, counter, succ))
        return out

    def _grow(self, children: list[tuple[float, int, np.ndarray]], x: np.ndarray,
              P: np.ndarray, hit: np.ndarray, miss: np.ndarray, det: Detections,
              now: float) -> None:
        """Create the leaves of the chosen children (each distinct extension once).

        ``x``, ``P`` are the predicted leaves; ``hit`` (L, M) and ``miss`` (L,) their score
        increments.
        """
        cfg = self.config
        parent = np.concatenate([self._hyps[h] for _, h, _ in children])
        choice = np.concatenate([a for _, _, a in children])
        sizes = np.array([self._hyps[h].size for _, h, _ in children], dtype=np.int64)
        u_par, u_ch, births, flat, offsets = _child_leaves(parent, choice, sizes, len(det))
        hitm = u_ch >= 0

        L = _Leaves
        grown = self._leaves.take(u_par)
        f = grown.f
        f[:, L.X] = x[u_par]
        f[:, L.COV] = P[u_par].reshape(-1, 16)
        if hitm.any():
            hp, hd = u_par[hitm], u_ch[hitm]
            xu, Pu = kalman.update(x[hp], P[hp], det.positions[hd], det.covariances[hd])
            f[hitm, L.X] = xu
            f[hitm, L.COV] = Pu.reshape(-1, 16)
            f[hitm, L.LAST_HIT] = now
        increment = miss[u_par]
        increment[hitm] = hit[u_par[hitm], u_ch[hitm]]
        f[:, L.SCORE] += increment
        grown.i[:, L.HIST:-1] = grown.i[:, L.HIST + 1:]
        grown.i[:, -1] = u_ch

        born = np.zeros((births.size, f.shape[1]))
        bx, bP = kalman.initial_states(det.positions[births], det.covariances[births],
                                       cfg.init_speed_std)
        born[:, L.X] = bx
        born[:, L.COV] = bP.reshape(-1, 16)
        born[:, [L.SCORE, L.PEAK]] = self.scorer.birth
        born[:, [L.LAST_HIT, L.BORN]] = now
        born_i = np.full((births.size, grown.i.shape[1]), UNBORN, dtype=np.int64)
        born_i[:, L.TREE] = self._next_tree + np.arange(births.size)
        born_i[:, L.CONFIRMED] = 0
        born_i[:, -1] = births
        self._next_tree += births.size

        leaves = _Leaves(np.concatenate([f, born]), np.concatenate([grown.i, born_i]))
        score = leaves.f[:, L.SCORE]
        np.maximum(leaves.f[:, L.PEAK], score, out=leaves.f[:, L.PEAK])
        leaves.i[:, L.CONFIRMED] |= score >= cfg.confirm_score
        self._leaves = leaves

        self._hyps = [flat[offsets[c] : offsets[c + 1]] for c in range(len(children))]
        self._hyp_score = np.array([s for s, _, _ in children])

    def _n_scan_prune(self) -> None:
        """Drop hypotheses that disagree with the best one about the scan N frames back."""
        if len(self._hyps) == 1:
            return
        b_leaves = self._hyps[int(np.argmax(self._hyp_score))]
        tree = self._leaves.tree
        h0 = self._leaves.hist[:, 0]
        b_tree = tree[b_leaves]
        b_h0 = h0[b_leaves]
        order = np.argsort(b_tree)
        b_tree, b_h0 = b_tree[order], b_h0[order]
        if b_tree.size:
            pos = np.minimum(np.searchsorted(b_tree, tree), b_tree.size - 1)
            bad = (b_tree[pos] == tree) & (b_h0[pos] != h0)
        else:
            bad = np.zeros(tree.shape[0], dtype=bool)
        claimed = b_h0 >= 0
        if claimed.any():
            owner = np.full(int(max(h0.max(), b_h0.max())) + 1, -1)
            owner[b_h0[claimed]] = b_tree[claimed]
            mine = h0 >= 0
            o = owner[np.where(mine, h0, 0)]
            bad |= mine & (o >= 0) & (o != tree)
        keep = [h for h, leaves in enumerate(self._hyps) if not bad[leaves].any()]
        self._hyps = [self._hyps[h] for h in keep]
        self._hyp_score = self._hyp_score[keep]

    def _delete(self, now: float) -> None:
        """Apply the track rules: deleted leaves leave every hypothesis that holds them."""
        lv = self._leaves
        dead = self.scorer.deleted(lv.score, lv.f[:, _Leaves.PEAK], lv.confirmed,
                                   lv.f[:, _Leaves.LAST_HIT], now, lv.P)
        if dead.any():
            self._hyps = [leaves[~dead[leaves]] for leaves in self._hyps]

    def _select(self) -> None:
        """Merge identical hypotheses, drop unlikely ones, discard unused leaves."""
        best_of: dict[bytes, int] = {}
        for h, leaves in enumerate(self._hyps):
            key = leaves.tobytes()
            j = best_of.get(key)
            if j is None or self._hyp_score[h] > self._hyp_score[j]:
                best_of[key] = h
        keep = np.array(sorted(best_of.values()))
        scores = self._hyp_score[keep]
        scores = scores - scores.max()
        ok = scores >= -self.config.hypothesis_drop
        keep, scores = keep[ok], scores[ok]
        hyps = [self._hyps[h] for h in keep.tolist()]
        used = np.unique(np.concatenate(hyps))
        remap = np.full(len(self._leaves), -1)
        remap[used] = np.arange(used.size)
        self._hyps = [remap[leaves] for leaves in hyps]
        self._hyp_score = scores
        self._leaves = self._leaves.take(used)
