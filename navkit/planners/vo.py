"""Velocity obstacles by sampling (Fiorini & Shiller 1998), for a unicycle robot.

P. Fiorini and Z. Shiller, "Motion planning in dynamic environments using velocity
obstacles", IJRR 17(7):760-772, 1998.

Each obstacle B (a tracked pedestrian moving at v_B, or a static scan point) excludes the
velocities v whose relative motion v - v_B reaches the disc of the combined radius within the
time horizon (the truncated velocity obstacle). Candidate holonomic velocities are sampled on
a polar grid in the robot frame (speeds up to v_max, headings over the full circle, plus zero
and the preferred velocity). The planner takes the free candidate nearest the preferred
velocity (the "to goal" strategy); if every candidate collides within the horizon it takes the
one that minimises ``collision_weight / t_c + |v_pref - v|`` (t_c: time to the first
collision), the penalty of van den Berg et al. 2008. The choice is mapped to (v, w) by
:func:`navkit.planners.common.holonomic_to_unicycle`, and the forward speed is then lowered
until the velocity the robot really has, v along its heading, is collision-free too (or zero).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numba import njit
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation, RobotSpec
from navkit.planners.base import Planner
from navkit.planners.common import (
    SteeringParams,
    holonomic_to_unicycle,
    nearby_tracks,
    obstacle_points,
    preferred_velocity,
    time_to_collision,
    unicycle_rollout,
)

#: Number of forward speeds tried, from the mapped speed down to zero, for the realised velocity.
_FORWARD_CHECKS = 5


def velocity_samples(max_speed: float, n_speeds: int, n_headings: int) -> np.ndarray:
    """Zero and a polar grid of velocities (1 + n_speeds * n_headings, 2) [m/s].

    Speeds ``max_speed * k / n_speeds`` for k = 1..n_speeds; headings evenly over [-pi, pi).
    """
    speeds = max_speed * np.arange(1, n_speeds + 1) / n_speeds
    headings = -math.pi + 2.0 * math.pi * np.arange(n_headings) / n_headings
    s, h = np.meshgrid(speeds, headings, indexing="ij")
    grid = np.stack([(s * np.cos(h)).ravel(), (s * np.sin(h)).ravel()], axis=1)
    return np.vstack([np.zeros((1, 2)), grid])


@njit(cache=True)
def select_velocity(samples: np.ndarray, preferred: np.ndarray, positions: np.ndarray,
                    velocities: np.ndarray, radii: np.ndarray, horizons: np.ndarray,
                    reciprocal: np.ndarray, current: np.ndarray,
                    weight: float) -> tuple[int, bool, float]:
    """Index of the chosen sample, whether it is free, and its time to collision [s].

    ``samples`` (S, 2) candidate velocities; obstacles ``positions`` (M, 2), ``velocities``
    (M, 2), combined ``radii`` (M,), truncation ``horizons`` (M,) [s]; ``reciprocal`` (M,) marks
    obstacles handled as reciprocal velocity obstacles, for which a candidate v is tested as
    ``2 v - current`` (van den Berg et al. 2008). Free candidates (no collision within any
    horizon) rank by ``|v - preferred|``, then colliding ones by ``weight / t_c + |v - preferred|``.
    """
    best = 0
    best_key = math.inf
    best_free = False
    best_tc = math.inf
    for s in range(samples.shape[0]):
        ux = samples[s, 0]
        uy = samples[s, 1]
        tmin = math.inf
        free = True
        for j in range(positions.shape[0]):
            if reciprocal[j]:
                rx = 2.0 * ux - current[0] - velocities[j, 0]
                ry = 2.0 * uy - current[1] - velocities[j, 1]
            else:
                rx = ux - velocities[j, 0]
                ry = uy - velocities[j, 1]
            t = time_to_collision(positions[j, 0], positions[j, 1], rx, ry, radii[j])
            if t < horizons[j]:
                free = False
                if t < tmin:
                    tmin = t
        dev = math.hypot(ux - preferred[0], uy - preferred[1])
        if free:
            key = dev
        else:
            key = 1e6 + (weight / tmin if tmin > 1e-9 else 1e9) + dev
        if key < best_key:
            best_key = key
            best = s
            best_free = free
            best_tc = tmin
    return best, best_free, best_tc


class VOPlanner(Planner, name="vo",
                paper="Fiorini & Shiller, Motion planning in dynamic environments using "
                      "velocity obstacles, IJRR 1998"):
    """Velocity obstacles: the sampled velocity nearest the preferred one outside every VO."""

    #: Whether tracked pedestrians are treated as reciprocal velocity obstacles (RVO).
    reciprocal: ClassVar[bool] = False

    class Params(SteeringParams):
        time_horizon: float = Field(2.0, gt=0, description="truncation of the velocity "
                                    "obstacles of pedestrians [s]")
        obstacle_time_horizon: float = Field(1.0, gt=0, description="truncation of the velocity "
                                             "obstacles of static scan points [s]")
        speed_samples: int = Field(5, ge=1, le=50, description="number of sampled speeds "
                                   "between 0 and v_max [-]")
        heading_samples: int = Field(36, ge=4, le=720, description="number of sampled headings "
                                     "over the full circle [-]")
        collision_weight: float = Field(1.0, ge=0, description="weight w of the penalty "
                                        "w / t_c + |v_pref - v| used when every sample collides "
                                        "within the horizon [m]")

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        p = self.params
        self.samples_ = velocity_samples(robot.v_max, p.speed_samples, p.heading_samples)

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        idx = nearby_tracks(obs.tracks, p.neighbor_range)
        ped_pos = obs.tracks.positions[idx]
        static = obstacle_points(obs.scan, p.obstacle_range, p.scan_sectors, exclude=ped_pos,
                                 exclude_radius=p.pedestrian_radius + p.safety_margin)
        n_ped, n_static = len(idx), len(static)
        positions = np.vstack([ped_pos, static])
        velocities = np.vstack([obs.tracks.velocities[idx], np.zeros((n_static, 2))])
        radii = np.concatenate([np.full(n_ped, robot.radius + p.pedestrian_radius),
                                np.full(n_static, robot.radius)]) + p.safety_margin
        horizons = np.concatenate([np.full(n_ped, p.time_horizon),
                                   np.full(n_static, p.obstacle_time_horizon)])
        reciprocal = np.concatenate([np.full(n_ped, self.reciprocal), np.zeros(n_static, bool)])
        current = np.array([float(obs.twist[0]), 0.0])
        pref = preferred_velocity(obs.subgoal, obs.goal, robot.v_max, p.slowdown_distance)
        samples = np.vstack([pref[None, :], self.samples_])
        k, free, _ = select_velocity(samples, pref, positions, velocities, radii, horizons,
                                     reciprocal, current, p.collision_weight)
        u = samples[k]
        v, w = holonomic_to_unicycle(u, robot, p.heading_time,
                                     math.atan2(float(obs.subgoal[1]), float(obs.subgoal[0])))
        forward = np.zeros((_FORWARD_CHECKS, 2))
        forward[:, 0] = v * np.linspace(1.0, 0.0, _FORWARD_CHECKS)
        j, _, _ = select_velocity(forward, forward[0], positions, velocities, radii, horizons,
                                  reciprocal, current, p.collision_weight)
        v = float(forward[j, 0])
        steps = max(1, int(round(p.time_horizon / 0.1)))
        debug = CommandDebug(trajectory=unicycle_rollout(v, w, 0.1, steps), sample=u.copy(),
                             info={"free": float(free), "obstacles": float(len(positions))})
        return Command(v, w, debug)
