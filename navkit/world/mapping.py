"""Unknown-map navigation: an occupancy map built from lidar scans, and replanning on it.

In the BARN Challenge (Xiao et al., ICRA 2022) the robot gets no map: it knows its odometry
pose and its scans, and the global path must be planned on what it has seen so far.
:class:`ScanMapper` keeps that picture as a log-odds occupancy grid in the odometry frame
(Moravec & Elfes, "High resolution maps from wide angle sonar", ICRA 1985; the inverse sensor
model of Thrun, Burgard & Fox, *Probabilistic Robotics*, 2005, ch. 9) and plans A* paths on it.

Update, per scan: each beam clears the cells it crosses (``miss`` added to their log odds)
up to ``clear_range`` and marks the cell a little beyond its return (``hit``). Within one
scan a cell is updated once, and a mark beats a clear, as in the obstacle layer of ROS
``costmap_2d``, so that the many beams fanning out near the robot do not outweigh the few
that hit a thin obstacle. Log odds are clamped to ``limits`` so that the map can change its
mind.

Planning: a cell becomes an obstacle when its log odds exceed ``occupied_above`` (one hit
marks it) and free again when they fall below ``free_below``;
unseen cells count as free (the optimistic assumption of move_base with unknown space
allowed), so the first plan is the straight line and the path bends as obstacles appear. The
grid's clearance is the Euclidean distance from each cell centre to the nearest obstacle cell
centre minus half a cell (-half a cell on obstacle cells), so :meth:`OccupancyGrid.plan` with
the robot's inflation works on it exactly as on the static map.

Replanning (:meth:`ScanMapper.should_replan`): every ``replan_period`` seconds, and at once
(at most every ``min_replan_interval`` seconds) when an obstacle cell seen since comes within
the inflation of the path ahead of the robot.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navkit.contract import OccupancyGrid
from navkit.scenario import Scenario


class ScanMapper:
    """A log-odds occupancy grid over ``bounds`` (odometry frame) fed with lidar scans.

    ``bounds`` (xmin, ymin, xmax, ymax) [m] is the window the map covers and ``resolution``
    its cell size [m]. ``hit`` / ``miss`` are the log-odds increments of a return and of a
    beam passing through, ``limits`` the clamp. A cell becomes an obstacle when its log odds
    rise above ``occupied_above`` and free again only when they fall below ``free_below``
    (hysteresis, so that cells at an obstacle's edge, grazed by some beams and hit by others,
    do not flicker). ``hit_extension`` [m] pushes the marked point past the return so that it
    lands inside the obstacle; ``clear_range`` [m] is how far a beam clears (None: the lidar's
    maximum range; a return farther out is still marked; unseen cells count as free anyway,
    so clearing far out would only erase obstacles that have gone), and only every
    ``clear_every``-th beam clears (neighbouring beams cross the same cells; every beam
    marks). Clearances are exact up to ``clearance_cap`` [m] and read as that beyond it; they
    shrink at once around new obstacle cells and grow back around freed cells every
    ``free_refresh`` scans (in between they err on the safe side).
    ``replan_period`` [s] and ``min_replan_interval`` [s] drive :meth:`should_replan`.
    """

    def __init__(self, bounds: tuple[float, float, float, float], resolution: float = 0.1, *,
                 hit: float = 0.85, miss: float = -0.4, limits: tuple[float, float] = (-2.0, 2.0),
                 occupied_above: float = 0.0, free_below: float = -0.8,
                 hit_extension: float | None = None, clear_range: float | None = 4.0,
                 clear_every: int = 2,
                 clearance_cap: float = 1.0, free_refresh: int = 10,
                 replan_period: float = 1.0, min_replan_interval: float = 0.25):
        x0, y0, x1, y1 = (float(b) for b in bounds)
        if not (x1 > x0 and y1 > y0):
            raise ValueError("bounds must be (xmin, ymin, xmax, ymax) with xmax > xmin, "
                             "ymax > ymin")
        if resolution <= 0:
            raise ValueError("resolution must be positive [m]")
        if not (hit > 0 > miss):
            raise ValueError("need hit > 0 > miss (log odds)")
        if not (limits[0] < free_below <= occupied_above < limits[1]):
            raise ValueError("need limits[0] < free_below <= occupied_above < limits[1]")
        self.bounds = (x0, y0, x1, y1)
        self.resolution = float(resolution)
        self.origin = (x0, y0)
        self.shape = (int(math.ceil((y1 - y0) / resolution)),
                      int(math.ceil((x1 - x0) / resolution)))
        self.hit = float(hit)
        self.miss = float(miss)
        self.limits = (float(limits[0]), float(limits[1]))
        self.occupied_above = float(occupied_above)
        self.free_below = float(free_below)
        self.hit_extension = 0.5 * self.resolution if hit_extension is None else hit_extension
        self.clear_range = clear_range
        self.clear_every = max(int(clear_every), 1)
        self.replan_period = float(replan_period)
        self.min_replan_interval = float(min_replan_interval)
        self.free_refresh = max(int(free_refresh), 1)
        self._cap_cells = int(math.ceil(clearance_cap / self.resolution))
        self._cap2 = float(self._cap_cells ** 2)
        self.reset()

    @classmethod
    def for_scenario(cls, scenario: Scenario, margin: float = 0.5, **kwargs) -> ScanMapper:
        """A mapper over the scenario's bounds grown by ``margin`` [m] (the odometry frame
        starts aligned with the map frame), with the scenario's ``navigation`` settings."""
        x0, y0, x1, y1 = scenario.world.bounds
        nav = scenario.navigation
        kwargs.setdefault("resolution", nav.map_resolution)
        kwargs.setdefault("replan_period", nav.replan_period)
        return cls((x0 - margin, y0 - margin, x1 + margin, y1 + margin), **kwargs)

    def reset(self) -> None:
        """Forget everything (every cell unknown)."""
        ny, nx = self.shape
        self.logodds = np.zeros(self.shape, dtype=np.float32)
        self._occ = np.zeros(self.shape, dtype=np.bool_)
        self._stamp = np.zeros(self.shape, dtype=np.int64)
        self._touched = np.zeros(0, dtype=np.int64)
        self._freed = np.zeros(ny * nx, dtype=np.int64)
        self._pending = np.zeros(ny * nx, dtype=np.bool_)  # freed, distances not yet grown
        self._n_pending = 0
        self._scan = 0
        self._d2 = np.full(self.shape, self._cap2)
        self._grid: OccupancyGrid | None = None
        self._grid_version = -1
        self.version = 0  # bumped by every update that changed the obstacle set
        self.scans_ = 0
        self.last_plan_time_ = -math.inf
        self.last_plan_version_ = -1

    # -- mapping -----------------------------------------------------------------------------

    def update(self, odom_pose: np.ndarray, ranges: np.ndarray, angles: np.ndarray,
               range_max: float) -> None:
        """Integrate one scan taken at ``odom_pose`` (x, y, theta): beam k at ``angles[k]``
        [rad] in the robot frame returned ``ranges[k]`` [m] (inf: nothing within
        ``range_max``)."""
        r = np.ascontiguousarray(ranges, dtype=float)
        a = np.ascontiguousarray(angles, dtype=float)
        if r.shape != a.shape:
            raise ValueError(f"ranges {r.shape} and angles {a.shape} differ in shape")
        clear = float(range_max if self.clear_range is None else min(self.clear_range,
                                                                      range_max))
        ny, nx = self.shape
        need = r.size * (ny + nx + 3)  # a beam crosses at most ny + nx cells
        if self._touched.size < need:
            self._touched = np.zeros(need, dtype=np.int64)
        self._scan += 1
        x, y, th = (float(v) for v in odom_pose)
        n_on, n_off = _integrate(self.logodds, self._occ, self._stamp, self._touched,
                                 self._freed, self._scan, self.origin[0], self.origin[1],
                                 self.resolution, x, y, th, r, a, clear, self.clear_every,
                                 self.hit_extension,
                                 self.hit, self.miss, self.limits[0], self.limits[1],
                                 self.occupied_above, self.free_below)
        self.scans_ += 1
        if n_off:
            self._pending[self._freed[:n_off]] = True
            self._n_pending += n_off
        if self._n_pending and self.scans_ % self.free_refresh == 0:
            # distances around freed cells grow; until then they read too small (safe)
            cells = np.flatnonzero(self._pending)
            cells = cells[~self._occ.ravel()[cells]]
            if len(cells):
                _refresh_around(self._d2, self._occ, cells, len(cells), self._cap_cells)
            self._pending[:] = False
            self._n_pending = 0
            n_off = len(cells)
        if n_on:
            _stamp_obstacles(self._d2, self._touched, n_on, self._cap_cells)
        if n_on or n_off:
            self.version += 1

    @property
    def occupied(self) -> np.ndarray:
        """Boolean grid (rows along y): cells currently believed to be obstacles (a copy)."""
        return self._occ.copy()

    @property
    def known(self) -> np.ndarray:
        """Boolean grid: cells whose log odds any beam has moved."""
        return self.logodds != 0.0

    @property
    def grid(self) -> OccupancyGrid:
        """The map as an :class:`OccupancyGrid` (cached until the obstacle set changes):
        clearance [m] = distance to the nearest obstacle cell centre - half a cell, at most
        ``clearance_cap`` - half a cell."""
        if self._grid is None or self._grid_version != self.version:
            res = self.resolution
            clearance = np.sqrt(self._d2) * res - 0.5 * res
            clearance.setflags(write=False)
            self._grid = OccupancyGrid(clearance, self.origin, res)
            self._grid_version = self.version
        return self._grid

    # -- planning ----------------------------------------------------------------------------

    def plan(self, start: tuple[float, float] | np.ndarray, goal: tuple[float, float] | np.ndarray,
             inflation: float, time: float | None = None) -> np.ndarray | None:
        """A* path (K, 2) [m] on the current map from ``start`` to ``goal`` keeping
        ``inflation`` [m] from obstacle cells (unknown cells free); None if there is none.

        ``time`` [s], when given, is recorded as the time of this plan for
        :meth:`should_replan`.
        """
        if time is not None:
            self.last_plan_time_ = float(time)
        self.last_plan_version_ = self.version
        s = (float(start[0]), float(start[1]))
        g = (float(goal[0]), float(goal[1]))
        return self.grid.plan(s, g, inflation)

    def path_blocked(self, path: np.ndarray, inflation: float,
                     position: np.ndarray | tuple[float, float] | None = None) -> bool:
        """True when a point of ``path`` (K, 2) [m] lies within ``inflation`` of an obstacle
        cell (by more than half a cell, so that a path along the inflation's edge does not
        flicker). With ``position``, only the path beyond its point nearest the robot counts,
        and points within ``inflation`` + one cell of the robot are ignored (the robot may
        be close to an obstacle where it stands)."""
        pts = _densify(np.asarray(path, dtype=float).reshape(-1, 2), 0.5 * self.resolution)
        if len(pts) == 0:
            return False
        if position is not None:
            px, py = float(position[0]), float(position[1])
            d = np.hypot(pts[:, 0] - px, pts[:, 1] - py)
            k = int(np.argmin(d))
            pts = pts[k:][d[k:] > inflation + self.resolution]
            if len(pts) == 0:
                return False
        grid = self.grid
        ny, nx = self.shape
        j = np.floor((pts[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((pts[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (i >= 0) & (j >= 0) & (i < ny) & (j < nx)
        c = grid.clearance[i[inside], j[inside]]
        return bool(np.any(c < inflation - 0.5 * self.resolution))

    def should_replan(self, time: float, path: np.ndarray | None, position: np.ndarray,
                      inflation: float) -> bool:
        """Replan now? Every ``replan_period`` [s]; sooner (at most every
        ``min_replan_interval`` [s]) when the map changed and now blocks ``path`` ahead of
        ``position``; always when there is no path."""
        since = float(time) - self.last_plan_time_
        if path is None or len(path) < 2 or since >= self.replan_period - 1e-9:
            return True
        if since < self.min_replan_interval - 1e-9 or self.version == self.last_plan_version_:
            return False
        return self.path_blocked(path, inflation, position)


@njit(cache=True)
def _integrate(logodds, occ, stamp, touched, freed, scan, ox, oy, res, x, y, th, ranges,
               angles, clear, clear_every, extension, hit, miss, lo, hi, occupied_above,
               free_below):
    """Clear and mark cells for one scan; each touched cell once, a mark beating a clear.
    Beams are traversed cell by cell (Amanatides & Woo, "A fast voxel traversal algorithm
    for ray tracing", Eurographics 1987).

    Returns (n_on, n_off): the first ``n_on`` entries of ``touched`` are then the cells that
    became obstacles, the first ``n_off`` of ``freed`` those that became free (flat
    indices)."""
    ny, nx = logodds.shape
    miss_code = 2 * scan
    hit_code = 2 * scan + 1
    gx = (x - ox) / res
    gy = (y - oy) / res
    n = 0
    for k in range(ranges.shape[0]):
        r = ranges[k]
        returned = math.isfinite(r)
        length = min(r, clear) if returned else clear
        if length <= 0.0 or (k % clear_every != 0 and not returned):
            continue
        c = math.cos(th + angles[k])
        s = math.sin(th + angles[k])
        if k % clear_every != 0:
            length = 0.0  # this beam only marks its return
        end = length / res
        j = int(math.floor(gx))
        i = int(math.floor(gy))
        if c > 0.0:
            sj, dj, tj = 1, 1.0 / c, (j + 1 - gx) / c
        elif c < 0.0:
            sj, dj, tj = -1, -1.0 / c, (gx - j) / -c
        else:
            sj, dj, tj = 0, math.inf, math.inf
        if s > 0.0:
            si, di, ti = 1, 1.0 / s, (i + 1 - gy) / s
        elif s < 0.0:
            si, di, ti = -1, -1.0 / s, (gy - i) / -s
        else:
            si, di, ti = 0, math.inf, math.inf
        while length > 0.0 and 0 <= i < ny and 0 <= j < nx:
            if stamp[i, j] != miss_code and stamp[i, j] != hit_code:
                stamp[i, j] = miss_code
                touched[n] = i * nx + j
                n += 1
            if tj < ti:
                t = tj
                tj += dj
                j += sj
            else:
                t = ti
                ti += di
                i += si
            if t >= end:
                break
        if returned:
            t = r + extension
            j = int(math.floor((x + t * c - ox) / res))
            i = int(math.floor((y + t * s - oy) / res))
            if 0 <= i < ny and 0 <= j < nx and stamp[i, j] != hit_code:
                if stamp[i, j] != miss_code:
                    touched[n] = i * nx + j
                    n += 1
                stamp[i, j] = hit_code
    n_on = 0
    n_off = 0
    for q in range(n):
        idx = touched[q]
        i = idx // nx
        j = idx % nx
        code = stamp[i, j]
        if code != miss_code and code != hit_code:
            continue  # already applied (a duplicate entry)
        stamp[i, j] = 0
        new = logodds[i, j] + (hit if code == hit_code else miss)
        new = min(max(new, lo), hi)
        logodds[i, j] = new
        if not occ[i, j] and new > occupied_above:
            occ[i, j] = True
            touched[n_on] = idx  # n_on <= q: this entry has been read already
            n_on += 1
        elif occ[i, j] and new < free_below:
            occ[i, j] = False
            freed[n_off] = idx
            n_off += 1
    return n_on, n_off


@njit(cache=True)
def _refresh_around(d2, occ, cells, n, cap):
    """Recompute the capped squared distances [cells^2] within ``cap`` cells of ``n`` freed
    cells (flat indices) from the obstacles within ``2 cap`` of them."""
    ny, nx = d2.shape
    i_lo, i_hi, j_lo, j_hi = ny, -1, nx, -1
    for q in range(n):
        i = cells[q] // nx
        j = cells[q] % nx
        i_lo = min(i_lo, i)
        i_hi = max(i_hi, i)
        j_lo = min(j_lo, j)
        j_hi = max(j_hi, j)
    b0, b1 = max(i_lo - cap, 0), min(i_hi + cap + 1, ny)  # cells that may change
    c0, c1 = max(j_lo - cap, 0), min(j_hi + cap + 1, nx)
    o0, o1 = max(b0 - cap, 0), min(b1 + cap, ny)  # obstacles that may matter
    p0, p1 = max(c0 - cap, 0), min(c1 + cap, nx)
    sub = squared_distance_cells(occ[o0:o1, p0:p1].copy())
    capf = float(cap * cap)
    for i in range(b0, b1):
        for j in range(c0, c1):
            d2[i, j] = min(sub[i - o0, j - p0], capf)


@njit(cache=True)
def _stamp_obstacles(d2, cells, n, cap):
    """Lower the squared distances [cells^2] around ``n`` new obstacle cells (flat indices)
    within ``cap`` cells."""
    ny, nx = d2.shape
    for q in range(n):
        ci = cells[q] // nx
        cj = cells[q] % nx
        for i in range(max(ci - cap, 0), min(ci + cap + 1, ny)):
            di = (i - ci) * (i - ci)
            for j in range(max(cj - cap, 0), min(cj + cap + 1, nx)):
                v = di + (j - cj) * (j - cj)
                if v < d2[i, j]:
                    d2[i, j] = v


@njit(cache=True)
def _distance_1d(f, d, v, z):
    """Squared distance transform of one line (Felzenszwalb & Huttenlocher, "Distance
    transforms of sampled functions", Theory of Computing 8, 2012): d[q] = min_p (q - p)^2
    + f[p]."""
    n = f.shape[0]
    k = 0
    v[0] = 0
    z[0] = -math.inf
    z[1] = math.inf
    for q in range(1, n):
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        while s <= z[k]:
            k -= 1
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = math.inf
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        d[q] = (q - v[k]) * (q - v[k]) + f[v[k]]


@njit(cache=True)
def squared_distance_cells(occupied):
    """Exact squared Euclidean distance [cells^2] from every cell centre to the nearest
    occupied cell centre (about 1e20 when there is none)."""
    ny, nx = occupied.shape
    big = 1e20
    out = np.empty((ny, nx))
    m = max(ny, nx)
    f = np.empty(m)
    d = np.empty(m)
    v = np.empty(m, dtype=np.int64)
    z = np.empty(m + 1)
    for j in range(nx):
        for i in range(ny):
            f[i] = 0.0 if occupied[i, j] else big
        _distance_1d(f[:ny], d[:ny], v, z)
        for i in range(ny):
            out[i, j] = d[i]
    for i in range(ny):
        for j in range(nx):
            f[j] = out[i, j]
        _distance_1d(f[:nx], d[:nx], v, z)
        for j in range(nx):
            out[i, j] = d[j]
    return out


def _densify(path: np.ndarray, step: float) -> np.ndarray:
    """``path`` (K, 2) with points inserted so that consecutive points are at most ``step``
    apart."""
    if len(path) < 2:
        return path
    seg = np.hypot(*np.diff(path, axis=0).T)
    n = np.maximum(np.ceil(seg / step).astype(np.int64), 1)
    t = np.concatenate([np.arange(k) / k for k in n])
    starts = np.repeat(path[:-1], n, axis=0)
    deltas = np.repeat(np.diff(path, axis=0), n, axis=0)
    return np.vstack([starts + deltas * t[:, None], path[-1:]])


def beam_angles(angle_min: float, angle_increment: float, n: int) -> np.ndarray:
    """The robot-frame angles [rad] of a scan's ``n`` beams."""
    return angle_min + angle_increment * np.arange(n)


__all__ = ["ScanMapper", "beam_angles"]
