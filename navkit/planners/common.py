"""Pieces shared by the crowd planners: obstacle points from a scan, preferred velocities,
velocity-obstacle time to collision, and the mapping of a holonomic velocity to a unicycle.

Everything is in the robot frame (x forward, y left) and in SI units.

The velocity-obstacle test follows Fiorini & Shiller, "Motion planning in dynamic environments
using velocity obstacles", IJRR 17(7), 1998: a velocity is inside the obstacle's velocity
obstacle truncated at ``horizon`` when the relative motion reaches the disc of the combined
radius within ``horizon`` seconds.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydantic import Field

from navkit.contract import LaserScan, RobotSpec, Tracks
from navkit.geometry import wrap_angle
from navkit.planners.base import PlannerParams


class CrowdParams(PlannerParams):
    """Parameters shared by the planners that avoid tracked pedestrians and scan points."""

    pedestrian_radius: float = Field(0.35, gt=0, description="radius assumed for every tracked "
                                     "pedestrian [m]")
    safety_margin: float = Field(0.1, ge=0, description="clearance added to every combined "
                                 "radius [m]")
    neighbor_range: float = Field(7.0, gt=0, description="tracked pedestrians farther than this "
                                  "from the robot are ignored [m]")
    obstacle_range: float = Field(3.0, gt=0, description="scan returns farther than this are "
                                  "ignored [m]")


class SteeringParams(CrowdParams):
    """Parameters of the planners that choose a holonomic velocity and map it to the unicycle
    (vo, rvo, orca)."""

    scan_sectors: int = Field(72, ge=1, le=3600, description="the scan is reduced to its "
                              "nearest return in each of this many equal sectors of the full "
                              "circle [-]")
    slowdown_distance: float = Field(1.0, gt=0, description="the preferred speed falls "
                                     "linearly to zero within this distance of the goal [m]")
    heading_time: float = Field(0.5, gt=0, description="time to close the heading error "
                                "towards the chosen velocity in the unicycle mapping [s]")


def obstacle_points(scan: LaserScan, max_range: float, n_sectors: int,
                    exclude: np.ndarray | None = None, exclude_radius: float = 0.0) -> np.ndarray:
    """The nearest scan return in each angular sector, as static obstacle points (M, 2) [m].

    Returns beyond ``max_range`` [m] or below the scan's ``range_min``, and returns within
    ``exclude_radius`` [m] of any of the ``exclude`` positions (N, 2) (the tracked pedestrians,
    handled as moving obstacles), are dropped first. Sectors split the full circle into
    ``n_sectors`` equal parts; points come sorted by sector.
    """
    ex = np.zeros((0, 2)) if exclude is None else np.ascontiguousarray(exclude, dtype=float)
    return _sector_minima(np.ascontiguousarray(scan.ranges, dtype=float),
                          float(scan.angle_min), float(scan.angle_increment),
                          float(scan.range_min), float(max_range), int(n_sectors), ex,
                          float(exclude_radius))


@njit(cache=True)
def _kept_returns(ranges: np.ndarray, angle_min: float, increment: float, range_min: float,
                  max_range: float, exclude: np.ndarray, exclude_radius: float):
    """(x (K,), y (K,), kept (K,)) of every beam [m], robot frame: kept when the return lies
    in [range_min, max_range] and outside ``exclude_radius`` of every ``exclude`` point."""
    n = ranges.shape[0]
    xs = np.zeros(n)
    ys = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    r2 = exclude_radius * exclude_radius
    # only tracks that can be near a return matter
    near = np.zeros(exclude.shape[0], dtype=np.bool_)
    for t in range(exclude.shape[0]):
        near[t] = math.hypot(exclude[t, 0], exclude[t, 1]) <= max_range + exclude_radius
    for k in range(n):
        r = ranges[k]
        if not (r >= range_min and r <= max_range):  # also drops inf and nan
            continue
        a = angle_min + k * increment
        x = r * math.cos(a)
        y = r * math.sin(a)
        keep = True
        for t in range(exclude.shape[0]):
            if near[t]:
                dx = x - exclude[t, 0]
                dy = y - exclude[t, 1]
                if dx * dx + dy * dy <= r2:
                    keep = False
                    break
        ok[k] = keep
        xs[k] = x
        ys[k] = y
    return xs, ys, ok


@njit(cache=True)
def _sector_minima(ranges: np.ndarray, angle_min: float, increment: float, range_min: float,
                   max_range: float, n_sectors: int, exclude: np.ndarray,
                   exclude_radius: float) -> np.ndarray:
    xs, ys, ok = _kept_returns(ranges, angle_min, increment, range_min, max_range, exclude,
                               exclude_radius)
    best = np.full(n_sectors, math.inf)
    px = np.empty(n_sectors)
    py = np.empty(n_sectors)
    two_pi = 2.0 * math.pi
    for k in range(ranges.shape[0]):
        if not ok[k]:
            continue
        r = ranges[k]
        a = angle_min + k * increment
        s = int(((a + math.pi) % two_pi) / two_pi * n_sectors)
        if s >= n_sectors:
            s = n_sectors - 1
        if r < best[s]:
            best[s] = r
            px[s] = xs[k]
            py[s] = ys[k]
    count = 0
    for s in range(n_sectors):
        if best[s] < math.inf:
            count += 1
    out = np.empty((count, 2))
    i = 0
    for s in range(n_sectors):
        if best[s] < math.inf:
            out[i, 0] = px[s]
            out[i, 1] = py[s]
            i += 1
    return out


def border_points(scan: LaserScan, max_range: float, jump: float,
                  exclude: np.ndarray | None = None, exclude_radius: float = 0.0) -> np.ndarray:
    """The nearest point of each border seen in the scan (M, 2) [m], robot frame.

    A *border* is a run of consecutive valid returns whose neighbours differ by at most
    ``jump`` [m] in position; a gap (an invalid or dropped return, or a jump) starts a new one,
    and the last run joins the first when the scan covers the full circle and both ends
    connect. Returns are dropped as in :func:`obstacle_points` (beyond ``max_range``, below
    ``range_min``, within ``exclude_radius`` of an ``exclude`` position). This is the
    "nearest point of border B" of the social force model (Helbing & Molnar 1995), one
    repulsion per wall instead of one per beam.
    """
    ex = np.zeros((0, 2)) if exclude is None else np.ascontiguousarray(exclude, dtype=float)
    full = abs(scan.angle_increment * len(scan.ranges)) >= 2.0 * math.pi - 1e-6
    return _border_minima(np.ascontiguousarray(scan.ranges, dtype=float),
                          float(scan.angle_min), float(scan.angle_increment),
                          float(scan.range_min), float(max_range), float(jump), ex,
                          float(exclude_radius), full)


@njit(cache=True)
def _border_minima(ranges: np.ndarray, angle_min: float, increment: float, range_min: float,
                   max_range: float, jump: float, exclude: np.ndarray, exclude_radius: float,
                   full_circle: bool) -> np.ndarray:
    n = ranges.shape[0]
    xs, ys, ok = _kept_returns(ranges, angle_min, increment, range_min, max_range, exclude,
                               exclude_radius)
    label = np.full(n, -1, dtype=np.int64)
    count = 0
    for k in range(n):
        if not ok[k]:
            continue
        if k > 0 and ok[k - 1] and math.hypot(xs[k] - xs[k - 1], ys[k] - ys[k - 1]) <= jump:
            label[k] = label[k - 1]
        else:
            label[k] = count
            count += 1
    if full_circle and count > 1 and ok[0] and ok[n - 1] and \
            math.hypot(xs[0] - xs[n - 1], ys[0] - ys[n - 1]) <= jump:
        last = label[n - 1]
        for k in range(n):
            if label[k] == last:
                label[k] = 0
        count -= 1
    best = np.full(count + 1, math.inf)
    pick = np.full(count + 1, -1, dtype=np.int64)
    for k in range(n):
        if label[k] >= 0:
            d = xs[k] * xs[k] + ys[k] * ys[k]
            if d < best[label[k]]:
                best[label[k]] = d
                pick[label[k]] = k
    m = 0
    for b in range(count + 1):
        if pick[b] >= 0:
            m += 1
    out = np.empty((m, 2))
    i = 0
    for b in range(count + 1):
        if pick[b] >= 0:
            out[i, 0] = xs[pick[b]]
            out[i, 1] = ys[pick[b]]
            i += 1
    return out


def nearby_tracks(tracks: Tracks, max_range: float, limit: int | None = None) -> np.ndarray:
    """Indices of the tracks within ``max_range`` [m] of the robot, nearest first.

    ``limit`` keeps only that many.
    """
    if len(tracks) == 0:
        return np.zeros(0, dtype=np.int64)
    d = np.hypot(tracks.positions[:, 0], tracks.positions[:, 1])
    idx = np.nonzero(d <= max_range)[0]
    idx = idx[np.argsort(d[idx], kind="stable")]
    return idx if limit is None else idx[:limit]


def preferred_velocity(subgoal: np.ndarray, goal: np.ndarray, speed: float,
                       slowdown_distance: float) -> np.ndarray:
    """Velocity (2,) [m/s] towards ``subgoal`` at ``speed``, slowing near ``goal``.

    The speed falls linearly to zero within ``slowdown_distance`` [m] of the goal (robot frame).
    """
    d = math.hypot(float(subgoal[0]), float(subgoal[1]))
    if d < 1e-9:
        return np.zeros(2)
    scale = min(1.0, math.hypot(float(goal[0]), float(goal[1])) / slowdown_distance)
    return np.asarray(subgoal, dtype=float) / d * speed * scale


def holonomic_to_unicycle(u: np.ndarray, robot: RobotSpec, heading_time: float,
                          fallback_heading: float = 0.0) -> tuple[float, float]:
    """Map a holonomic velocity ``u`` (2,) [m/s] in the robot frame to a unicycle (v, w).

    The robot turns towards ``u`` so as to close the heading error ``theta = atan2(u_y, u_x)``
    in ``heading_time`` [s]: ``w = theta / heading_time``; and it drives at the component of
    ``u`` along its current heading: ``v = |u| cos(theta)`` (zero or negative when ``u`` points
    behind, so a robot with ``v_min = 0`` turns on the spot). Both are clipped to the robot's
    limits. For ``|u| ~ 0`` the robot stops and turns towards ``fallback_heading`` [rad].
    """
    ux, uy = float(u[0]), float(u[1])
    speed = math.hypot(ux, uy)
    if speed < 1e-9:
        theta = float(wrap_angle(fallback_heading))
        v = 0.0
    else:
        theta = math.atan2(uy, ux)
        v = speed * math.cos(theta)
    return robot.clip(v, theta / heading_time)


def unicycle_rollout(v: float, w: float, dt: float, steps: int) -> np.ndarray:
    """Positions (steps, 2) [m] of a unicycle from the origin under constant (v, w), every dt."""
    t = dt * np.arange(1, steps + 1)
    if abs(w) < 1e-9:
        return np.stack([v * t, np.zeros(steps)], axis=1)
    return np.stack([v / w * np.sin(w * t), v / w * (1.0 - np.cos(w * t))], axis=1)


def pedestrian_radii(tracks: Tracks, idx: np.ndarray, radius: float,
                     n_sigma: float) -> np.ndarray:
    """Radii [m] of tracks ``idx``: ``radius`` grown by ``n_sigma`` standard deviations of the
    position uncertainty along its most uncertain direction (largest eigenvalue of the (x, y)
    covariance block)."""
    if idx.shape[0] == 0:
        return np.zeros(0)
    c = tracks.covariances[idx, :2, :2]
    a, b, d = c[:, 0, 0], 0.5 * (c[:, 0, 1] + c[:, 1, 0]), c[:, 1, 1]
    lam = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    return radius + n_sigma * np.sqrt(np.maximum(lam, 0.0))


@njit(cache=True)
def time_to_collision(px: float, py: float, vx: float, vy: float, r: float) -> float:
    """Time [s] until a body moving at relative velocity (vx, vy) [m/s] from the origin first
    touches the disc of radius ``r`` [m] centred at (px, py) [m]; ``inf`` if never.

    Already overlapping: 0 when moving towards the centre, ``inf`` when moving away (or still),
    so that velocities that separate are not penalised.
    """
    c = px * px + py * py - r * r
    b = vx * px + vy * py
    if c <= 0.0:
        return 0.0 if b > 0.0 else math.inf
    if b <= 0.0:
        return math.inf
    a = vx * vx + vy * vy
    disc = b * b - a * c
    if disc < 0.0 or a <= 0.0:
        return math.inf
    # (b - sqrt(disc)) / a, written without cancellation (and finite for tiny a)
    return c / (b + math.sqrt(disc))


@njit(cache=True)
def in_velocity_obstacle(px: float, py: float, vx: float, vy: float, r: float,
                         horizon: float) -> bool:
    """True when relative velocity (vx, vy) [m/s] lies in the velocity obstacle of the disc
    (px, py, r) [m] truncated at ``horizon`` [s] (``inf`` for the full cone).

    For a disc that already overlaps the origin only approaching velocities count (see
    :func:`time_to_collision`).
    """
    return time_to_collision(px, py, vx, vy, r) < horizon


def reachable_tracks(positions: np.ndarray, velocities: np.ndarray, radii: np.ndarray,
                     speed: float, times: np.ndarray, margin: float) -> np.ndarray:
    """Which discs (centres (N, 2) [m] moving at (N, 2) [m/s], radii (N,) [m]) a robot starting
    at the origin, never faster than ``speed`` [m/s], can come within ``margin`` [m] of at one
    of the ``times`` (K,) [s]: a boolean mask (N,). Discs out of reach cannot affect a plan."""
    if positions.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    pred = positions[:, None, :] + times[None, :, None] * velocities[:, None, :]
    gap = np.hypot(pred[..., 0], pred[..., 1]) - radii[:, None]
    return (gap <= speed * times[None, :] + margin).any(axis=1)
