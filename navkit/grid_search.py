"""A* on cell grids: numba kernels below every layer, like :mod:`navkit.geometry`.

Cells are indexed ``(row, col)``; row i is y, column j is x. A search returns the cells (K, 2)
from the start to the goal, or an empty (0, 2) array when the goal cannot be reached.

- :func:`astar_cells`: the occupancy grid's search (Hart, Nilsson, Raphael 1968) on an
  8-connected grid without corner cutting, each move costing its length [cells] times the
  mean of the two cells' cost multipliers, with the octile-distance heuristic (admissible
  since every multiplier is at least 1);
- :func:`trace_back`: the cells of a finished search from its parent table (also used by the
  BARN generator's own lattice search).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit


@njit(cache=True)
def astar_cells(occ: np.ndarray, multiplier: np.ndarray, si: int, sj: int, gi: int,
                gj: int) -> np.ndarray:
    """Cheapest cells (K, 2) from (si, sj) to (gi, gj) avoiding ``occ`` (bool, True =
    blocked); ``multiplier`` (same shape, >= 1) scales the cost of crossing each cell."""
    ny, nx = occ.shape
    inf = np.inf
    g = np.full((ny, nx), inf)
    parent = np.full((ny, nx), -1, dtype=np.int64)
    closed = np.zeros((ny, nx), dtype=np.bool_)
    sq2 = math.sqrt(2.0)
    di = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dj = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    cost = np.array([sq2, 1.0, sq2, 1.0, 1.0, sq2, 1.0, sq2])
    g[si, sj] = 0.0
    heap = [(0.0, si * nx + sj)]
    found = False
    while len(heap) > 0:
        _, idx = heapq.heappop(heap)
        i = idx // nx
        j = idx % nx
        if closed[i, j]:
            continue
        closed[i, j] = True
        if i == gi and j == gj:
            found = True
            break
        for k in range(8):
            ni = i + di[k]
            nj = j + dj[k]
            if ni < 0 or nj < 0 or ni >= ny or nj >= nx or occ[ni, nj] or closed[ni, nj]:
                continue
            if k in (0, 2, 5, 7) and (occ[i, nj] or occ[ni, j]):
                continue  # no corner cutting
            ng = g[i, j] + cost[k] * 0.5 * (multiplier[i, j] + multiplier[ni, nj])
            if ng < g[ni, nj]:
                g[ni, nj] = ng
                parent[ni, nj] = idx
                ddi = abs(ni - gi)
                ddj = abs(nj - gj)
                h = (sq2 - 1.0) * min(ddi, ddj) + max(ddi, ddj)
                heapq.heappush(heap, (ng + h, ni * nx + nj))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    return trace_back(parent, gi, gj)


@njit(cache=True)
def trace_back(parent: np.ndarray, gi: int, gj: int) -> np.ndarray:
    """Cells (K, 2) (row, col) from the start to (gi, gj) along ``parent``.

    ``parent[i, j]`` is the flat index ``row * ncols + col`` of the cell a search reached
    (i, j) from, -1 at the start.
    """
    nx = parent.shape[1]
    n = 0
    idx = gi * nx + gj
    while idx >= 0:
        n += 1
        idx = parent[idx // nx, idx % nx]
    out = np.empty((n, 2), dtype=np.int64)
    idx = gi * nx + gj
    k = n - 1
    while idx >= 0:
        out[k, 0] = idx // nx
        out[k, 1] = idx % nx
        k -= 1
        idx = parent[idx // nx, idx % nx]
    return out
