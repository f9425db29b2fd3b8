"""Regulated Pure Pursuit (Macenski, Singh, Martin & Gines 2023) as in ROS 2 Navigation.

S. Macenski, S. Singh, F. Martin and J. Gines, "Regulated pure pursuit for robot path
tracking", Autonomous Robots 47, 2023 (nav2 ``RegulatedPurePursuitController``, whose
documented defaults are the parameters' defaults here).

Each decision, in the robot frame:

1. The lookahead distance L: ``lookahead_dist``, or, with ``use_velocity_scaled_lookahead_dist``,
   ``|v| lookahead_time`` clamped to [``min_lookahead_dist``, ``max_lookahead_dist``].
2. The carrot: the first point of the global path, walked from its point nearest the robot,
   at least L from the robot (the path's end if none is); curvature ``kappa = 2 y / d^2``, d
   the carrot's distance.
3. Rotate to heading: when the carrot lies more than ``rotate_to_heading_min_angle`` off the
   heading, the robot turns on the spot at ``rotate_to_heading_angular_vel`` (slowed so that
   it can stop at the carrot's bearing with the robot's angular acceleration).
4. Otherwise the speed ``desired_linear_vel`` is regulated: by curvature, times ``R / r_min``
   when the turning radius R = 1/|kappa| is below ``regulated_linear_scaling_min_radius``;
   by proximity, times ``cost_scaling_gain d_o / cost_scaling_dist`` when the clearance d_o
   (nearest scan return minus the robot radius; the paper's distance-based form of the
   costmap cost) is below ``cost_scaling_dist``; the smaller of the two, not below
   ``regulated_linear_scaling_min_speed``; then, within ``approach_velocity_scaling_dist``
   of the goal, scaled by the remaining distance (at least ``min_approach_linear_velocity``).
   w = kappa v; v is lowered when |w| would exceed the robot's w_max.
5. Collision check: the arc of the command is projected for
   ``max_allowed_time_to_collision_up_to_carrot`` seconds (no farther than the carrot) every
   ``collision_check_step``; when a projected pose comes within the robot radius of a scan
   return (pedestrians included, where they stand), or, with ``check_tracks``, of a tracked
   pedestrian's disc predicted at constant velocity, the robot stops: ``Command(0, 0)`` with
   ``debug.fallback = "collision imminent"``.

Departures from nav2: distances come from the newest scan (no costmap, no inflation layer);
optionally, the tracked pedestrians' predicted discs join the collision check; no reversing, no
goal-heading alignment at the end of a leg (the episode loop switches goals).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation
from navkit.planners.base import Planner, PlannerParams
from navkit.planners.common import unicycle_rollout
from navkit.planners.dwa import local_plan


def carrot(path: np.ndarray, subgoal: np.ndarray, lookahead: float) -> np.ndarray:
    """The point (2,) [m] of ``path`` (K, 2), walked from its point nearest the robot, that
    first lies at least ``lookahead`` [m] from the robot; the path's last such point if none
    does; ``subgoal`` when the path is empty or the robot is far from it."""
    step = 0.02
    plan = local_plan(np.ascontiguousarray(path, dtype=float), lookahead + 2 * step, step)
    if plan.shape[0] == 0:
        return np.asarray(subgoal, dtype=float)
    far = np.flatnonzero(np.hypot(plan[:, 0], plan[:, 1]) >= lookahead)
    return plan[far[0]] if far.size else plan[-1]


@njit(cache=True)
def arc_collision(v: float, w: float, horizon: float, step: float, max_distance: float,
                  points: np.ndarray, radius: float, ped_pos: np.ndarray, ped_vel: np.ndarray,
                  ped_radius: np.ndarray) -> float:
    """Time [s] of the first pose on the arc (v [m/s], w [rad/s]) from the origin, checked
    every ``step`` [s] up to ``horizon`` [s] and no farther than ``max_distance`` [m] along
    it, whose disc of ``radius`` [m] touches an obstacle point (M, 2) or a pedestrian disc
    (positions (N, 2) + t velocities (N, 2), radii (N,)); ``inf`` if none."""
    r2 = radius * radius
    n = int(math.ceil(horizon / step))
    for k in range(1, n + 1):
        t = min(k * step, horizon)
        if abs(v) * t > max_distance + 1e-9:
            break
        if abs(w) < 1e-9:
            x, y = v * t, 0.0
        else:
            x = v / w * math.sin(w * t)
            y = v / w * (1.0 - math.cos(w * t))
        for j in range(points.shape[0]):
            dx = points[j, 0] - x
            dy = points[j, 1] - y
            if dx * dx + dy * dy < r2:
                return t
        for j in range(ped_pos.shape[0]):
            dx = ped_pos[j, 0] + t * ped_vel[j, 0] - x
            dy = ped_pos[j, 1] + t * ped_vel[j, 1] - y
            rr = radius + ped_radius[j]
            if dx * dx + dy * dy < rr * rr:
                return t
    return math.inf


def regulated_speed(v_desired: float, kappa: float, clearance: float, goal_dist: float,
                    p: RPPPlanner.Params) -> float:
    """The speed [m/s] after curvature, proximity and approach regulation (module docstring)."""
    curvature_vel = proximity_vel = v_desired
    radius = 1.0 / abs(kappa) if abs(kappa) > 1e-9 else math.inf
    if p.use_regulated_linear_velocity_scaling and radius < p.regulated_linear_scaling_min_radius:
        curvature_vel = v_desired * radius / p.regulated_linear_scaling_min_radius
    if p.use_cost_regulated_linear_velocity_scaling and clearance < p.cost_scaling_dist:
        proximity_vel = v_desired * p.cost_scaling_gain * max(clearance, 0.0) / p.cost_scaling_dist
    v = max(min(curvature_vel, proximity_vel), p.regulated_linear_scaling_min_speed)
    v = min(v, v_desired)
    if goal_dist < p.approach_velocity_scaling_dist:
        v = max(v * goal_dist / p.approach_velocity_scaling_dist, p.min_approach_linear_velocity)
    return min(v, v_desired)


class RPPPlanner(Planner, name="rpp",
                 paper="Macenski, Singh, Martin & Gines, Regulated pure pursuit for robot path "
                       "tracking, Autonomous Robots 2023 (as ROS 2 Navigation)"):
    """Regulated pure pursuit: speed regulated by curvature and proximity, stop on collision.

    ROS 2 Navigation's controller; see the module docstring.
    """

    class Params(PlannerParams):
        desired_linear_vel: float | None = Field(None, gt=0, description="cruising speed "
                                                 "[m/s]; None: the robot's v_max (nav2: 0.5)")
        lookahead_dist: float = Field(0.6, gt=0, description="lookahead distance when it is "
                                      "not velocity scaled (nav2) [m]")
        use_velocity_scaled_lookahead_dist: bool = Field(False, description="lookahead = "
                                                         "|v| lookahead_time, clamped (nav2) "
                                                         "[-]")
        lookahead_time: float = Field(1.5, gt=0, description="time of the velocity-scaled "
                                      "lookahead (nav2) [s]")
        min_lookahead_dist: float = Field(0.3, gt=0, description="smallest velocity-scaled "
                                          "lookahead (nav2) [m]")
        max_lookahead_dist: float = Field(0.9, gt=0, description="largest velocity-scaled "
                                          "lookahead (nav2) [m]")
        use_rotate_to_heading: bool = Field(True, description="turn on the spot towards a "
                                            "carrot far off the heading (nav2) [-]")
        rotate_to_heading_min_angle: float = Field(0.785, gt=0, le=math.pi, description="turn "
                                                   "on the spot while the carrot is more than "
                                                   "this off the heading (nav2) [rad]")
        rotate_to_heading_angular_vel: float = Field(1.8, gt=0, description="turn rate of the "
                                                     "rotation to heading, capped by the "
                                                     "robot's w_max (nav2) [rad/s]")
        use_regulated_linear_velocity_scaling: bool = Field(True, description="curvature "
                                                            "regulation of the speed (nav2) "
                                                            "[-]")
        regulated_linear_scaling_min_radius: float = Field(0.9, gt=0, description="turning "
                                                           "radii below this slow the robot "
                                                           "proportionally (nav2) [m]")
        regulated_linear_scaling_min_speed: float = Field(0.25, ge=0, description="the "
                                                          "regulated speed never falls below "
                                                          "this (nav2) [m/s]")
        use_cost_regulated_linear_velocity_scaling: bool = Field(True, description="proximity "
                                                                 "regulation of the speed "
                                                                 "(nav2) [-]")
        cost_scaling_dist: float = Field(0.3, gt=0, description="clearances to the nearest "
                                         "scan return below this slow the robot (nav2) [m]")
        cost_scaling_gain: float = Field(1.0, gt=0, description="gain of the proximity "
                                         "regulation (nav2) [-]")
        approach_velocity_scaling_dist: float = Field(0.6, ge=0, description="the speed falls "
                                                      "with the distance to the goal within "
                                                      "this distance (nav2) [m]")
        min_approach_linear_velocity: float = Field(0.05, ge=0, description="least speed "
                                                    "while approaching the goal (nav2) [m/s]")
        use_collision_detection: bool = Field(True, description="stop when the projected arc "
                                              "collides (nav2) [-]")
        max_allowed_time_to_collision_up_to_carrot: float = Field(
            1.0, gt=0, description="projection time of the collision check, no farther than "
            "the carrot (nav2) [s]")
        collision_check_step: float = Field(0.05, gt=0, description="time between the checked "
                                            "poses of the projected arc [s]")
        check_tracks: bool = Field(False, description="the collision check also tests the "
                                   "tracked pedestrians' discs predicted at constant velocity "
                                   "(not in nav2; in the benchmark crowd it stops the robot at "
                                   "87 of 100 decisions, against 18 without) [-]")
        pedestrian_radius: float = Field(0.35, gt=0, description="radius of a tracked "
                                         "pedestrian in the collision check [m]")
        neighbor_range: float = Field(7.0, gt=0, description="tracks farther away are ignored "
                                      "[m]")

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        v_desired = robot.v_max if p.desired_linear_vel is None else min(p.desired_linear_vel,
                                                                         robot.v_max)
        lookahead = p.lookahead_dist
        if p.use_velocity_scaled_lookahead_dist:
            lookahead = min(max(abs(float(obs.twist[0])) * p.lookahead_time,
                                p.min_lookahead_dist), p.max_lookahead_dist)
        cx, cy = (float(c) for c in carrot(obs.path, obs.subgoal, lookahead))
        dist = math.hypot(cx, cy)
        if dist < 1e-9:
            return Command(*robot.clip(0.0, 0.0), CommandDebug(fallback="at the carrot"))
        bearing = math.atan2(cy, cx)
        info = {"lookahead": lookahead, "carrot_x": cx, "carrot_y": cy}
        if p.use_rotate_to_heading and abs(bearing) > p.rotate_to_heading_min_angle:
            # as fast as allowed, but slow enough to stop at the bearing
            rate = min(p.rotate_to_heading_angular_vel, math.sqrt(2.0 * robot.acc_w
                                                                  * abs(bearing)))
            v, w = robot.clip(0.0, math.copysign(rate, bearing))
            return Command(v, w, CommandDebug(trajectory=unicycle_rollout(v, w, 0.1, 10),
                                              info=info | {"rotating": 1.0}))
        kappa = 2.0 * cy / (dist * dist)
        ranges = obs.scan.ranges
        valid = ranges[(ranges >= obs.scan.range_min) & np.isfinite(ranges)]
        clearance = float(valid.min()) - robot.radius if valid.size else math.inf
        goal_dist = math.hypot(float(obs.goal[0]), float(obs.goal[1]))
        v = regulated_speed(v_desired, kappa, clearance, goal_dist, p)
        if abs(kappa) * v > robot.w_max:
            v = robot.w_max / abs(kappa)
        v, w = robot.clip(v, kappa * v)
        info |= {"kappa": kappa, "clearance": clearance}
        if p.use_collision_detection:
            t_hit = self._collision_time(obs, v, w, dist)
            info["time_to_collision"] = t_hit
            if math.isfinite(t_hit):
                return Command(*robot.clip(0.0, 0.0),
                               CommandDebug(fallback="collision imminent", info=info))
        return Command(v, w, CommandDebug(trajectory=unicycle_rollout(v, w, 0.1, 10),
                                          sample=np.array([v, w]), info=info))

    def _collision_time(self, obs: Observation, v: float, w: float, carrot_dist: float) -> float:
        p = self.params
        points = np.ascontiguousarray(obs.scan.points())
        tracks = obs.tracks
        if p.check_tracks and len(tracks):
            near = np.hypot(tracks.positions[:, 0], tracks.positions[:, 1]) <= p.neighbor_range
            pos = np.ascontiguousarray(tracks.positions[near], dtype=float)
            vel = np.ascontiguousarray(tracks.velocities[near], dtype=float)
        else:
            pos = vel = np.zeros((0, 2))
        radii = np.full(pos.shape[0], p.pedestrian_radius)
        return arc_collision(v, w, p.max_allowed_time_to_collision_up_to_carrot,
                             p.collision_check_step, carrot_dist, points, obs.robot.radius,
                             pos, vel, radii)
