"""The difficulty metrics of a BARN world: Perille et al. 2020's five, on a grid of cells.

After D. Perille, A. Truong, X. Xiao and P. Stone, "Benchmarking Metric Ground Navigation",
IEEE SSRR 2020: distance to the closest obstacle, average visibility, dispersion,
characteristic dimension (each per cell, averaged along a path) and the path's tortuosity.
Grids are boolean (True = occupied), indexed ``[i, j]``; distances and lengths are in cells.
:mod:`navkit.world.barn` computes them on each world's C-space along its C-space path;
:func:`metric_maps` gives every cell's values for plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage

DISPERSION_RADIUS = 3  #: ray length of the dispersion metric [cells] (BARN)


@dataclass(frozen=True)
class DifficultyMetrics:
    """The five difficulty metrics of Perille et al. 2020, averaged along a path [cells].

    - ``closest_obstacle``: Euclidean distance to the nearest C-space obstacle cell;
    - ``visibility``: mean, over the 8 grid directions whose ray meets an obstacle before the
      grid's edge, of the free cells along the ray (the cell itself included);
    - ``dispersion``: how many times, going round 16 rays of ``DISPERSION_RADIUS`` cells, a
      ray that meets an obstacle neighbours one that does not [-];
    - ``characteristic_dimension``: the free length through the cell (the cell itself not
      counted; diagonal steps sqrt 2) along the narrowest of 4 axes;
    - ``tortuosity``: the path's length over the distance between its ends [-].
    """

    closest_obstacle: float
    visibility: float
    dispersion: float
    characteristic_dimension: float
    tortuosity: float

    def as_dict(self) -> dict[str, float]:
        return {"closest_obstacle": self.closest_obstacle, "visibility": self.visibility,
                "dispersion": self.dispersion,
                "characteristic_dimension": self.characteristic_dimension,
                "tortuosity": self.tortuosity}


#: The 16 dispersion rays (di, dj), in order of angle; knight rays take 2 cells per step.
DISPERSION_RAYS = ((0, 1), (1, 2), (1, 1), (2, 1), (1, 0), (2, -1), (1, -1), (1, -2),
                   (0, -1), (-1, -2), (-1, -1), (-2, -1), (-1, 0), (-2, 1), (-1, 1), (-1, 2))
_RAYS = np.array(DISPERSION_RAYS, dtype=np.int64)
_DIRS8 = np.array([(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)],
                  dtype=np.int64)
_AXES = np.array([(0, 1), (1, 0), (1, 1), (1, -1)], dtype=np.int64)


def closest_obstacle_map(occupied: np.ndarray) -> np.ndarray:
    """Euclidean distance [cells] from each cell to the nearest occupied cell (0 on one);
    inf everywhere when nothing is occupied."""
    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    return ndimage.distance_transform_edt(~occupied)


@njit(cache=True)
def cell_visibility(occupied, i, j):
    """Average visibility of cell (i, j) [cells]; NaN on an obstacle or when no ray meets
    one."""
    ny, nx = occupied.shape
    if occupied[i, j]:
        return np.nan
    total = 0.0
    count = 0
    for k in range(8):
        a = _DIRS8[k, 0]
        b = _DIRS8[k, 1]
        r, c = i, j
        run = 0
        hit = False
        while 0 <= r < ny and 0 <= c < nx:
            if occupied[r, c]:
                hit = True
                break
            run += 1
            r += a
            c += b
        if hit:
            total += run
            count += 1
    return total / count if count > 0 else np.nan


@njit(cache=True)
def cell_dispersion(occupied, i, j, radius):
    """Dispersion of cell (i, j): changes between rays that meet an obstacle within
    ``radius`` cells and rays that do not, going once round the 16 rays; NaN on an obstacle."""
    ny, nx = occupied.shape
    if occupied[i, j]:
        return np.nan
    walls = np.zeros(16, dtype=np.bool_)
    for k in range(16):
        a = _RAYS[k, 0]
        b = _RAYS[k, 1]
        per_step = 2 if (abs(a) == 2 or abs(b) == 2) else 1
        steps = (radius + per_step - 1) // per_step
        r, c = i, j
        for _ in range(steps):
            r += a
            c += b
            if r < 0 or c < 0 or r >= ny or c >= nx:
                break
            if occupied[r, c]:
                walls[k] = True
                break
    changes = 0
    for k in range(16):
        if walls[k] != walls[(k + 1) % 16]:
            changes += 1
    return float(changes)


@njit(cache=True)
def cell_characteristic_dimension(occupied, i, j):
    """Free length [cells] through (i, j) along the narrowest of 4 axes, the cell itself not
    counted, diagonal steps sqrt 2; NaN on an obstacle."""
    ny, nx = occupied.shape
    if occupied[i, j]:
        return np.nan
    best = np.inf
    for k in range(4):
        a = _AXES[k, 0]
        b = _AXES[k, 1]
        step = math.hypot(a, b)
        length = 0.0
        for sgn in (1, -1):
            r = i + sgn * a
            c = j + sgn * b
            while 0 <= r < ny and 0 <= c < nx and not occupied[r, c]:
                length += step
                r += sgn * a
                c += sgn * b
        best = min(best, length)
    return best


def tortuosity(path: np.ndarray) -> float:
    """Path length over the distance between its ends [-] (1 for fewer than 2 points or a
    closed path)."""
    p = np.asarray(path, dtype=float)
    if len(p) < 2:
        return 1.0
    arc = float(np.sum(np.hypot(*np.diff(p, axis=0).T)))
    chord = float(np.hypot(*(p[-1] - p[0])))
    return arc / chord if chord > 0 else 1.0


def metric_maps(occupied: np.ndarray, radius: int = DISPERSION_RADIUS) -> dict[str, np.ndarray]:
    """Every cell's value of the four per-cell metrics (NaN on obstacles), for plots."""
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    ny, nx = occ.shape
    out = {"closest_obstacle": closest_obstacle_map(occ).astype(float)}
    for key in ("visibility", "dispersion", "characteristic_dimension"):
        out[key] = np.full((ny, nx), np.nan)
    for i in range(ny):
        for j in range(nx):
            out["visibility"][i, j] = cell_visibility(occ, i, j)
            out["dispersion"][i, j] = cell_dispersion(occ, i, j, radius)
            out["characteristic_dimension"][i, j] = cell_characteristic_dimension(occ, i, j)
    out["closest_obstacle"][occ] = np.nan
    return out


def difficulty_metrics(occupied: np.ndarray, path: np.ndarray,
                       radius: int = DISPERSION_RADIUS) -> DifficultyMetrics:
    """The five metrics of Perille et al. 2020 for ``path`` (K, 2) cells on the C-space
    ``occupied`` (the per-cell ones averaged over the path's cells, NaN-skipping)."""
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    cells = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 0:
        nan = math.nan
        return DifficultyMetrics(nan, nan, nan, nan, nan)
    dist = closest_obstacle_map(occ)
    vals: dict[str, list[float]] = {"c": [], "v": [], "d": [], "w": []}
    for i, j in cells:
        i, j = int(i), int(j)
        vals["c"].append(math.nan if occ[i, j] else float(dist[i, j]))
        vals["v"].append(cell_visibility(occ, i, j))
        vals["d"].append(cell_dispersion(occ, i, j, radius))
        vals["w"].append(cell_characteristic_dimension(occ, i, j))

    def mean(x: list[float]) -> float:
        a = np.asarray(x, dtype=float)
        a = a[np.isfinite(a)]
        return float(a.mean()) if a.size else math.nan

    return DifficultyMetrics(mean(vals["c"]), mean(vals["v"]), mean(vals["d"]), mean(vals["w"]),
                             tortuosity(cells))


__all__ = ["DISPERSION_RADIUS", "DISPERSION_RAYS", "DifficultyMetrics",
           "cell_characteristic_dimension", "cell_dispersion", "cell_visibility",
           "closest_obstacle_map", "difficulty_metrics", "metric_maps", "tortuosity"]
