"""The MHT's assignment step: the ranked children of one global hypothesis.

For one parent hypothesis and one frame's gated detections (:mod:`navkit.tracking.mht`, steps
1 and 2 of its docstring), the assignment of the hypothesis' tracks to the detections is split
into independent components of the gating graph (:func:`expand_hypothesis`): a component with
one gated pair has two solutions (update, or miss plus new track), a star (one track or one
detection) is ranked directly, and other components are ranked with Murty's algorithm
(:mod:`navkit.tracking.murty`), down to a score gap below their best. The best child takes
every component's best solution; :func:`ranked_alternatives` and :func:`successors` enumerate
the other children best first, as combinations of the components' alternatives.

Scores and gains are log-likelihood ratios [LLR]; ``MISS`` marks a track left without a
detection.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navkit.tracking.murty import k_best_assignments

MISS = -1  # assignment (and history entry) of a track that was not detected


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


class Alternatives:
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


def expand_hypothesis(hl: np.ndarray, gain: np.ndarray, gated: np.ndarray, k: int, max_gap: float,
                      cache: dict) -> tuple[float, np.ndarray, tuple]:
    """The best child of one hypothesis, and what ranks its other children.

    ``hl`` are the hypothesis' leaves, ``gain`` (L, M) the score gain of updating a leaf with a
    detection instead of a miss plus a new track. Returns the best child's gain over "every
    track misses", its assignment (detection per track or MISS), and the material that
    :func:`ranked_alternatives` turns into the ranked alternatives (built only for parents whose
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


def ranked_alternatives(pending: tuple, k: int, max_gap: float) -> list[Alternatives]:
    """At most ``k - 1`` alternatives losing at most ``max_gap``, sorted by their first loss.

    Only those can take part in the k best children: a combination using the j-th cheapest
    is beaten by the best child and the j cheaper ones.
    """
    s_t, s_d, s_loss, multi = pending
    items = [Alternatives([loss], t, [(t, d)])
             for t, d, loss in zip(s_t.tolist(), s_d.tolist(), s_loss.tolist(), strict=True)
             if loss <= max_gap]
    for trk, sols in multi:
        g0 = sols[0][0]
        items.append(Alternatives([g0 - g for g, _, _ in sols[1:]], trk,
                                  [(trk[cc], d) for _, cc, d in sols[1:]]))
    items.sort(key=lambda it: it.deltas[0])
    del items[max(k - 1, 0):]
    return items


def successors(items: list[Alternatives], node: tuple, delta: float) -> list[tuple]:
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
