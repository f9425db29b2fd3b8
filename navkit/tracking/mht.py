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
   likelihood-ratio test (:func:`segment_association`).

The hot path is batched: one predict, one gating kernel and one batched update per frame
over all leaves, whatever the number of hypotheses; only components with two or more
tracks and detections go through Murty.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
from pydantic import Field
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from navkit.contract import Tracks
from navkit.sensors.detector import Detections
from navkit.tracking import kalman
from navkit.tracking.base import Tracker, TrackerConfig, TrackScorer, make_tracks
from navkit.tracking.murty import k_best_assignments

UNBORN = -2  # history entry of a scan before the tree existed
MISS = -1  # history entry of a scan in which the track was not detected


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
def _decompose(hl: np.ndarray, gated: np.ndarray, gain: np.ndarray, n_alt: int):
    """Split one hypothesis' assignment problem into independent components.

    ``hl`` (T,) the hypothesis' leaves; ``gated``/``gain`` (L, M) over all leaves. Components
    of the gating graph with one gated pair are solved here: the pair is updated when its
    gain is positive. Returns

    * ``assign`` (T,): detection per track position for those pairs, MISS elsewhere, and
      ``gain_sum``, the summed gain of those decisions;
    * the ``n_alt`` cheapest alternatives of one-pair components: track positions, detection
      (or MISS), loss;
    * the larger components, grouped: ``ptr`` (C + 1,) offsets into ``tracks`` (sorted track
      positions of each component) and ``dptr`` into ``dets`` (sorted detections), and the
      edges of each component (``eptr`` offsets) as local (detection row, track column).
    """
    n_t = hl.shape[0]
    n_d = gated.shape[1]
    ti = np.empty(n_t * n_d, dtype=np.int64)
    dj = np.empty(n_t * n_d, dtype=np.int64)
    n_e = 0
    for t in range(n_t):
        row = hl[t]
        for j in range(n_d):
            if gated[row, j]:
                ti[n_e] = t
                dj[n_e] = j
                n_e += 1
    parent = np.arange(n_t + n_d)
    for e in range(n_e):
        a = ti[e]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        b = n_t + dj[e]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            parent[b] = a
    root = np.empty(n_t + n_d, dtype=np.int64)
    for v in range(n_t + n_d):
        a = v
        while parent[a] != a:
            a = parent[a]
        root[v] = a
    n_edges = np.zeros(n_t + n_d, dtype=np.int64)
    for e in range(n_e):
        n_edges[root[ti[e]]] += 1

    assign = np.full(n_t, MISS, dtype=np.int64)
    gain_sum = 0.0
    n_single = 0
    for e in range(n_e):
        if n_edges[root[ti[e]]] == 1:
            n_single += 1
    s_t = np.empty(n_single, dtype=np.int64)
    s_d = np.empty(n_single, dtype=np.int64)
    s_loss = np.empty(n_single)
    i_s = 0
    for e in range(n_e):
        if n_edges[root[ti[e]]] == 1:
            g = gain[hl[ti[e]], dj[e]]
            s_t[i_s] = ti[e]
            if g > 0.0:
                assign[ti[e]] = dj[e]
                gain_sum += g
                s_d[i_s] = MISS
                s_loss[i_s] = g
            else:
                s_d[i_s] = dj[e]
                s_loss[i_s] = -g
            i_s += 1
    if n_single > n_alt:
        keep = np.argsort(s_loss)[:n_alt]
        s_t = s_t[keep]
        s_d = s_d[keep]
        s_loss = s_loss[keep]

    # Larger components, numbered in order of their first track position.
    comp = np.full(n_t + n_d, -1, dtype=np.int64)
    n_c = 0
    for t in range(n_t):
        r = root[t]
        if n_edges[r] > 1 and comp[r] < 0:
            comp[r] = n_c
            n_c += 1
    ptr = np.zeros(n_c + 1, dtype=np.int64)
    dptr = np.zeros(n_c + 1, dtype=np.int64)
    eptr = np.zeros(n_c + 1, dtype=np.int64)
    for t in range(n_t):
        c = comp[root[t]]
        if c >= 0:
            ptr[c + 1] += 1
    for j in range(n_d):
        c = comp[root[n_t + j]]
        if c >= 0:
            dptr[c + 1] += 1
    for e in range(n_e):
        c = comp[root[ti[e]]]
        if c >= 0:
            eptr[c + 1] += 1
    for c in range(n_c):
        ptr[c + 1] += ptr[c]
        dptr[c + 1] += dptr[c]
        eptr[c + 1] += eptr[c]
    tracks = np.empty(ptr[n_c], dtype=np.int64)
    dets = np.empty(dptr[n_c], dtype=np.int64)
    local = np.full(n_t + n_d, -1, dtype=np.int64)
    fill = ptr[:n_c].copy()
    for t in range(n_t):
        c = comp[root[t]]
        if c >= 0:
            local[t] = fill[c] - ptr[c]
            tracks[fill[c]] = t
            fill[c] += 1
    fill = dptr[:n_c].copy()
    for j in range(n_d):
        c = comp[root[n_t + j]]
        if c >= 0:
            local[n_t + j] = fill[c] - dptr[c]
            dets[fill[c]] = j
            fill[c] += 1
    e_row = np.empty(eptr[n_c], dtype=np.int64)
    e_col = np.empty(eptr[n_c], dtype=np.int64)
    e_gain = np.empty(eptr[n_c])
    fill = eptr[:n_c].copy()
    for e in range(n_e):
        c = comp[root[ti[e]]]
        if c >= 0:
            e_row[fill[c]] = local[n_t + dj[e]]
            e_col[fill[c]] = local[ti[e]]
            e_gain[fill[c]] = gain[hl[ti[e]], dj[e]]
            fill[c] += 1
    return (assign, gain_sum, s_t, s_d, s_loss, ptr, tracks, dptr, dets, eptr, e_row, e_col,
            e_gain)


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


class _Alternatives:
    """Ranked solutions of one component beyond its best: ``deltas`` (ascending score
    losses) and the track-to-detection pairs of each alternative."""

    __slots__ = ("deltas", "tracks", "pairs")

    def __init__(self, deltas: list[float], tracks: np.ndarray,
                 pairs: list[tuple[np.ndarray, np.ndarray]]):
        self.deltas = deltas
        self.tracks = tracks
        self.pairs = pairs

    def apply(self, assign: np.ndarray, rank: int) -> None:
        """Replace the component's assignment by alternative ``rank`` (1-based)."""
        assign[self.tracks] = MISS
        t, d = self.pairs[rank - 1]
        assign[t] = d


def _component_solutions(leaves: np.ndarray, dets: np.ndarray, rows: np.ndarray,
                         cols: np.ndarray, gains: np.ndarray, k: int, max_gap: float,
                         cache: dict) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Murty's k best solutions of one component: (gain, track columns, detections).

    The component has tracks ``leaves`` (its columns) and detections ``dets`` (its rows), and
    gated pairs (``rows``, ``cols``) worth ``gains``; each detection may also stay unassigned
    (its own zero-cost column). A star (one track or one detection) is ranked directly, any
    other component with Murty's algorithm, down to ``max_gap`` below its best solution.
    Memoised per frame in ``cache``: many hypotheses share a component.
    """
    key = (leaves.tobytes(), dets.tobytes())
    sols = cache.get(key)
    if sols is None and (leaves.size == 1 or dets.size == 1):
        # A star (one track or one detection): each solution is one pair or none.
        order = np.argsort(-gains, kind="stable")
        ranked = [(float(gains[e]), cols[e : e + 1], dets[rows[e : e + 1]]) for e in order]
        empty = (0.0, cols[:0], dets[:0])
        n_pos = int((gains > 0.0).sum())
        sols = (ranked[:n_pos] + [empty] + ranked[n_pos:])[:k]
        sols = [sol for sol in sols if sol[0] >= sols[0][0] - max_gap]
        cache[key] = sols
    elif sols is None:
        n_ct, n_cd = leaves.size, dets.size
        cost = np.full((n_cd, n_ct + n_cd), math.inf)
        cost[rows, cols] = -gains
        cost[np.arange(n_cd), n_ct + np.arange(n_cd)] = 0.0
        sols = []
        for value, assigned in k_best_assignments(cost, k, max_gap=max_gap):
            m = assigned < n_ct
            sols.append((-value, assigned[m], dets[np.flatnonzero(m)]))
        cache[key] = sols
    return sols


def _expand(hl: np.ndarray, gain: np.ndarray, gated: np.ndarray, k: int, max_gap: float,
            cache: dict) -> tuple[float, np.ndarray, tuple]:
    """The best child of one hypothesis, and what ranks its other children.

    ``hl`` are the hypothesis' leaves, ``gain`` (L, M) the score gain of updating a leaf with a
    detection instead of a miss plus a new track. Returns the best child's gain over "every
    track misses", its assignment (detection per track or MISS), and the material that
    :func:`_alternatives` turns into the ranked alternatives (built only for parents whose
    children are actually enumerated).
    """
    (assign, best, s_t, s_d, s_loss, ptr, tracks, dptr, dets, eptr, e_row, e_col,
     e_gain) = _decompose(hl, gated, gain, max(k - 1, 0))
    multi = []
    for c in range(ptr.size - 1):
        trk = tracks[ptr[c] : ptr[c + 1]]
        sl = slice(eptr[c], eptr[c + 1])
        sols = _component_solutions(hl[trk], dets[dptr[c] : dptr[c + 1]], e_row[sl],
                                    e_col[sl], e_gain[sl], k, max_gap, cache)
        g0, c0, d0 = sols[0]
        assign[trk[c0]] = d0
        best += g0
        if len(sols) > 1:
            multi.append((trk, sols))
    return best, assign, (s_t, s_d, s_loss, multi)


def _alternatives(pending: tuple, k: int, max_gap: float) -> list[_Alternatives]:
    """At most ``k - 1`` alternatives losing at most ``max_gap``, sorted by their first loss.

    Only those can take part in the k best children: a combination using the j-th cheapest
    is beaten by the best child and the j cheaper ones.
    """
    s_t, s_d, s_loss, multi = pending
    items = [_Alternatives([loss], t, [(t, d)])
             for t, d, loss in zip(s_t.tolist(), s_d.tolist(), s_loss.tolist(), strict=True)
             if loss <= max_gap]
    for trk, sols in multi:
        g0 = sols[0][0]
        items.append(_Alternatives([g0 - g for g, _, _ in sols[1:]], trk,
                                   [(trk[cc], d) for _, cc, d in sols[1:]]))
    items.sort(key=lambda it: it.deltas[0])
    del items[max(k - 1, 0):]
    return items


def _successors(items: list[_Alternatives], node: tuple, delta: float) -> list[tuple]:
    """Successors (delta, node) of a combination in the best-first enumeration.

    A node ``(item, rank, prefix)`` adds alternative ``rank`` of ``item`` to the combination
    ``prefix``. Successors raise the rank of the last item, add the next item at rank 1, or
    (rank 1 only) move the last item on to the next. With items sorted by their first loss no
    successor costs less than its node, and every combination has exactly one parent (the
    classic enumeration of k best subset sums, extended to ranked items).
    """
    i, r, prefix = node
    base = delta - items[i].deltas[r - 1]
    out = []
    if r < len(items[i].deltas):
        out.append((base + items[i].deltas[r], (i, r + 1, prefix)))
    if i + 1 < len(items):
        d_next = items[i + 1].deltas[0]
        out.append((delta + d_next, (i + 1, 1, node)))
        if r == 1:
            out.append((base + d_next, (i + 1, 1, prefix)))
    return out


def _gaussian_loglik(d: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distances and Gaussian log-densities of ``d`` (..., n) under
    covariances ``S`` (..., n, n)."""
    n = d.shape[-1]
    L = np.linalg.cholesky(S)
    y = np.linalg.solve(L, d[..., None])[..., 0]
    d2 = (y * y).sum(axis=-1)
    logdet = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=-1)
    return d2, -0.5 * (d2 + logdet + n * kalman.LOG_2PI)


def segment_association(new_x: np.ndarray, new_P: np.ndarray, lost_x: np.ndarray,
                        lost_P: np.ndarray, lost_dt: np.ndarray, accel_var: float,
                        gate: float, log_density: float,
                        speed_var: float) -> tuple[np.ndarray, np.ndarray]:
    """Track-segment association: which new tracks continue which lost ones.

    After Yeom, Kirubarajan & Bar-Shalom, "Track segment association, fine-step IMM and
    initialization with Doppler for improved track performance", IEEE Trans. AES 40(1),
    2004: a lost (terminated) track segment is predicted over the time it has been gone,
    ``lost_dt`` (K,) [s], with the constant-velocity model, and tested against each young
    track with the track-to-track statistic of the difference of the two (independent)
    estimates, ``d = x_new - x_lost``, ``S = P_new + P_lost`` (Bar-Shalom, Li & Kirubarajan
    2001, sec. 10.3; chi-square gate ``gate`` on 4 degrees of freedom). A pair's score is the
    log-likelihood ratio of "continuation" against "a new target": ``log N(d; 0, S)`` minus
    the log-density of a new target at the young track's state, position uniform with
    density ``exp(log_density)`` [1/m^2] and velocity from the birth prior
    ``N(0, speed_var I)``. The assignment of young to lost tracks maximising the summed
    positive scores is solved as a linear assignment problem. Returns the matched rows
    of ``new_x`` (N, 4) and of ``lost_x`` (K, 4).
    """
    n, k = new_x.shape[0], lost_x.shape[0]
    if n == 0 or k == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    xp = np.empty((k, 4))
    Pp = np.empty((k, 4, 4))
    for j in range(k):
        a, b = kalman.predict(lost_x[j : j + 1], lost_P[j : j + 1], float(lost_dt[j]),
                              accel_var)
        xp[j], Pp[j] = a[0], b[0]
    d = new_x[:, None, :] - xp[None, :, :]
    S = new_P[:, None, :, :] + Pp[None, :, :, :]
    d2, ll = _gaussian_loglik(d, S)
    _, v_ll = _gaussian_loglik(new_x[:, 2:], new_P[:, 2:, 2:] + speed_var * np.eye(2))
    score = ll - log_density - v_ll[:, None]
    ok = (d2 <= gate) & (score > 0.0)
    if not ok.any():
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    cost = np.where(ok, -score, 0.0)
    r, c = linear_sum_assignment(cost)
    m = ok[r, c]
    return r[m].astype(np.int64), c[m].astype(np.int64)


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
            gain_h, assign, pending = _expand(leaves, gain, gated, k, gap, cache)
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
                items = _alternatives(items, k, gap)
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
                nxt = _successors(items, node, best + neg)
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
