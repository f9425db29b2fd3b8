"""The robot driven by a social force towards its sub-goal (Helbing & Molnar 1995).

D. Helbing and P. Molnar, "Social force model for pedestrian dynamics", Physical Review E
51(5):4282-4286, 1995.

The robot is a pedestrian alpha whose acceleration is the sum of
- a driving term ``(v0 e - v) / tau`` towards the sub-goal (e its direction, v0 the cruising
  speed, slowed linearly within ``slowdown_distance`` of the goal);
- a repulsion from each tracked pedestrian beta, ``-grad V(b)`` with
  ``V(b) = V0 exp(-b / sigma)`` and b the semi-minor axis of the ellipse through the robot with
  foci at beta's position and at beta's position one ``step_time`` ahead:
  ``2 b = sqrt((|r| + |r - s e_beta|)^2 - s^2)``, r from beta to the robot, s = |v_beta| step_time;
  weighted by 1 when beta lies within ``view_angle`` of the desired direction and by
  ``behind_weight`` otherwise (the paper's field-of-view factor, stated on the direction of the
  source);
- a repulsion from each static border, ``U0 / R exp(-d / R)`` pointing away from the border's
  nearest point, d its distance from the robot's centre (the model's pedestrians are points).
  The borders are the runs of consecutive scan returns without a gap wider than
  ``border_jump`` (:func:`navkit.planners.common.border_points`), so that a wall pushes once,
  as in the model, and not once per beam or sector.

The paper's constants are the defaults. The robot integrates the acceleration over one control
period from its current velocity, caps the speed at v_max, and the resulting holonomic velocity
is mapped to (v, w) by :func:`navkit.planners.common.holonomic_to_unicycle`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation
from navkit.planners.base import Planner, PlannerParams
from navkit.planners.common import (
    border_points,
    holonomic_to_unicycle,
    nearby_tracks,
    preferred_velocity,
    unicycle_rollout,
)


@njit(cache=True)
def pedestrian_force(positions: np.ndarray, velocities: np.ndarray, desired: np.ndarray,
                     strength: float, sigma: float, step_time: float, cos_view: float,
                     behind_weight: float) -> np.ndarray:
    """Sum of the elliptical repulsions (2,) [m/s^2] of pedestrians on a robot at the origin.

    ``positions`` (N, 2) [m] and ``velocities`` (N, 2) [m/s] in the robot frame; ``desired`` (2,)
    the robot's unit desired direction; ``strength`` V0 [m^2/s^2], ``sigma`` [m],
    ``step_time`` [s]; ``cos_view`` the cosine of the half view angle.
    """
    total = np.zeros(2)
    for j in range(positions.shape[0]):
        rx = -positions[j, 0]
        ry = -positions[j, 1]
        r_len = math.hypot(rx, ry)
        if r_len < 1e-9:
            continue
        sx = velocities[j, 0] * step_time
        sy = velocities[j, 1] * step_time
        s = math.hypot(sx, sy)
        qx = rx - sx
        qy = ry - sy
        q_len = math.hypot(qx, qy)
        total_len = r_len + q_len
        b = 0.5 * math.sqrt(max(total_len * total_len - s * s, 0.0))
        b = max(b, 1e-3)
        gx = rx / r_len
        gy = ry / r_len
        if q_len > 1e-9:
            gx += qx / q_len
            gy += qy / q_len
        mag = strength / sigma * math.exp(-b / sigma) * total_len / (4.0 * b)
        # the source lies at -r from the robot: in view when -r is within the view cone
        in_view = -(rx * desired[0] + ry * desired[1]) >= r_len * cos_view
        weight = 1.0 if in_view else behind_weight
        total[0] += weight * mag * gx
        total[1] += weight * mag * gy
    return total


@njit(cache=True)
def obstacle_force(points: np.ndarray, strength: float, scale: float) -> np.ndarray:
    """Sum of the exponential repulsions (2,) [m/s^2] of static points (M, 2) [m] on a robot
    at the origin, distances from its centre; ``strength`` U0 [m^2/s^2], ``scale`` R [m]."""
    total = np.zeros(2)
    for j in range(points.shape[0]):
        d = math.hypot(points[j, 0], points[j, 1])
        if d < 1e-9:
            continue
        mag = strength / scale * math.exp(-d / scale)
        total[0] -= mag * points[j, 0] / d
        total[1] -= mag * points[j, 1] / d
    return total


class SocialForcePlanner(Planner, name="sfm",
                         paper="Helbing & Molnar, Social force model for pedestrian dynamics, "
                               "Phys. Rev. E 51, 1995"):
    """Social force: the robot is pushed to its sub-goal and away from people and walls."""

    class Params(PlannerParams):
        relaxation_time: float = Field(0.5, gt=0, description="tau: time to reach the desired "
                                       "velocity [s]")
        pedestrian_strength: float = Field(2.1, ge=0, description="V0 of the pedestrian "
                                           "repulsion [m^2/s^2]")
        pedestrian_sigma: float = Field(0.3, gt=0, description="sigma: range of the pedestrian "
                                        "repulsion [m]")
        step_time: float = Field(2.0, gt=0, description="Delta t: how far ahead a pedestrian's "
                                 "step is anticipated [s]")
        obstacle_strength: float = Field(10.0, ge=0, description="U0 of the obstacle repulsion "
                                         "[m^2/s^2]")
        obstacle_scale: float = Field(0.2, gt=0, description="R: range of the obstacle "
                                      "repulsion [m]")
        view_angle: float = Field(math.radians(100.0), gt=0, le=math.pi, description="half "
                                  "angle phi of the field of view [rad]")
        behind_weight: float = Field(0.5, ge=0, le=1, description="c: weight of pedestrians "
                                     "outside the field of view [-]")
        neighbor_range: float = Field(7.0, gt=0, description="tracked pedestrians farther than "
                                      "this are ignored [m]")
        obstacle_range: float = Field(3.0, gt=0, description="scan returns farther than this "
                                      "are ignored [m]")
        border_jump: float = Field(0.3, gt=0, description="consecutive scan returns farther "
                                   "apart than this belong to different borders [m]")
        track_exclusion: float = Field(0.5, ge=0, description="scan returns within this "
                                       "distance of a tracked pedestrian belong to it, not to "
                                       "a static obstacle [m]")
        slowdown_distance: float = Field(1.0, gt=0, description="the desired speed falls "
                                         "linearly to zero within this distance of the goal "
                                         "[m]")
        heading_time: float = Field(0.5, gt=0, description="time to close the heading error in "
                                    "the unicycle mapping [s]")

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        idx = nearby_tracks(obs.tracks, p.neighbor_range)
        ped_pos = obs.tracks.positions[idx]
        static = border_points(obs.scan, p.obstacle_range, p.border_jump, exclude=ped_pos,
                               exclude_radius=p.track_exclusion)
        current = np.array([float(obs.twist[0]), 0.0])
        desired = preferred_velocity(obs.subgoal, obs.goal, robot.v_max, p.slowdown_distance)
        heading = math.atan2(float(obs.subgoal[1]), float(obs.subgoal[0]))
        e = np.array([math.cos(heading), math.sin(heading)])
        force = (desired - current) / p.relaxation_time
        force += pedestrian_force(np.ascontiguousarray(ped_pos),
                                  np.ascontiguousarray(obs.tracks.velocities[idx]), e,
                                  p.pedestrian_strength, p.pedestrian_sigma, p.step_time,
                                  math.cos(p.view_angle), p.behind_weight)
        force += obstacle_force(static, p.obstacle_strength, p.obstacle_scale)
        u = current + force * max(float(obs.dt), 1e-3)
        speed = math.hypot(u[0], u[1])
        if speed > robot.v_max:
            u *= robot.v_max / speed
        v, w = holonomic_to_unicycle(u, robot, p.heading_time, heading)
        debug = CommandDebug(trajectory=unicycle_rollout(v, w, 0.1, 10), sample=u,
                             info={"force_x": float(force[0]), "force_y": float(force[1])})
        return Command(v, w, debug)
