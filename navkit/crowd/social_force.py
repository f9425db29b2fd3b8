"""Social force pedestrian model as configured in PEDSIM.

Desired force with relaxation time (Helbing & Molnar 1995), the pedestrian-pedestrian
interaction of Moussaid et al. 2009 ("Experimental study of the behavioural mechanisms
underlying self-organization in human crowds", with lambda, gamma, n, n'), the exponential
obstacle force, an along-wall force, the group forces of Moussaid et al. 2010 (gaze,
coherence, repulsion), a small random force, and the robot seen as a neighbour at a fraction
of its true distance (PEDSIM's robot treatment in pedsim_ros).

The group forces come in two forms, chosen by :attr:`SocialForceParams.group_model` (a
scenario's ``crowd.group_model``): ``"moussaid2010"`` (the default since navkit 0.2),
the formulas of Moussaid, Perozo, Garnier, Helbing & Theraulaz 2010 ("The walking behaviour
of pedestrian social groups and its impact on crowd dynamics", PLoS ONE 5(4) e10047) with the
constants of PEDSIM's paper versions (pedsim_ros ``groupgazeforce.cpp``,
``groupcoherenceforce.cpp``, ``grouprepulsionforce.cpp``): see
:func:`moussaid2010_group_force`, and ``"navkit"``, navkit 0.1's variant (every table of
navkit 0.1 was computed with it); docs/simulation.md lists the differences.

Beyond PEDSIM, a short-range body force between pedestrians and from the robot (Helbing,
Farkas & Vicsek 2000, "Simulating dynamical features of escape panic"):
A/m exp((r_ij - d_ij) / B) with A/m = 25 m/s^2 between pedestrians, 5 m/s^2 from the robot,
B = 0.08 m. Without it pedestrians graze even a standing robot.

Units: metres, seconds; forces are accelerations [m/s^2] (unit mass).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from navkit.world.static_index import nearest_point_indexed

GROUP_MODELS = ("navkit", "moussaid2010")  # index = the int flag in the packed tuple


@dataclass(frozen=True)
class SocialForceParams:
    """PEDSIM's constants (see the DRL-VO reference). Weights are dimensionless factors."""

    relaxation_time: float = 0.5  # [s]
    lambda_: float = 2.0  # weight of the velocity difference in the interaction direction
    gamma: float = 0.35  # interaction range per unit interaction length
    n: float = 2.0  # angular interaction exponent (angle force)
    n_prime: float = 3.0  # angular interaction exponent (velocity force)
    neighbourhood: float = 10.0  # [m]
    w_desired: float = 1.0
    w_obstacle: float = 10.0
    sigma_obstacle: float = 0.2  # [m]
    w_social: float = 5.1
    w_gaze: float = 3.0
    w_coherence: float = 2.0
    w_repulsion: float = 1.0
    w_random: float = 0.1
    w_along_wall: float = 2.0
    along_wall_range: float = 1.0  # [m] from a wall where the along-wall force acts
    robot_distance_scale: float = 0.5  # the robot is seen at this fraction of its distance
    body_strength: float = 25.0  # [m/s^2] Helbing 2000 body repulsion A/m (2000 N / 80 kg)
    body_range: float = 0.08  # [m] Helbing 2000 B
    robot_body_strength: float = 5.0  # [m/s^2] the same body force from the robot, weaker
    max_speed_factor: float = 1.3  # speed capped at this times the desired speed
    # group terms: "moussaid2010" (default; the paper's formulas with PEDSIM's constants) or
    # "navkit" (navkit 0.1's variant); the three constants below act in "moussaid2010" only
    group_model: str = "moussaid2010"
    group_vision_angle: float = 90.0  # [deg] half-angle of the vision field (PEDSIM: 90)
    group_attraction_spacing: float = 0.5  # [m] attraction beyond (N - 1) x this (PEDSIM)
    group_repulsion_range: float = 0.5  # [m] members closer than this repel (PEDSIM)

    def __post_init__(self) -> None:
        if self.group_model not in GROUP_MODELS:
            raise ValueError(f"group_model: unknown group model {self.group_model!r}; "
                             f"expected one of {', '.join(map(repr, GROUP_MODELS))}")


@njit(cache=True, inline="always", fastmath=True)
def _interaction(dx, dy, dvx, dvy, lam, gamma, n, n_prime):
    """Moussaid 2009 force on i from j; (dx, dy) from i to j, (dvx, dvy) = v_i - v_j."""
    dist = math.hypot(dx, dy)
    if dist < 1e-9:
        return 0.0, 0.0
    ex = dx / dist
    ey = dy / dist
    ix = lam * dvx + ex
    iy = lam * dvy + ey
    il = math.hypot(ix, iy)
    if il < 1e-9:
        return 0.0, 0.0
    tx = ix / il
    ty = iy / il
    theta = math.atan2(tx * ey - ty * ex, tx * ex + ty * ey)  # angle from t to e
    b = gamma * il
    f_v = -math.exp(-dist / b - (n_prime * b * theta) ** 2)
    sign = 1.0 if theta > 0.0 else (-1.0 if theta < 0.0 else 0.0)
    f_a = -sign * math.exp(-dist / b - (n * b * theta) ** 2)
    # left normal of t is (-ty, tx)
    return f_v * tx + f_a * (-ty), f_v * ty + f_a * tx


@njit(cache=True, fastmath=True)
def moussaid2010_group_force(i, pos, desired_vel, group, w_gaze, w_coh, w_rep, vision,
                             spacing, rep_range):
    """The group acceleration (ax, ay) [m/s^2] on pedestrian ``i`` by Moussaid et al. 2010,
    with PEDSIM's choices where the paper leaves them open.

    Over the other members k of i's group (``group`` (N,), -1 alone; every member counts,
    however far):

    - gaze ``-w_gaze alpha e``: e the unit desired direction (``desired_vel[i]`` normalised),
      alpha = max(0, phi - ``vision``) [rad], phi the angle between e and the offset to the
      centre of mass of the other members; none without a desired direction;
    - attraction ``w_coh U``: U the unit offset to the centre of mass of the whole group (i
      included) when its distance is at least (N - 1) x ``spacing`` [m], N the group size;
    - repulsion ``w_rep sum_k (x_i - x_k)`` over the members closer than ``rep_range`` [m].
    """
    gi = group[i]
    if gi < 0:
        return 0.0, 0.0
    px = pos[i, 0]
    py = pos[i, 1]
    sx = 0.0
    sy = 0.0
    rx = 0.0
    ry = 0.0
    m = 0
    for k in range(pos.shape[0]):
        if k == i or group[k] != gi:
            continue
        qx = pos[k, 0]
        qy = pos[k, 1]
        m += 1
        sx += qx
        sy += qy
        ox = px - qx
        oy = py - qy
        if math.hypot(ox, oy) < rep_range:
            rx += ox
            ry += oy
    if m == 0:
        return 0.0, 0.0
    ax = w_rep * rx
    ay = w_rep * ry
    # attraction to the centre of mass of the whole group
    cx = (sx + px) / (m + 1) - px
    cy = (sy + py) / (m + 1) - py
    cd = math.hypot(cx, cy)
    if cd > 0.0 and cd >= m * spacing:
        ax += w_coh * cx / cd
        ay += w_coh * cy / cd
    # gaze: turn until the others' centre of mass is within the vision field
    gx = sx / m - px
    gy = sy / m - py
    gd = math.hypot(gx, gy)
    sp = math.hypot(desired_vel[i, 0], desired_vel[i, 1])
    if sp > 1e-9 and gd > 1e-9:
        ex = desired_vel[i, 0] / sp
        ey = desired_vel[i, 1] / sp
        c = (ex * gx + ey * gy) / gd
        c = min(1.0, max(-1.0, c))
        alpha = math.acos(c) - vision
        if alpha > 0.0:
            ax -= w_gaze * alpha * ex
            ay -= w_gaze * alpha * ey
    return ax, ay


@njit(cache=True, fastmath=True)
def social_forces(
    pos: np.ndarray,
    vel: np.ndarray,
    desired_vel: np.ndarray,
    group: np.ndarray,
    robot_weight: np.ndarray,
    robot_scale: np.ndarray,
    robot_pos: np.ndarray,
    robot_vel: np.ndarray,
    robot_radius: float,
    radius: float,
    origin: np.ndarray,
    cell: float,
    ny: int,
    nx: int,
    start: np.ndarray,
    items: np.ndarray,
    segments: np.ndarray,
    circles: np.ndarray,
    noise: np.ndarray,
    p: tuple,
) -> tuple[np.ndarray, np.ndarray]:
    """Total acceleration (N, 2) [m/s^2] on each pedestrian.

    ``desired_vel`` (N, 2) is the velocity each pedestrian wants (speed times direction to its
    next waypoint, or a behaviour's choice); ``group`` (N,) a social group id (-1 for none);
    ``robot_weight`` (N,) scales the robot's repulsion per pedestrian (0: robot ignored or
    invisible); ``robot_scale`` (N,) the fraction of the true distance at which it is seen;
    ``robot_radius`` [m] sets the contact distance of the body force from the robot;
    ``noise`` (N, 2) standard normal draws for the random force; ``p`` the packed
    :class:`SocialForceParams` tuple from :func:`pack_params`. The static geometry comes as
    the arrays of a :class:`~navkit.world.static_index.StaticIndex`.

    Returns the accelerations and each pedestrian's distance to the nearest static point
    within the index's reach (inf beyond it), which the wall contacts reuse.
    """
    (tau, lam, gamma, n_a, n_v, hood, w_des, w_obs, sig_obs, w_soc, w_gaze, w_coh, w_rep,
     w_rand, w_wall, wall_range, body_a, body_b, robot_body_a, g_model, g_vision, g_spacing,
     g_rep_range) = p
    n = pos.shape[0]
    acc = np.zeros((n, 2))
    clearance = np.empty(n)
    for i in range(n):
        px = pos[i, 0]
        py = pos[i, 1]
        vx = vel[i, 0]
        vy = vel[i, 1]
        ax = w_des * (desired_vel[i, 0] - vx) / tau
        ay = w_des * (desired_vel[i, 1] - vy) / tau
        # pedestrian-pedestrian interaction
        sx = 0.0
        sy = 0.0
        gcx = 0.0
        gcy = 0.0
        gn = 0
        for j in range(n):
            if j == i:
                continue
            dx = pos[j, 0] - px
            dy = pos[j, 1] - py
            if dx * dx + dy * dy > hood * hood:
                continue
            fx, fy = _interaction(dx, dy, vx - vel[j, 0], vy - vel[j, 1], lam, gamma, n_a, n_v)
            sx += fx
            sy += fy
            dd = math.hypot(dx, dy)
            if 0.0 < dd < 2.0 * radius + 5.0 * body_b:
                k = body_a * math.exp((2.0 * radius - dd) / body_b) / dd
                ax -= k * dx
                ay -= k * dy
            if g_model == 0 and group[i] >= 0 and group[j] == group[i]:
                gcx += pos[j, 0]
                gcy += pos[j, 1]
                gn += 1
                # group repulsion: members that overlap push apart
                d = math.hypot(dx, dy)
                if 0.0 < d < 2.0 * radius:
                    ax -= w_rep * dx / d
                    ay -= w_rep * dy / d
        ax += w_soc * sx
        ay += w_soc * sy
        if g_model == 1:
            fx, fy = moussaid2010_group_force(i, pos, desired_vel, group, w_gaze, w_coh, w_rep,
                                              g_vision, g_spacing, g_rep_range)
            ax += fx
            ay += fy
        # group gaze and coherence, navkit's variant (docs/simulation.md)
        if gn > 0:
            gcx = (gcx + px) / (gn + 1)
            gcy = (gcy + py) / (gn + 1)
            cx = gcx - px
            cy = gcy - py
            cd = math.hypot(cx, cy)
            if cd > (gn + 1) * 0.5 * radius and cd > 0.0:
                ax += w_coh * cx / cd
                ay += w_coh * cy / cd
            sp = math.hypot(desired_vel[i, 0], desired_vel[i, 1])
            if sp > 1e-6 and cd > 0.0:
                hx = desired_vel[i, 0] / sp
                hy = desired_vel[i, 1] / sp
                along = cx * hx + cy * hy
                # turn the walking direction so the group centre stays in view
                if along < 0.0:
                    ax += w_gaze * along * hx
                    ay += w_gaze * along * hy
        # the robot, seen at a fraction of its distance
        if robot_weight[i] > 0.0:
            dx = robot_pos[0] - px
            dy = robot_pos[1] - py
            dd = math.hypot(dx, dy)
            if 0.0 < dd < radius + robot_radius + 5.0 * body_b:
                k = robot_body_a * math.exp((radius + robot_radius - dd) / body_b) / dd
                ax -= k * dx
                ay -= k * dy
            dx *= robot_scale[i]
            dy *= robot_scale[i]
            if dx * dx + dy * dy <= hood * hood:
                fx, fy = _interaction(dx, dy, vx - robot_vel[0], vy - robot_vel[1], lam, gamma,
                                      n_a, n_v)
                ax += w_soc * robot_weight[i] * fx
                ay += w_soc * robot_weight[i] * fy
        # obstacle force from the nearest static point, and along-wall steering
        d, qx, qy = nearest_point_indexed(px, py, origin, cell, ny, nx, start, items, segments,
                                          circles)
        clearance[i] = d
        if d < math.inf:
            ox = px - qx
            oy = py - qy
            od = math.hypot(ox, oy)
            if od > 1e-9:
                ox /= od
                oy /= od
                mag = w_obs * math.exp(-(od - radius) / sig_obs)
                ax += mag * ox
                ay += mag * oy
                if od < wall_range:
                    dvx = desired_vel[i, 0]
                    dvy = desired_vel[i, 1]
                    into = -(dvx * ox + dvy * oy)
                    if into > 0.0:
                        # tangent along the wall on the side of the desired direction
                        tx = -oy
                        ty = ox
                        if tx * dvx + ty * dvy < 0.0:
                            tx = -tx
                            ty = -ty
                        k = w_wall * (1.0 - od / wall_range)
                        ax += k * tx
                        ay += k * ty
        ax += w_rand * noise[i, 0]
        ay += w_rand * noise[i, 1]
        acc[i, 0] = ax
        acc[i, 1] = ay
    return acc, clearance


def pack_params(p: SocialForceParams) -> tuple:
    """The constants in the order :func:`social_forces` unpacks them."""
    return (p.relaxation_time, p.lambda_, p.gamma, p.n, p.n_prime, p.neighbourhood, p.w_desired,
            p.w_obstacle, p.sigma_obstacle, p.w_social, p.w_gaze, p.w_coherence, p.w_repulsion,
            p.w_random, p.w_along_wall, p.along_wall_range, p.body_strength, p.body_range,
            p.robot_body_strength, GROUP_MODELS.index(p.group_model),
            math.radians(p.group_vision_angle), p.group_attraction_spacing,
            p.group_repulsion_range)


@njit(cache=True)
def integrate(pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, max_speed: np.ndarray,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Semi-implicit Euler with a speed cap [m/s]: returns new (pos, vel)."""
    n = pos.shape[0]
    new_pos = np.empty_like(pos)
    new_vel = np.empty_like(vel)
    for i in range(n):
        vx = vel[i, 0] + acc[i, 0] * dt
        vy = vel[i, 1] + acc[i, 1] * dt
        s = math.hypot(vx, vy)
        if s > max_speed[i]:
            vx *= max_speed[i] / s
            vy *= max_speed[i] / s
        new_vel[i, 0] = vx
        new_vel[i, 1] = vy
        new_pos[i, 0] = pos[i, 0] + vx * dt
        new_pos[i, 1] = pos[i, 1] + vy * dt
    return new_pos, new_vel
