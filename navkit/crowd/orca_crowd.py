"""ORCA as a crowd model: pedestrians that choose collision-free velocities reciprocally.

Optimal reciprocal collision avoidance (van den Berg, Guy, Lin & Manocha 2011) applied to
each pedestrian: the neighbours within ``neighbour_range`` (at most ``max_neighbours``, the
nearest) each contribute an ORCA half-plane with responsibility 1/2 and time horizon
``time_horizon``; the robot, which is not assumed to cooperate, contributes one with full
responsibility (and a larger radius for scared pedestrians; none for pedestrians that
ignore it). The static geometry gives hard half-planes with horizon ``obstacle_horizon``, built
as RVO2 builds its obstacle ORCA lines: every wall, polygon or box edge within RVO2's range
(``obstacle_horizon`` x the pedestrian's speed limit + its radius, at most
``obstacle_range``) is a two-vertex obstacle whose truncated velocity obstacle (legs, cut-off
line and cut-off circles) is excluded, nearest first, skipping those that earlier lines
already exclude (:func:`navkit.orca.segment_obstacle_line`); a round obstacle is a static
disc. A velocity the program can return thus keeps the pedestrian's disc off every wall for
the obstacle horizon. Polygon edges are each taken as a two-sided segment, which at a corner
is slightly more cautious than RVO2's polygons with convexity flags. The new velocity is
the one nearest the preferred velocity (the route or the behaviour's choice) within the
speed limit, from the same incremental linear program the ``orca`` planner uses. The wall
contacts of :mod:`navkit.sim.physics` still apply afterwards.

Units: metres, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from navkit.geometry import closest_point_on_segment
from navkit.orca import orca_line, segment_obstacle_line, solve_orca
from navkit.world.static_index import cell_range, nearest_point_indexed


@dataclass(frozen=True)
class OrcaCrowdParams:
    neighbour_range: float = 5.0  # [m]
    max_neighbours: int = 10
    time_horizon: float = 2.0  # [s] for other agents
    obstacle_range: float = 2.0  # [m] cap on RVO2's range; the static index reaches 2 m
    obstacle_horizon: float = 1.0  # [s]
    scared_margin: float = 1.0  # [m] added to the robot's radius for scared pedestrians


def pack_orca_params(p: OrcaCrowdParams) -> tuple:
    return (p.neighbour_range, p.max_neighbours, p.time_horizon, p.obstacle_range,
            p.obstacle_horizon, p.scared_margin)


@njit(cache=True)
def _static_lines(px, py, vx, vy, radius, obs_range, obs_tau, dt, near, segments, circles,
                  lines):
    """The hard ORCA lines of the static geometry ``near`` (index items) within
    ``obs_range`` [m] of the pedestrian at (px, py); returns their count.

    Segments give RVO2's obstacle lines (:func:`navkit.orca.segment_obstacle_line`), nearest
    first; a round obstacle is a static disc (responsibility 1), after the segments.
    """
    ns = segments.shape[0]
    k = near.shape[0]
    dist = np.empty(k)
    for q in range(k):
        it = near[q]
        if it < ns:
            qx, qy = closest_point_on_segment(px, py, segments[it, 0], segments[it, 1],
                                              segments[it, 2], segments[it, 3])
            dist[q] = math.hypot(px - qx, py - qy)
        else:
            c = it - ns
            dist[q] = math.hypot(px - circles[c, 0], py - circles[c, 1]) - circles[c, 2]
    order = np.argsort(dist, kind="mergesort")
    m = 0
    for q in order:
        if dist[q] >= obs_range:
            break
        it = near[q]
        if it < ns:
            m = segment_obstacle_line(segments[it, 0] - px, segments[it, 1] - py,
                                      segments[it, 2] - px, segments[it, 3] - py, vx, vy,
                                      radius, obs_tau, lines, m)
    for q in order:
        if dist[q] >= obs_range:
            break
        it = near[q]
        if it >= ns:
            c = it - ns
            lines[m] = orca_line(circles[c, 0] - px, circles[c, 1] - py, vx, vy,
                                 radius + circles[c, 2], obs_tau, dt, 1.0, vx, vy)
            m += 1
    return m


@njit(cache=True)
def orca_velocities(pos, vel, desired, robot_weight, scared, robot_pos, robot_vel,
                    robot_radius, radius, max_speed, dt, origin, cell, ny, nx, start, items,
                    segments, circles, p):
    """New velocities (N, 2) [m/s] for every pedestrian (see the module docstring), and each
    pedestrian's distance to the nearest static point within the index's reach (inf beyond).

    ``robot_weight`` (N,) > 0 where the pedestrian reacts to the robot; ``scared`` (N,) bool.
    """
    hood, max_nb, tau, obs_range, obs_tau, scared_margin = p
    n = pos.shape[0]
    out = np.empty((n, 2))
    clearance = np.empty(n)
    d2 = np.empty(n)
    for i in range(n):
        for j in range(n):
            d2[j] = (pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2
        d2[i] = np.inf
        order = np.argsort(d2)
        a, b = cell_range(pos[i, 0], pos[i, 1], origin, cell, ny, nx, start)
        lines = np.empty((b - a + max_nb + 1, 4))
        # the static obstacles first, nearest first as RVO2 orders them: they are hard
        d, _, _ = nearest_point_indexed(pos[i, 0], pos[i, 1], origin, cell, ny, nx, start,
                                        items, segments, circles)
        clearance[i] = d
        reach = min(obs_range, obs_tau * max_speed[i] + radius)
        m = _static_lines(pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1], radius, reach,
                          obs_tau, dt, items[a:b], segments, circles, lines)
        n_hard = m
        if robot_weight[i] > 0.0:
            rx = robot_pos[0] - pos[i, 0]
            ry = robot_pos[1] - pos[i, 1]
            if rx * rx + ry * ry < hood * hood:
                rr = radius + robot_radius + (scared_margin if scared[i] else 0.0)
                lines[m] = orca_line(rx, ry, vel[i, 0] - robot_vel[0], vel[i, 1] - robot_vel[1],
                                     rr, tau, dt, 1.0, vel[i, 0], vel[i, 1])
                m += 1
        for k in range(min(max_nb, n - 1)):
            j = order[k]
            if d2[j] > hood * hood:
                break
            lines[m] = orca_line(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1],
                                 vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1], 2.0 * radius,
                                 tau, dt, 0.5, vel[i, 0], vel[i, 1])
            m += 1
        pref = desired[i].copy()
        s = math.hypot(pref[0], pref[1])
        if s > max_speed[i]:
            pref *= max_speed[i] / s
        v, _ = solve_orca(lines[:m], n_hard, max_speed[i], pref)
        out[i, 0] = v[0]
        out[i, 1] = v[1]
    return out, clearance
