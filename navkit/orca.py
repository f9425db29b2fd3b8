"""ORCA half-planes and the linear programs that solve them (pure kernels, numba).

Optimal reciprocal collision avoidance: J. van den Berg, S. J. Guy, M. Lin and D. Manocha,
"Reciprocal n-body collision avoidance", Robotics Research (ISRR 2009), Springer STAR 70,
pp. 3-19, 2011. Used by the ``orca`` planner (:mod:`navkit.planners.orca`) and by the ORCA
crowd model (:mod:`navkit.crowd.orca_crowd`).

Each obstacle contributes a half-plane of permitted velocities (its ORCA line): let ``u`` be
the smallest change of the relative velocity that takes it out of the velocity obstacle
truncated at the time horizon, and ``n`` the outward normal there; the permitted velocities
are ``{v : (v - (v_A + c u)) . n >= 0}`` with responsibility ``c`` (1/2 when the other side is
assumed to do its half, 1 for static or non-cooperating obstacles). The new velocity is the
one nearest the preferred velocity inside every half-plane and the speed disc, found by the
incremental 2D linear program (de Berg et al., Computational Geometry, ch. 4, with a circular
constraint). When the half-planes have no common point, the 3D linear program of the paper's
section 5.2 picks the velocity that violates the soft half-planes least (the largest distance
to any violated line is minimal) while the hard ones stay satisfied.

Lines are stored as rows ``[px, py, dx, dy]``: a point on the line and its unit direction; the
permitted side is the left of the direction (``det(d, v - p) >= 0``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

EPS = 1e-9


@njit(cache=True, inline="always")
def det2(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


@njit(cache=True)
def orca_line(px: float, py: float, vx: float, vy: float, r: float, tau: float, dt: float,
              responsibility: float, ox: float, oy: float) -> np.ndarray:
    """The ORCA line ``[px, py, dx, dy]`` of one obstacle (see the module docstring).

    (px, py) [m]: obstacle position relative to the robot; (vx, vy) [m/s]: the robot's velocity
    relative to the obstacle's; ``r`` [m] combined radius; ``tau`` [s] time horizon; ``dt`` [s]
    the control period, used instead of ``tau`` when the discs already overlap (leave the
    overlap within one period); ``responsibility`` [-] the share of the change taken; (ox, oy)
    [m/s] the robot's own current velocity, around which the half-plane is placed.
    """
    dist_sq = px * px + py * py
    r_sq = r * r
    if dist_sq > r_sq:
        inv_tau = 1.0 / tau
        # w: from the centre of the truncation disc (p / tau) to the relative velocity
        wx = vx - inv_tau * px
        wy = vy - inv_tau * py
        w_len_sq = wx * wx + wy * wy
        dot = wx * px + wy * py
        if dot < 0.0 and dot * dot > r_sq * w_len_sq:
            # nearest boundary point on the truncation arc
            w_len = math.sqrt(w_len_sq)
            nx = wx / w_len
            ny = wy / w_len
            dx, dy = ny, -nx
            scale = r * inv_tau - w_len
            ux, uy = scale * nx, scale * ny
        else:
            # nearest boundary point on a leg of the cone
            leg = math.sqrt(dist_sq - r_sq)
            if det2(px, py, wx, wy) > 0.0:  # left leg
                dx = (px * leg - py * r) / dist_sq
                dy = (px * r + py * leg) / dist_sq
            else:  # right leg, direction reversed so that the permitted side is on its left
                dx = -(px * leg + py * r) / dist_sq
                dy = -(-px * r + py * leg) / dist_sq
            proj = vx * dx + vy * dy
            ux = proj * dx - vx
            uy = proj * dy - vy
    else:
        inv_dt = 1.0 / dt
        wx = vx - inv_dt * px
        wy = vy - inv_dt * py
        w_len = math.sqrt(wx * wx + wy * wy)
        if w_len < EPS:  # concentric: push straight back along -p (or x if p = 0)
            d = math.sqrt(dist_sq)
            nx, ny = (-px / d, -py / d) if d > EPS else (-1.0, 0.0)
            w_len = 0.0
        else:
            nx = wx / w_len
            ny = wy / w_len
        dx, dy = ny, -nx
        scale = r * inv_dt - w_len
        ux, uy = scale * nx, scale * ny
    out = np.empty(4)
    out[0] = ox + responsibility * ux
    out[1] = oy + responsibility * uy
    out[2] = dx
    out[3] = dy
    return out


@njit(cache=True)
def _lp1(lines: np.ndarray, i: int, radius: float, opt: np.ndarray, direction_opt: bool,
         result: np.ndarray) -> bool:
    """Optimise on line i subject to lines[:i] and the disc; writes ``result``; False if empty."""
    px, py, dx, dy = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:
        return False
    sq = math.sqrt(disc)
    t_left = -dot - sq
    t_right = -dot + sq
    for j in range(i):
        qx, qy, ex, ey = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
        denom = det2(dx, dy, ex, ey)
        numer = det2(ex, ey, px - qx, py - qy)
        if abs(denom) <= EPS:
            if numer < 0.0:
                return False
            continue
        t = numer / denom
        if denom >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False
    if direction_opt:
        t = t_right if opt[0] * dx + opt[1] * dy > 0.0 else t_left
    else:
        t = dx * (opt[0] - px) + dy * (opt[1] - py)
        t = min(max(t, t_left), t_right)
    result[0] = px + t * dx
    result[1] = py + t * dy
    return True


@njit(cache=True)
def _lp2(lines: np.ndarray, radius: float, opt: np.ndarray, direction_opt: bool,
         result: np.ndarray) -> int:
    """Incremental 2D LP; returns len(lines) on success, else the index of the failing line.

    Without ``direction_opt`` it finds the point nearest ``opt`` in the disc and every
    half-plane; with it, the point furthest along the unit direction ``opt``.
    """
    if direction_opt:
        result[0] = opt[0] * radius
        result[1] = opt[1] * radius
    else:
        n = math.hypot(opt[0], opt[1])
        s = radius / n if n > radius else 1.0
        result[0] = opt[0] * s
        result[1] = opt[1] * s
    backup = np.empty(2)
    for i in range(lines.shape[0]):
        if det2(lines[i, 2], lines[i, 3], lines[i, 0] - result[0], lines[i, 1] - result[1]) > 0.0:
            backup[:] = result
            if not _lp1(lines, i, radius, opt, direction_opt, result):
                result[:] = backup
                return i
    return lines.shape[0]


@njit(cache=True)
def _lp3(lines: np.ndarray, n_hard: int, begin: int, radius: float, result: np.ndarray) -> None:
    """Minimise the largest violation of lines[n_hard:] keeping lines[:n_hard] hard (3D LP)."""
    distance = 0.0
    proj = np.empty((lines.shape[0], 4))
    opt = np.empty(2)
    backup = np.empty(2)
    for i in range(begin, lines.shape[0]):
        px, py, dx, dy = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        if det2(dx, dy, px - result[0], py - result[1]) <= distance:
            continue
        m = n_hard
        proj[:n_hard] = lines[:n_hard]
        for j in range(n_hard, i):
            qx, qy, ex, ey = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
            det = det2(dx, dy, ex, ey)
            if abs(det) <= EPS:
                if dx * ex + dy * ey > 0.0:
                    continue  # same direction: line j is never the binding one here
                bx = 0.5 * (px + qx)
                by = 0.5 * (py + qy)
            else:
                t = det2(ex, ey, px - qx, py - qy) / det
                bx = px + t * dx
                by = py + t * dy
            ddx = ex - dx
            ddy = ey - dy
            dl = math.hypot(ddx, ddy)
            proj[m, 0] = bx
            proj[m, 1] = by
            proj[m, 2] = ddx / dl
            proj[m, 3] = ddy / dl
            m += 1
        opt[0] = -dy
        opt[1] = dx
        backup[:] = result
        if _lp2(proj[:m], radius, opt, True, result) < m:
            result[:] = backup  # only round-off can get here
        distance = det2(dx, dy, px - result[0], py - result[1])


@njit(cache=True)
def solve_orca(lines: np.ndarray, n_hard: int, radius: float,
               preferred: np.ndarray) -> tuple[np.ndarray, bool]:
    """The velocity nearest ``preferred`` within speed ``radius`` and every half-plane.

    ``lines[:n_hard]`` are hard (static obstacles); when all lines cannot be met, the result
    minimises the largest violation of the others. Returns (velocity (2,), feasible).
    """
    result = np.zeros(2)
    fail = _lp2(lines, radius, preferred, False, result)
    if fail < lines.shape[0]:
        _lp3(lines, n_hard, fail, radius, result)
        return result, False
    return result, True


@njit(cache=True)
def all_feasible(lines: np.ndarray, radius: float, preferred: np.ndarray) -> bool:
    """True when every half-plane and the speed disc of ``radius`` share a point."""
    probe = np.zeros(2)
    return _lp2(lines, radius, preferred, False, probe) == lines.shape[0]


@njit(cache=True, inline="always")
def _leg_left(px: float, py: float, dist_sq: float, r: float) -> tuple[float, float]:
    leg = math.sqrt(max(dist_sq - r * r, 0.0))
    return (px * leg - py * r) / dist_sq, (px * r + py * leg) / dist_sq


@njit(cache=True, inline="always")
def _leg_right(px: float, py: float, dist_sq: float, r: float) -> tuple[float, float]:
    leg = math.sqrt(max(dist_sq - r * r, 0.0))
    return (px * leg + py * r) / dist_sq, (-px * r + py * leg) / dist_sq


@njit(cache=True)
def segment_obstacle_line(ax: float, ay: float, bx: float, by: float, vx: float, vy: float,
                          r: float, tau: float, lines: np.ndarray, m: int) -> int:
    """Append the obstacle ORCA line of the wall segment a-b to ``lines[m]``; returns the new
    count (``m`` when the segment adds nothing).

    RVO2's obstacle lines (van den Berg et al. 2011, and ``Agent::computeNewVelocity`` of the
    RVO2 library) for one segment taken as a two-vertex obstacle, both vertices convex:
    (ax, ay), (bx, by) [m] the end points relative to the agent; (vx, vy) [m/s] its current
    velocity; ``r`` [m] its radius; ``tau`` [s] the obstacle time horizon. The segment's
    velocity obstacle (the agent's disc reaching it within ``tau``) is cut off by a line
    through the point of its boundary nearest the current velocity (cut-off circle at a
    vertex, cut-off line along the segment, or a leg); already touching, the line only stops
    motion into the wall. Lines already in ``lines[:m]`` that exclude the whole obstacle make it
    redundant (RVO2's "already covered" test). Static: responsibility 1.
    """
    # orient the segment so that the agent is on its right, as RVO2 sees an obstacle edge
    if det2(bx - ax, by - ay, -ax, -ay) > 0.0:
        ax, ay, bx, by = bx, by, ax, ay
    inv_tau = 1.0 / tau
    for j in range(m):
        qx, qy, ex, ey = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
        if (det2(inv_tau * ax - qx, inv_tau * ay - qy, ex, ey) - inv_tau * r >= -1e-5
                and det2(inv_tau * bx - qx, inv_tau * by - qy, ex, ey) - inv_tau * r >= -1e-5):
            return m
    ox, oy = bx - ax, by - ay
    olen = math.hypot(ox, oy)
    if olen < EPS:
        return m
    d1x, d1y = ox / olen, oy / olen  # direction of vertex 1; vertex 2's is -d1
    dist1 = ax * ax + ay * ay
    dist2 = bx * bx + by * by
    r_sq = r * r
    s = (-ax * ox - ay * oy) / (olen * olen)
    lx, ly = -ax - s * ox, -ay - s * oy
    dist_line = lx * lx + ly * ly
    if s < 0.0 and dist1 <= r_sq:  # touching vertex 1
        n = math.sqrt(dist1)
        return _put(lines, m, 0.0, 0.0, -ay / n, ax / n) if n > EPS else m
    if s > 1.0 and dist2 <= r_sq:  # touching vertex 2 (its neighbour, vertex 1, lies behind)
        n = math.sqrt(dist2)
        if n > EPS and det2(bx, by, -d1x, -d1y) >= 0.0:
            return _put(lines, m, 0.0, 0.0, -by / n, bx / n)
        return m
    if 0.0 <= s <= 1.0 and dist_line <= r_sq:  # touching the segment
        return _put(lines, m, 0.0, 0.0, -d1x, -d1y)
    # legs of the velocity obstacle; seen obliquely, both come from one vertex
    single = False
    c1x, c1y, c2x, c2y = ax, ay, bx, by  # vertices of obstacle1 and obstacle2
    dir1x, dir1y = d1x, d1y  # obstacle1's direction
    nb_x, nb_y = d1x, d1y  # minus the direction of obstacle1's previous vertex
    dir2x, dir2y = -d1x, -d1y  # obstacle2's direction
    if s < 0.0 and dist_line <= r_sq:
        single = True
        c2x, c2y = ax, ay
        dir2x, dir2y = d1x, d1y
        llx, lly = _leg_left(ax, ay, dist1, r)
        rlx, rly = _leg_right(ax, ay, dist1, r)
    elif s > 1.0 and dist_line <= r_sq:
        single = True
        c1x, c1y = bx, by
        dir1x, dir1y = -d1x, -d1y
        nb_x, nb_y = -d1x, -d1y
        llx, lly = _leg_left(bx, by, dist2, r)
        rlx, rly = _leg_right(bx, by, dist2, r)
    else:
        llx, lly = _leg_left(ax, ay, dist1, r)
        rlx, rly = _leg_right(bx, by, dist2, r)
    # a leg never points into the neighbouring edge: that edge's cut-off is used instead,
    # and a velocity projected on such a "foreign" leg adds no constraint
    left_foreign = False
    right_foreign = False
    if det2(llx, lly, nb_x, nb_y) >= 0.0:
        llx, lly = nb_x, nb_y
        left_foreign = True
    if det2(rlx, rly, dir2x, dir2y) <= 0.0:
        rlx, rly = dir2x, dir2y
        right_foreign = True
    lcx, lcy = inv_tau * c1x, inv_tau * c1y
    rcx, rcy = inv_tau * c2x, inv_tau * c2y
    cvx, cvy = rcx - lcx, rcy - lcy
    if single:
        t = 0.5
    else:
        t = ((vx - lcx) * cvx + (vy - lcy) * cvy) / (cvx * cvx + cvy * cvy)
    t_left = (vx - lcx) * llx + (vy - lcy) * lly
    t_right = (vx - rcx) * rlx + (vy - rcy) * rly
    rt = r * inv_tau
    if (t < 0.0 and t_left < 0.0) or (single and t_left < 0.0 and t_right < 0.0):
        return _cutoff_circle_line(lines, m, vx, vy, lcx, lcy, rt)  # left cut-off circle
    if t > 1.0 and t_right < 0.0:
        return _cutoff_circle_line(lines, m, vx, vy, rcx, rcy, rt)  # right cut-off circle
    inf = math.inf
    d_cut = inf
    if not (t < 0.0 or t > 1.0 or single):
        ex, ey = vx - (lcx + t * cvx), vy - (lcy + t * cvy)
        d_cut = ex * ex + ey * ey
    d_left = inf
    if t_left >= 0.0:
        ex, ey = vx - (lcx + t_left * llx), vy - (lcy + t_left * lly)
        d_left = ex * ex + ey * ey
    d_right = inf
    if t_right >= 0.0:
        ex, ey = vx - (rcx + t_right * rlx), vy - (rcy + t_right * rly)
        d_right = ex * ex + ey * ey
    if d_cut <= d_left and d_cut <= d_right:  # the cut-off line along the segment
        dx, dy = -dir1x, -dir1y
        return _put(lines, m, lcx - rt * dy, lcy + rt * dx, dx, dy)
    if d_left <= d_right:
        if left_foreign:
            return m
        return _put(lines, m, lcx - rt * lly, lcy + rt * llx, llx, lly)
    if right_foreign:
        return m
    dx, dy = -rlx, -rly
    return _put(lines, m, rcx - rt * dy, rcy + rt * dx, dx, dy)


@njit(cache=True, inline="always")
def _cutoff_circle_line(lines: np.ndarray, m: int, vx: float, vy: float, cx: float, cy: float,
                        rt: float) -> int:
    """The line of a cut-off circle of centre (cx, cy) and radius ``rt`` projected from the
    velocity (vx, vy): through the circle's point nearest it, along its tangent; no line when
    the velocity is the centre."""
    wx, wy = vx - cx, vy - cy
    wl = math.hypot(wx, wy)
    if wl < EPS:
        return m
    wx, wy = wx / wl, wy / wl
    return _put(lines, m, cx + rt * wx, cy + rt * wy, wy, -wx)


@njit(cache=True, inline="always")
def _put(lines: np.ndarray, m: int, px: float, py: float, dx: float, dy: float) -> int:
    lines[m, 0] = px
    lines[m, 1] = py
    lines[m, 2] = dx
    lines[m, 3] = dy
    return m + 1
