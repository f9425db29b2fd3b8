"""Optimal reciprocal collision avoidance (van den Berg, Guy, Lin & Manocha 2011).

J. van den Berg, S. J. Guy, M. Lin and D. Manocha, "Reciprocal n-body collision avoidance",
Robotics Research (ISRR 2009), Springer STAR 70, pp. 3-19, 2011.

Each obstacle contributes a half-plane of permitted velocities (its ORCA line): let ``u`` be
the smallest change of the relative velocity that takes it out of the velocity obstacle
truncated at the time horizon, and ``n`` the outward normal there; the robot's permitted
velocities are ``{v : (v - (v_A + c u)) . n >= 0}`` with responsibility ``c`` (1/2 when the
other side is assumed to do its half, 1 for static obstacles). The new velocity is the one
nearest the preferred velocity inside every half-plane and the speed disc, found by the
randomisable incremental 2D linear program (de Berg et al., Computational Geometry, ch. 4,
with a circular constraint). When the half-planes have no common point, the 3D linear program
of the paper's section 5.2 picks the velocity that violates the pedestrian half-planes least
(the largest distance to any violated line is minimal) while the static ones stay hard.

Lines are stored as rows ``[px, py, dx, dy]``: a point on the line and its unit direction; the
permitted side is the left of the direction (``det(d, v - p) >= 0``).

Static obstacles are the nearest scan point per angular sector, each a disc of the robot's
radius plus the margin around a point that does not move (full responsibility, its own time
horizon).

Mapping to a unicycle: the robot turns towards the ORCA velocity ``u`` as in
:func:`navkit.planners.common.holonomic_to_unicycle` (``w = atan2(u_y, u_x) / heading_time``)
and drives at ``|u| cos(theta)``, the component of ``u`` along its heading. Since the robot
really moves along its heading, that forward speed is then clipped into the interval of
forward speeds ``s`` for which ``s * e_x`` satisfies every ORCA half-plane (the interval of a
line through convex constraints), when that interval is not empty.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation
from navkit.orca import EPS, all_feasible, det2, orca_line, solve_orca
from navkit.planners.base import Planner
from navkit.planners.common import (
    SteeringParams,
    holonomic_to_unicycle,
    nearby_tracks,
    obstacle_points,
    preferred_velocity,
    unicycle_rollout,
)


@njit(cache=True)
def forward_speed_interval(lines: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Forward speeds s [m/s] in [lo, hi] for which (s, 0) satisfies every half-plane.

    Returns (lo', hi'); empty when lo' > hi'.
    """
    for i in range(lines.shape[0]):
        px, py, dx, dy = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        # det(d, (s, 0) - p) = -dy * s - det(d, p) >= 0
        a = -dy
        c = det2(dx, dy, px, py)
        if abs(a) <= EPS:
            if c > 0.0:
                return 1.0, 0.0
        elif a > 0.0:
            lo = max(lo, c / a)
        else:
            hi = min(hi, c / a)
    return lo, hi


@njit(cache=True)
def _build_lines(positions: np.ndarray, velocities: np.ndarray, radii: np.ndarray,
                 taus: np.ndarray, shares: np.ndarray, current: np.ndarray,
                 dt: float) -> np.ndarray:
    lines = np.empty((positions.shape[0], 4))
    for j in range(positions.shape[0]):
        lines[j] = orca_line(positions[j, 0], positions[j, 1], current[0] - velocities[j, 0],
                             current[1] - velocities[j, 1], radii[j], taus[j], dt, shares[j],
                             current[0], current[1])
    return lines


class ORCAPlanner(Planner, name="orca",
                  paper="van den Berg, Guy, Lin & Manocha, Reciprocal n-body collision "
                        "avoidance, ISRR 2009 (Springer STAR 70, 2011)"):
    """ORCA: half-planes of permitted velocities and a 2D linear program (3D if infeasible)."""

    class Params(SteeringParams):
        time_horizon: float = Field(3.0, gt=0, description="ORCA time horizon for pedestrians "
                                    "[s]")
        obstacle_time_horizon: float = Field(1.0, gt=0, description="ORCA time horizon for "
                                             "static scan points [s]")
        responsibility: float = Field(0.5, gt=0, le=1, description="share of the avoidance the "
                                      "robot takes towards pedestrians (0.5 reciprocal, 1 when "
                                      "they are assumed not to react) [-]")

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        idx = nearby_tracks(obs.tracks, p.neighbor_range)
        ped_pos = obs.tracks.positions[idx]
        static = obstacle_points(obs.scan, p.obstacle_range, p.scan_sectors, exclude=ped_pos,
                                 exclude_radius=p.pedestrian_radius + p.safety_margin)
        n_ped, n_static = len(idx), len(static)
        # static lines first: they are the hard ones of the 3D program
        positions = np.vstack([static, ped_pos])
        velocities = np.vstack([np.zeros((n_static, 2)), obs.tracks.velocities[idx]])
        radii = np.concatenate([np.full(n_static, robot.radius),
                                np.full(n_ped, robot.radius + p.pedestrian_radius)])
        radii += p.safety_margin
        taus = np.concatenate([np.full(n_static, p.obstacle_time_horizon),
                               np.full(n_ped, p.time_horizon)])
        shares = np.concatenate([np.ones(n_static), np.full(n_ped, p.responsibility)])
        current = np.array([float(obs.twist[0]), 0.0])
        dt = max(float(obs.dt), 1e-3)
        lines = _build_lines(positions, velocities, radii, taus, shares, current, dt)
        pref = preferred_velocity(obs.subgoal, obs.goal, robot.v_max, p.slowdown_distance)
        # static lines stay hard only if they can all be met together (not boxed in)
        n_hard = n_static if all_feasible(lines[:n_static], robot.v_max, pref) else 0
        u, feasible = solve_orca(lines, n_hard, robot.v_max, pref)
        v, w = holonomic_to_unicycle(u, robot, p.heading_time,
                                     math.atan2(float(obs.subgoal[1]), float(obs.subgoal[0])))
        lo, hi = forward_speed_interval(lines, robot.v_min, robot.v_max)
        if lo <= hi:
            v = min(max(v, lo), hi)
        steps = max(1, int(round(p.time_horizon / 0.1)))
        debug = CommandDebug(trajectory=unicycle_rollout(v, w, 0.1, steps), sample=u.copy(),
                             info={"feasible": float(feasible), "lines": float(len(lines))})
        return Command(v, w, debug)
