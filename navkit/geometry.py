"""Pure 2D geometry kernels: rays, segments, circles. No state, no simulator types.

Static geometry is passed around in two flat arrays so that the kernels can be compiled
with numba:

* ``segments``: shape (S, 4), rows ``[x1, y1, x2, y2]`` in metres (walls, polygon and box edges);
* ``circles``: shape (C, 3), rows ``[cx, cy, radius]`` in metres (round obstacles, pedestrians).

Angles are in radians, counter-clockwise from the x axis. A ray that hits nothing returns
``inf``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def wrap_angle(a: float) -> float:
    """Wrap an angle to [-pi, pi) [rad]."""
    return (a + math.pi) % TWO_PI - math.pi


@njit(cache=True, inline="always")
def _ray_segment(ox, oy, dx, dy, x1, y1, x2, y2) -> float:
    """Distance along the unit ray (ox, oy) + t (dx, dy) to the segment, or inf."""
    ex = x2 - x1
    ey = y2 - y1
    den = dx * ey - dy * ex
    if den == 0.0:
        return math.inf
    wx = x1 - ox
    wy = y1 - oy
    t = (wx * ey - wy * ex) / den
    u = (wx * dy - wy * dx) / den
    if t >= 0.0 and -1e-12 <= u <= 1.0 + 1e-12:
        return t
    return math.inf


@njit(cache=True, inline="always")
def _ray_circle(ox, oy, dx, dy, cx, cy, r) -> float:
    """Distance along the unit ray to the first crossing of the circle, or inf."""
    wx = cx - ox
    wy = cy - oy
    b = wx * dx + wy * dy
    c = wx * wx + wy * wy - r * r
    disc = b * b - c
    if disc < 0.0:
        return math.inf
    t = b - math.sqrt(disc)
    if t < 0.0:
        return math.inf
    return t


@njit(cache=True)
def _beam_range(lo: float, hi: float, start: float, step: float, n: int):
    """Index bounds of beams whose angle lies in [lo, hi].

    Beam k has relative angle ``start + k * step``. Returns up to three (k0, k1) pairs for the
    interval shifted by -2pi, 0, +2pi (an interval can wrap around behind the sensor).
    """
    out = np.empty((3, 2), dtype=np.int64)
    for j in range(3):
        shift = (j - 1) * TWO_PI
        k0 = int(math.ceil((lo + shift - start) / step - 1e-9))
        k1 = int(math.floor((hi + shift - start) / step + 1e-9))
        if k0 < 0:
            k0 = 0
        if k1 > n - 1:
            k1 = n - 1
        out[j, 0] = k0
        out[j, 1] = k1
    return out


@njit(cache=True)
def cast_scan(
    ox: float,
    oy: float,
    heading: float,
    fov: float,
    n_beams: int,
    max_range: float,
    segments: np.ndarray,
    circles: np.ndarray,
) -> np.ndarray:
    """Ranges of ``n_beams`` evenly spaced beams over ``fov`` centred on ``heading``.

    Beam 0 points at ``heading - fov/2``, the last at ``heading + fov/2``. Each primitive is
    tested only against the beams inside the angle it subtends, so the cost grows with the
    number of beams a primitive covers rather than beams x primitives. Returns ranges [m];
    ``inf`` where nothing lies within ``max_range``.
    """
    ranges = np.full(n_beams, math.inf)
    if n_beams == 0:
        return ranges
    step = fov / (n_beams - 1) if n_beams > 1 else 1.0
    start = -0.5 * fov
    cos_b = np.empty(n_beams)
    sin_b = np.empty(n_beams)
    for k in range(n_beams):
        a = heading + start + k * step
        cos_b[k] = math.cos(a)
        sin_b[k] = math.sin(a)
    for i in range(segments.shape[0]):
        x1 = segments[i, 0]
        y1 = segments[i, 1]
        x2 = segments[i, 2]
        y2 = segments[i, 3]
        # Skip segments entirely beyond range.
        ex = x2 - x1
        ey = y2 - y1
        ll = ex * ex + ey * ey
        u = ((ox - x1) * ex + (oy - y1) * ey) / ll if ll > 0.0 else 0.0
        u = min(1.0, max(0.0, u))
        qx = x1 + u * ex - ox
        qy = y1 + u * ey - oy
        if qx * qx + qy * qy > max_range * max_range:
            continue
        a1 = wrap_angle(math.atan2(y1 - oy, x1 - ox) - heading)
        a2 = wrap_angle(math.atan2(y2 - oy, x2 - ox) - heading)
        d = wrap_angle(a2 - a1)
        lo = a1 if d >= 0.0 else a2
        hi = lo + abs(d)
        bounds = _beam_range(lo, hi, start, step, n_beams)
        for j in range(3):
            for k in range(bounds[j, 0], bounds[j, 1] + 1):
                t = _ray_segment(ox, oy, cos_b[k], sin_b[k], x1, y1, x2, y2)
                if t < ranges[k]:
                    ranges[k] = t
    for i in range(circles.shape[0]):
        cx = circles[i, 0] - ox
        cy = circles[i, 1] - oy
        r = circles[i, 2]
        dist = math.sqrt(cx * cx + cy * cy)
        if dist <= r or dist - r > max_range:
            continue
        half = math.asin(r / dist)
        ca = wrap_angle(math.atan2(cy, cx) - heading)
        bounds = _beam_range(ca - half, ca + half, start, step, n_beams)
        for j in range(3):
            for k in range(bounds[j, 0], bounds[j, 1] + 1):
                t = _ray_circle(ox, oy, cos_b[k], sin_b[k], circles[i, 0], circles[i, 1], r)
                if t < ranges[k]:
                    ranges[k] = t
    for k in range(n_beams):
        if ranges[k] > max_range:
            ranges[k] = math.inf
    return ranges


@njit(cache=True)
def cast_rays_brute(
    ox: float, oy: float, angles: np.ndarray, segments: np.ndarray, circles: np.ndarray
) -> np.ndarray:
    """Reference ray caster: every ray against every primitive (absolute angles [rad])."""
    out = np.full(angles.shape[0], math.inf)
    for k in range(angles.shape[0]):
        dx = math.cos(angles[k])
        dy = math.sin(angles[k])
        best = math.inf
        for i in range(segments.shape[0]):
            t = _ray_segment(ox, oy, dx, dy, segments[i, 0], segments[i, 1], segments[i, 2],
                             segments[i, 3])
            if t < best:
                best = t
        for i in range(circles.shape[0]):
            cx = circles[i, 0] - ox
            cy = circles[i, 1] - oy
            if cx * cx + cy * cy <= circles[i, 2] ** 2:
                continue
            t = _ray_circle(ox, oy, dx, dy, circles[i, 0], circles[i, 1], circles[i, 2])
            if t < best:
                best = t
        out[k] = best
    return out


@njit(cache=True, inline="always")
def closest_point_on_segment(px, py, x1, y1, x2, y2):
    """Closest point (qx, qy) on segment (x1, y1)-(x2, y2) to point (px, py)."""
    ex = x2 - x1
    ey = y2 - y1
    ll = ex * ex + ey * ey
    u = ((px - x1) * ex + (py - y1) * ey) / ll if ll > 0.0 else 0.0
    if u < 0.0:
        u = 0.0
    elif u > 1.0:
        u = 1.0
    return x1 + u * ex, y1 + u * ey


@njit(cache=True)
def nearest_static_point(px: float, py: float, segments: np.ndarray, circles: np.ndarray):
    """Nearest point of the static geometry to (px, py): returns (distance, qx, qy) [m].

    Distance to a circle is measured to its rim (negative inside). ``inf`` when empty.
    """
    best = math.inf
    bx = px
    by = py
    for i in range(segments.shape[0]):
        qx, qy = closest_point_on_segment(px, py, segments[i, 0], segments[i, 1],
                                          segments[i, 2], segments[i, 3])
        d = math.hypot(px - qx, py - qy)
        if d < best:
            best = d
            bx = qx
            by = qy
    for i in range(circles.shape[0]):
        dx = px - circles[i, 0]
        dy = py - circles[i, 1]
        dc = math.hypot(dx, dy)
        d = dc - circles[i, 2]
        if d < best:
            best = d
            if dc > 0.0:
                bx = circles[i, 0] + dx / dc * circles[i, 2]
                by = circles[i, 1] + dy / dc * circles[i, 2]
            else:
                bx = circles[i, 0] + circles[i, 2]
                by = circles[i, 1]
    return best, bx, by


@njit(cache=True)
def distances_to_static(points: np.ndarray, segments: np.ndarray,
                        circles: np.ndarray) -> np.ndarray:
    """Distance [m] from each point (N, 2) to the nearest static primitive."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        d, _, _ = nearest_static_point(points[i, 0], points[i, 1], segments, circles)
        out[i] = d
    return out


@njit(cache=True)
def segment_blocked(
    ax: float, ay: float, bx: float, by: float, segments: np.ndarray, circles: np.ndarray,
    skip_circle: int = -1,
) -> bool:
    """True when the open segment a-b crosses a static segment or a circle (line of sight).

    ``skip_circle`` excludes one circle (the target itself when checking visibility).
    """
    dx = bx - ax
    dy = by - ay
    length = math.hypot(dx, dy)
    if length == 0.0:
        return False
    ux = dx / length
    uy = dy / length
    for i in range(segments.shape[0]):
        t = _ray_segment(ax, ay, ux, uy, segments[i, 0], segments[i, 1], segments[i, 2],
                         segments[i, 3])
        if t < length:
            return True
    for i in range(circles.shape[0]):
        if i == skip_circle:
            continue
        t = _ray_circle(ax, ay, ux, uy, circles[i, 0], circles[i, 1], circles[i, 2])
        if t < length:
            return True
    return False


def box_segments(cx: float, cy: float, w: float, h: float, angle: float = 0.0) -> np.ndarray:
    """The four edges (4, 4) of a w x h box [m] centred at (cx, cy), rotated by angle [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    hw, hh = 0.5 * w, 0.5 * h
    corners = [(-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh)]
    pts = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners]
    return polygon_segments(np.array(pts), closed=True)


def polygon_segments(points: np.ndarray, closed: bool) -> np.ndarray:
    """Edges (K, 4) of a polyline; ``closed`` adds the edge from the last point to the first."""
    pts = np.asarray(points, dtype=float)
    if closed and not np.allclose(pts[0], pts[-1]):
        pts = np.vstack([pts, pts[:1]])
    return np.hstack([pts[:-1], pts[1:]])


def rotate_into_frame(points: np.ndarray, x: float, y: float, theta: float) -> np.ndarray:
    """Express world points (N, 2) in the frame at (x, y) with heading theta [rad]."""
    c, s = math.cos(theta), math.sin(theta)
    d = np.asarray(points, dtype=float) - (x, y)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def rotate_vectors(vectors: np.ndarray, theta: float) -> np.ndarray:
    """Rotate vectors (N, 2) by -theta: world velocities into a frame with heading theta."""
    c, s = math.cos(theta), math.sin(theta)
    v = np.asarray(vectors, dtype=float)
    return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], axis=1)


def path_length(path: np.ndarray | None) -> float:
    """Length [m] of a polyline (K, 2); 0 for None or fewer than two points."""
    if path is None or len(path) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
