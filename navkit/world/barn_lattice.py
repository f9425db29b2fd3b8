"""The BARN world on its 0.15 m lattice: obstacle field, enclosure, C-space, paths, boxes.

The stages of :mod:`navkit.world.barn` that work on cells (its docstring gives the whole
recipe): the cellular automaton that draws the obstacle field, the enclosure around it, the
configuration space (C-space) of the robot's disc, the C-space path from start to goal, the
carving of a crossing when no draw has one, the reference path on a 0.05 m raster, and the
merging of occupied cells into boxes. The frame: x lateral, y forward [m]; lattice cells are
indexed ``[i, j]``, ``i`` along y and ``j`` along x, cell (0, 0) at the lower-left corner of
``BOUNDS``.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
from scipy import ndimage

from navkit.grid_search import trace_back

CELL_M = 0.15  #: obstacle cell size [m] (BARN: cylinders of radius 0.075 m)
FIELD_CELLS = 30  #: the field is FIELD_CELLS x FIELD_CELLS cells
FILL_THRESHOLD = 5  #: a cell with at least this many filled neighbours fills
CLEAR_THRESHOLD = 1  #: a cell with at most this many filled neighbours empties
FOOTPRINT_CELLS = 2.0  #: the robot's radius in cells: 0.3 m / 0.15 m (BARN: 2 cells)

#: Map extent (xmin, ymin, xmax, ymax) [m], on the 0.15 m lattice.
BOUNDS = (-0.45, -0.4, 4.95, 14.0)
START = (2.65, 3.0, math.pi / 2)  #: robot start pose (x [m], y [m], heading [rad])
GOAL = (2.65, 13.0)  #: the goal, 10 m ahead [m]
RASTER_SUBDIV = 3  #: the reference path's raster: CELL_M / 3 = 0.05 m

LATTICE_SHAPE = (96, 36)  #: rows along y, columns along x, covering BOUNDS
FIELD_I0 = 36  #: lattice row of field row 0 (y = 5.0 m)
FIELD_J0 = 3  #: lattice column of field column 0 (x = 0.0 m)
_BACK_WALL_I = 3  # lattice row of the back wall (y 0.05-0.2 m)


def cellular_automaton(rng: np.random.Generator, fill: float, iterations: int,
                       shape: tuple[int, int] = (FIELD_CELLS, FIELD_CELLS)) -> np.ndarray:
    """BARN's obstacle field (bool, True = obstacle); lateral edge columns are walls."""
    grid = rng.random(shape) < fill
    grid[:, 0] = True
    grid[:, -1] = True
    for _ in range(iterations):
        grid = smoothing_step(grid)
    return grid


def smoothing_step(grid: np.ndarray) -> np.ndarray:
    """One cellular-automaton iteration (fill at >= 5 filled neighbours, clear at <= 1).

    Neighbours beyond the lateral edges (columns) count as filled, beyond the entry and exit
    edges (rows) as empty; the lateral edge columns stay walls.
    """
    g = np.pad(grid.astype(np.int8), ((1, 1), (0, 0)), constant_values=0)
    g = np.pad(g, ((0, 0), (1, 1)), constant_values=1)
    n = (g[:-2, :-2] + g[:-2, 1:-1] + g[:-2, 2:] + g[1:-1, :-2] + g[1:-1, 2:]
         + g[2:, :-2] + g[2:, 1:-1] + g[2:, 2:])
    out = grid.copy()
    out[n >= FILL_THRESHOLD] = True
    out[n <= CLEAR_THRESHOLD] = False
    out[:, 0] = True
    out[:, -1] = True
    return out


def footprint_kernel(radius_cells: float = FOOTPRINT_CELLS) -> np.ndarray:
    """The robot's disc on the lattice: offsets (a, b) whose cell square lies within
    ``radius_cells`` of the centre cell's centre (radius 2: 5 x 5 without its corners)."""
    m = int(math.ceil(radius_cells))
    a = np.abs(np.arange(-m, m + 1))
    gap = np.maximum(a - 0.5, 0.0)
    return np.hypot(gap[:, None], gap[None, :]) <= radius_cells + 1e-9


def configuration_space(occupied: np.ndarray, radius_cells: float = FOOTPRINT_CELLS
                        ) -> np.ndarray:
    """Cells whose centre lies within ``radius_cells`` of an obstacle cell (the robot's disc
    centred there would touch it); beyond the grid is free."""
    if radius_cells <= 0:
        return occupied.copy()
    return ndimage.binary_dilation(occupied, structure=footprint_kernel(radius_cells),
                                   border_value=0)


def world_lattice(field: np.ndarray) -> np.ndarray:
    """The whole world on the 0.15 m lattice: field, enclosure walls, open exit."""
    lat = np.zeros(LATTICE_SHAPE, dtype=bool)
    i0, j0 = FIELD_I0, FIELD_J0
    lat[i0:i0 + FIELD_CELLS, j0:j0 + FIELD_CELLS] = field
    lat[_BACK_WALL_I:i0, j0] = True
    lat[_BACK_WALL_I:i0, j0 + FIELD_CELLS - 1] = True
    lat[_BACK_WALL_I, j0:j0 + FIELD_CELLS] = True
    return lat


def lattice_cell(x: float, y: float) -> tuple[int, int]:
    return int((y - BOUNDS[1]) / CELL_M), int((x - BOUNDS[0]) / CELL_M)


def cspace_path(field: np.ndarray) -> np.ndarray:
    """The shortest 8-connected path (K, 2) of lattice cells from the start cell to the goal
    cell through the world's C-space (no corner cutting); (0, 2) when there is none."""
    cspace = configuration_space(world_lattice(field))
    si, sj = lattice_cell(START[0], START[1])
    gi, gj = lattice_cell(GOAL[0], GOAL[1])
    return _astar(~cspace, np.ones(LATTICE_SHAPE), si, sj, gi, gj, False)


def start_goal_connected(field: np.ndarray) -> bool:
    """Start and goal in one 4-connected component of the free C-space (fast test)."""
    free = ~configuration_space(world_lattice(field))
    labels, _ = ndimage.label(free)
    si, sj = lattice_cell(START[0], START[1])
    gi, gj = lattice_cell(GOAL[0], GOAL[1])
    return bool(labels[si, sj] > 0 and labels[si, sj] == labels[gi, gj])


def path_in_field(cells: np.ndarray) -> np.ndarray:
    """The lattice cells (K, 2) of a path that lie in the field, in field coordinates."""
    inside = (cells[:, 0] >= FIELD_I0) & (cells[:, 0] < FIELD_I0 + FIELD_CELLS)
    return cells[inside] - np.array([FIELD_I0, FIELD_J0])


def lattice_center(i: int, j: int) -> tuple[float, float]:
    return BOUNDS[0] + (j + 0.5) * CELL_M, BOUNDS[1] + (i + 0.5) * CELL_M


def carve_crossing(field: np.ndarray) -> np.ndarray:
    """Remove the obstacle cells that block the cheapest crossing of the field.

    The cheapest path from start to goal where entering a C-space cell of the field's interior
    costs 20 free cells; every obstacle cell within ``FOOTPRINT_CELLS + 1`` cells (Chebyshev)
    of that path's C-space cells is removed (the lateral walls stay)."""
    lattice = world_lattice(field)
    cspace = configuration_space(lattice)
    i0, j0, k = FIELD_I0, FIELD_J0, int(math.ceil(FOOTPRINT_CELLS)) + 1
    interior = np.zeros(LATTICE_SHAPE, dtype=bool)
    interior[i0 - k:i0 + FIELD_CELLS + k, j0 + k + 1:j0 + FIELD_CELLS - k - 1] = True
    cost = np.where(cspace & interior, 20.0, 1.0)
    si, sj = lattice_cell(START[0], START[1])
    gi, gj = lattice_cell(GOAL[0], GOAL[1])
    cells = _astar(~cspace | interior, cost, si, sj, gi, gj, False)
    out = field.copy()
    for i, j in cells:
        if cspace[i, j]:
            fi, fj = i - i0, j - j0
            out[max(fi - k, 0):max(fi + k + 1, 0),
                max(fj - k, 1):min(fj + k + 1, FIELD_CELLS - 1)] = False
    return out


def reference_path(lattice: np.ndarray, radius: float) -> np.ndarray | None:
    """The shortest path (M, 2) [m] from START to GOAL for a disc of ``radius`` [m].

    A* with 16 neighbours on a raster of ``CELL_M / RASTER_SUBDIV``, a cell being free when
    its centre lies farther than ``radius`` from every obstacle cell, then shortcut by line
    of sight. None when no such path exists.
    """
    res = CELL_M / RASTER_SUBDIV
    fine = np.repeat(np.repeat(lattice, RASTER_SUBDIV, axis=0), RASTER_SUBDIV, axis=1)
    clearance = ndimage.distance_transform_edt(~fine) * res - 0.5 * res
    free = clearance > radius
    si, sj = int((START[1] - BOUNDS[1]) / res), int((START[0] - BOUNDS[0]) / res)
    gi, gj = int((GOAL[1] - BOUNDS[1]) / res), int((GOAL[0] - BOUNDS[0]) / res)
    if not (free[si, sj] and free[gi, gj]):
        return None
    cells = _astar(free, np.ones(free.shape), si, sj, gi, gj, True)
    if not len(cells):
        return None
    pts = np.empty((len(cells), 2))
    pts[:, 0] = BOUNDS[0] + (cells[:, 1] + 0.5) * res
    pts[:, 1] = BOUNDS[1] + (cells[:, 0] + 0.5) * res
    pts[0] = START[:2]
    pts[-1] = GOAL
    keep = _shortcut(pts, free, BOUNDS[0], BOUNDS[1], res)
    return pts[keep]


@njit(cache=True)
def _astar(free, cost, si, sj, gi, gj, knight):
    """Cheapest 8- (or 16-) connected cell path on ``free``; entering a cell costs the move's
    length times ``cost`` of the cell. No corner cutting. Returns (K, 2) cells or (0, 2)."""
    ny, nx = free.shape
    if not (free[si, sj] and free[gi, gj]):
        return np.zeros((0, 2), dtype=np.int64)
    g = np.full((ny, nx), np.inf)
    parent = np.full((ny, nx), -1, dtype=np.int64)
    closed = np.zeros((ny, nx), dtype=np.bool_)
    n_moves = 16 if knight else 8
    di = np.array([-1, -1, -1, 0, 0, 1, 1, 1, -1, -1, 1, 1, -2, -2, 2, 2])
    dj = np.array([-1, 0, 1, -1, 1, -1, 0, 1, -2, 2, -2, 2, -1, 1, -1, 1])
    g[si, sj] = 0.0
    heap = [(math.hypot(gi - si, gj - sj), si * nx + sj)]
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
        for k in range(n_moves):
            a = di[k]
            b = dj[k]
            ni = i + a
            nj = j + b
            if ni < 0 or nj < 0 or ni >= ny or nj >= nx or not free[ni, nj] or closed[ni, nj]:
                continue
            if k < 8:
                if a != 0 and b != 0 and not (free[i + a, j] and free[i, j + b]):
                    continue
            elif abs(b) == 2:
                if not (free[i, j + b // 2] and free[i + a, j + b // 2]):
                    continue
            else:
                if not (free[i + a // 2, j] and free[i + a // 2, j + b]):
                    continue
            ng = g[i, j] + math.hypot(a, b) * cost[ni, nj]
            if ng < g[ni, nj]:
                g[ni, nj] = ng
                parent[ni, nj] = idx
                heapq.heappush(heap, (ng + math.hypot(gi - ni, gj - nj), ni * nx + nj))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    return trace_back(parent, gi, gj)


@njit(cache=True)
def _visible(p, q, free, x0, y0, res):
    """True when every point of segment p-q (sampled at res / 4) lies in a free cell."""
    ny, nx = free.shape
    d = math.hypot(q[0] - p[0], q[1] - p[1])
    n = int(d / (0.25 * res)) + 1
    for s in range(n + 1):
        t = s / n
        x = p[0] + t * (q[0] - p[0])
        y = p[1] + t * (q[1] - p[1])
        i = int((y - y0) / res)
        j = int((x - x0) / res)
        if i < 0 or j < 0 or i >= ny or j >= nx or not free[i, j]:
            return False
    return True


@njit(cache=True)
def _shortcut(pts, free, x0, y0, res):
    """Indices of a taut subsequence of ``pts``: from each kept point, the farthest point
    still in line of sight."""
    n = pts.shape[0]
    keep = [0]
    i = 0
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not _visible(pts[i], pts[j], free, x0, y0, res):
            j -= 1
        keep.append(j)
        i = j
    return np.array(keep, dtype=np.int64)


def merge_cells(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Occupied cells as disjoint rectangles ``(i0, j0, i1, j1)`` (ends exclusive): runs along
    each row, stacked while the next row has the same run; the orientation (rows or columns)
    that gives fewer rectangles wins."""
    a = _merge_rows(occupied)
    b = [(i0, j0, i1, j1) for (j0, i0, j1, i1) in _merge_rows(occupied.T)]
    return a if len(a) <= len(b) else b


def _merge_rows(occ: np.ndarray) -> list[tuple[int, int, int, int]]:
    rects: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}
    ny = occ.shape[0]
    for i in range(ny + 1):
        runs: set[tuple[int, int]] = set()
        if i < ny:
            row = np.concatenate([[False], occ[i], [False]]).astype(np.int8)
            edges = np.flatnonzero(np.diff(row))
            runs = {(int(edges[k]), int(edges[k + 1])) for k in range(0, len(edges), 2)}
        for run in [r for r in open_runs if r not in runs]:
            rects.append((open_runs.pop(run), run[0], i, run[1]))
        for run in runs:
            open_runs.setdefault(run, i)
    return sorted(rects)


__all__ = ["BOUNDS", "CELL_M", "CLEAR_THRESHOLD", "FIELD_CELLS", "FIELD_I0", "FIELD_J0",
           "FILL_THRESHOLD", "FOOTPRINT_CELLS", "GOAL", "LATTICE_SHAPE", "RASTER_SUBDIV", "START",
           "carve_crossing", "cellular_automaton", "configuration_space", "cspace_path",
           "footprint_kernel", "lattice_cell", "lattice_center", "merge_cells", "path_in_field",
           "reference_path", "smoothing_step", "start_goal_connected", "world_lattice"]
