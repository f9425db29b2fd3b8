"""Timed elastic band (Rösmann, Hoffmann & Bertram 2017): one band, optimised as a casadi NLP.

C. Rösmann, F. Hoffmann and T. Bertram, "Integrated online trajectory planning and
optimization in distinctive topologies", Robotics and Autonomous Systems 88, 2017 (ROS
``teb_local_planner``; its documented weights are the defaults here where they fit).

The band: poses s_0 .. s_{N-1} (x, y, theta), s_0 = (0, 0, 0) the robot (robot frame), and
the N - 1 time intervals dT_i between them, t_i = dT_0 + ... + dT_{i-1}. The NLP, with
[x]+ = max(0, x), v_i = (dx_i cos th_i + dy_i sin th_i) / dT_i and w_i = (th_{i+1} - th_i) / dT_i:

    minimise  weight_optimaltime sum dT_i + weight_goal |p_{N-1} - g|^2
              + weight_acc_lim_x sum [|v_i - v_{i-1}| / dt - a_v + eps]+^2  (v_{-1}: the twist)
              + weight_acc_lim_theta sum [|w_i - w_{i-1}| / dt - a_w + eps]+^2
              + weight_obstacle sum_i sum_j [R_s - |p_i - q_j|]+^2
              + weight_inflation sum_i sum_j [R_s + inflation_dist - |p_i - q_j|]+^2
              + weight_dynamic_obstacle sum_i sum_j [R_j - |p_i - o_j(t_i)|]+^2
              + weight_dynamic_inflation sum_i sum_j [R_j + inflation_dist - |p_i - o_j(t_i)|]+^2
    subject to  (cos th_i + cos th_{i+1}) dy_i = (sin th_i + sin th_{i+1}) dx_i  (non-holonomic)
                0 <= dx_i cos th_i + dy_i sin th_i <= v_max dT_i   (forward drive, speed limit)
                |th_{i+1} - th_i| <= w_max dT_i,  dt_min <= dT_i <= dt_max

dt is dT_0 for the first acceleration and (dT_{i-1} + dT_i) / 2 after, eps =
``penalty_epsilon``. TEB writes the kinematics as heavily weighted penalties for its
Levenberg-Marquardt solver; as penalties IPOPT took 20-30 iterations, as hard constraints 4-10.
Static obstacles q_j: the nearest scan returns, one per sector of
``static_sectors``, the ``max_static`` nearest within reach (returns near a track are left to
it), R_s = robot radius + ``min_obstacle_dist``. Pedestrians: the ``max_pedestrians`` nearest
tracks within reach, predicted at constant velocity o_j(t) = p_j + v_j t (TEB's dynamic
obstacles), R_j = robot radius + pedestrian radius + ``min_obstacle_dist``. The goal g is the
sub-goal; unlike TEB it is a soft end point (a pedestrian may stand on it).

Solved by IPOPT through a casadi function, as :mod:`navkit.planners.mpc` does: one NLP per
number of pedestrian and static slots on the ladder 0, 1, 2, 4, ..., max
(:func:`~navkit.planners.mpc.slot_ladder`), all built at the first reset, the primal
warm-started from the previous band moved into the new robot frame (the odometry pose) and
the duals from the previous solve. The command is the band's first segment, (v_0, w_0),
clipped. An IPOPT failure other than the iteration limit (whose iterate TEB's fixed-iteration
optimiser would use too) or a non-finite band gives the fallback: brake at the acceleration
limit, stop turning, ``debug.fallback`` says why, and the warm start is dropped.

What is built: one band (the paper's "TEB" without the homotopy-class planning). Not built: the
parallel optimisation of bands in distinctive topologies, the automatic resizing of the band
(N is fixed, the intervals free), the via-points and the footprint models (a disc).
casadi is imported when the planner is reset.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any

import numpy as np
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation, RobotSpec
from navkit.planners.base import Planner
from navkit.planners.common import (
    CrowdParams,
    nearby_tracks,
    obstacle_points,
    reachable_tracks,
)
from navkit.planners.mpc import _slots_for, slot_ladder

_FAR = 1e3  # [m] position of an unused obstacle slot (its radius is 0: inactive, but finite)
_DIST_EPS = 1e-6  # [m^2] smooths |p - q| at p = q


class _TebNLP:
    """The band's NLP for ``mp`` pedestrian and ``ms`` static slots, as one casadi function
    (parameters, primal guess, dual guess) -> (poses, intervals, duals)."""

    def __init__(self, p: TEBPlanner.Params, robot: RobotSpec, mp: int, ms: int) -> None:
        import casadi as ca

        n = p.n_poses
        opti = ca.Opti()
        X = opti.variable(3, n - 1)  # poses 1 .. N-1
        DT = opti.variable(n - 1)
        goal = opti.parameter(2)
        twist = opti.parameter(2)
        ped = opti.parameter(5, mp)  # x, y, vx, vy, radius (0: unused)
        stat = opti.parameter(3, ms)  # x, y, radius (0: unused)
        S = ca.horzcat(ca.DM.zeros(3, 1), X)
        eps = p.penalty_epsilon

        def plus2(e: Any) -> Any:
            return ca.fmax(0, e) ** 2

        cost = p.weight_optimaltime * ca.sum1(DT)
        v_prev, w_prev = twist[0], twist[1]
        t = 0
        for i in range(n - 1):
            dx = S[0, i + 1] - S[0, i]
            dy = S[1, i + 1] - S[1, i]
            c0, s0 = ca.cos(S[2, i]), ca.sin(S[2, i])
            dth = S[2, i + 1] - S[2, i]
            ahead = dx * c0 + dy * s0
            # kinematics, hard: the non-holonomic edge, forward drive and velocity limits
            opti.subject_to((c0 + ca.cos(S[2, i + 1])) * dy - (s0 + ca.sin(S[2, i + 1])) * dx
                            == 0)
            opti.subject_to(opti.bounded(0, ahead, robot.v_max * DT[i]))
            opti.subject_to(opti.bounded(-robot.w_max * DT[i], dth, robot.w_max * DT[i]))
            v, w = ahead / DT[i], dth / DT[i]
            dt_acc = DT[i] if i == 0 else 0.5 * (DT[i - 1] + DT[i])
            cost += (p.weight_acc_lim_x * plus2(ca.fabs(v - v_prev) / dt_acc - robot.acc_v + eps)
                     + p.weight_acc_lim_theta * plus2(ca.fabs(w - w_prev) / dt_acc
                                                      - robot.acc_w + eps))
            v_prev, w_prev = v, w
            t = t + DT[i]
            pos = S[:2, i + 1]
            for j in range(ms):
                d = ca.sqrt(ca.sumsqr(pos - stat[:2, j]) + _DIST_EPS)
                active = ca.sign(stat[2, j])  # 0 for an unused slot
                cost += (p.weight_obstacle * plus2(stat[2, j] - d)
                         + p.weight_inflation * active * plus2(stat[2, j] + p.inflation_dist - d))
            for j in range(mp):
                d = ca.sqrt(ca.sumsqr(pos - ped[:2, j] - t * ped[2:4, j]) + _DIST_EPS)
                active = ca.sign(ped[4, j])
                cost += (p.weight_dynamic_obstacle * plus2(ped[4, j] - d)
                         + p.weight_dynamic_inflation * active
                         * plus2(ped[4, j] + p.inflation_dist - d))
        cost += p.weight_goal * ca.sumsqr(S[:2, n - 1] - goal)
        opti.minimize(cost)
        opti.subject_to(opti.bounded(p.dt_min, DT, p.dt_max))
        ipopt: dict[str, Any] = {
            "print_level": 0, "sb": "yes", "max_iter": p.max_iterations, "tol": 1e-3,
            "acceptable_tol": 1e-1, "acceptable_iter": 1, "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6, "mu_init": 1e-3,
        }
        opti.solver("ipopt", {"expand": True, "print_time": False}, ipopt)
        self.solver = opti.to_function("teb", [goal, twist, ped, stat, X, DT, opti.lam_g],
                                       [X, DT, opti.lam_g])
        self.n_dual = int(opti.ng)
        self.mp, self.ms = mp, ms


@functools.lru_cache(maxsize=128)
def _teb_nlp(p: TEBPlanner.Params, robot: RobotSpec, mp: int, ms: int) -> _TebNLP:
    """One NLP per (params, robot, slot counts) and process; every input of a solve is an
    argument of the function, so it carries no state between planners or episodes."""
    return _TebNLP(p, robot, mp, ms)


def initial_band(goal: np.ndarray, n: int, speed: float, dt_min: float) -> np.ndarray:
    """Poses (N - 1, 3) on the straight line to ``goal`` (2,) [m] heading along it, and
    intervals: the straight band at ``speed`` [m/s]; columns x, y, theta, dT (dT of the
    interval before the pose)."""
    frac = np.arange(1, n) / (n - 1)
    heading = math.atan2(float(goal[1]), float(goal[0]))
    dist = math.hypot(float(goal[0]), float(goal[1]))
    dt = max(dist / (n - 1) / speed, dt_min)
    return np.column_stack([frac * goal[0], frac * goal[1], np.full(n - 1, heading),
                            np.full(n - 1, dt)])


def band_in_frame(band: np.ndarray, old_pose: np.ndarray, new_pose: np.ndarray) -> np.ndarray:
    """A band (K, 4) (x, y, theta, dT) expressed in the robot frame at ``old_pose`` (map frame
    (x, y, theta)) re-expressed in the frame at ``new_pose``, headings unwrapped from the new
    frame's 0."""
    xo, yo, tho = (float(a) for a in old_pose)
    xn, yn, thn = (float(a) for a in new_pose)
    c, s = math.cos(tho), math.sin(tho)
    mx = xo + c * band[:, 0] - s * band[:, 1]
    my = yo + s * band[:, 0] + c * band[:, 1]
    c, s = math.cos(thn), math.sin(thn)
    dx, dy = mx - xn, my - yn
    th = np.unwrap(np.concatenate([[0.0], band[:, 2] + tho - thn]))[1:]
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, th, band[:, 3]])


class TEBPlanner(Planner, name="teb",
                 paper="Rösmann, Hoffmann & Bertram, Integrated online trajectory planning and "
                       "optimization in distinctive topologies, RAS 2017 (one band)"):
    """Timed elastic band: poses and time intervals optimised by IPOPT (one band).

    Among scan points and constant-velocity pedestrians, no topology search; see the module
    docstring.
    """

    class Params(CrowdParams):
        n_poses: int = Field(12, ge=3, le=60, description="poses of the band, the robot's "
                             "included (fixed size; TEB resizes to dt_ref = 0.3 s) [-]")
        dt_min: float = Field(0.05, gt=0, description="least time interval [s]")
        dt_max: float = Field(1.0, gt=0, description="largest time interval [s]")
        max_pedestrians: int = Field(5, ge=0, le=50, description="pedestrian slots: the "
                                     "nearest tracks within reach [-]")
        max_static: int = Field(8, ge=0, le=50, description="static slots: the nearest sector "
                                "minima of the scan within reach [-]")
        static_sectors: int = Field(36, ge=1, le=3600, description="sectors of the scan "
                                    "reduction [-]")
        min_obstacle_dist: float = Field(0.1, ge=0, description="clearance beyond the robot "
                                         "radius (TEB: 0.5 for its larger footprints) [m]")
        inflation_dist: float = Field(0.3, ge=0, description="penalised zone beyond "
                                      "min_obstacle_dist (TEB: 0.6) [m]")
        penalty_epsilon: float = Field(0.05, ge=0, description="safety margin of the "
                                       "acceleration penalties (TEB: 0.1) [m/s^2, rad/s^2]")
        weight_optimaltime: float = Field(1.0, ge=0, description="weight of the band's "
                                          "duration (TEB: 1) [1/s]")
        weight_acc_lim_x: float = Field(1.0, ge=0, description="weight of exceeding acc_v "
                                        "(TEB: 1) [s^4/m^2]")
        weight_acc_lim_theta: float = Field(1.0, ge=0, description="weight of exceeding acc_w "
                                            "(TEB: 1) [s^4/rad^2]")
        weight_obstacle: float = Field(100.0, ge=0, description="weight of a static obstacle "
                                       "closer than the minimum distance (TEB: 100) [1/m^2]")
        weight_inflation: float = Field(0.2, ge=0, description="weight of the inflation zone "
                                        "(TEB: 0.2) [1/m^2]")
        weight_dynamic_obstacle: float = Field(100.0, ge=0, description="weight of a predicted "
                                               "pedestrian closer than the minimum distance "
                                               "(TEB: 50) [1/m^2]")
        weight_dynamic_inflation: float = Field(1.0, ge=0, description="weight of a "
                                                "pedestrian's inflation zone (TEB: 0.1) "
                                                "[1/m^2]")
        weight_goal: float = Field(20.0, ge=0, description="weight of the band's end point's "
                                   "distance to the sub-goal (TEB: a fixed end pose) [1/m^2]")
        max_iterations: int = Field(15, ge=1, description="IPOPT iteration limit (TEB: 5 inner "
                                    "x 4 outer iterations) [-]")
        precompile: bool = Field(True, description="build the NLP of every slot count at the "
                                 "first reset (about 0.1 s each) instead of on first use [-]")

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        p = self.params
        if p.precompile:
            for mp in slot_ladder(p.max_pedestrians):
                for ms in slot_ladder(p.max_static):
                    _teb_nlp(p, robot, mp, ms)
        self.band_: np.ndarray | None = None  # (N - 1, 4) in the frame of pose_
        self.pose_: np.ndarray | None = None
        self.dual_: np.ndarray | None = None

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        goal = np.array(obs.subgoal, dtype=float)
        twist = np.array(robot.clip(float(obs.twist[0]), float(obs.twist[1])))
        if self.band_ is None or self.pose_ is None:
            band = initial_band(goal, p.n_poses, 0.5 * robot.v_max, p.dt_min)
        else:
            band = band_in_frame(self.band_, self.pose_, obs.pose)
        band[:, 3] = np.clip(band[:, 3], p.dt_min, p.dt_max)
        horizon = float(band[:, 3].sum())
        ped, stat = self._obstacles(obs, robot, max(horizon, 1e-3) + 0.5)
        nlp = _teb_nlp(p, robot, ped.shape[1], stat.shape[1])
        # obstacles are costs only: every slot count's NLP has the same constraints, so the
        # duals carry over when the count changes
        dual = self.dual_ if self.dual_ is not None else np.zeros(nlp.n_dual)
        start = time.perf_counter()
        x, dts, lam = nlp.solver(goal, twist, ped, stat, band[:, :3].T, band[:, 3], dual)
        stats = nlp.solver.stats()
        elapsed_ms = 1000.0 * (time.perf_counter() - start)
        status = str(stats.get("return_status", "failed"))
        x = np.array(x, dtype=float).T
        dts = np.array(dts, dtype=float).ravel()
        info = {"solve_ms": elapsed_ms, "iterations": float(stats.get("iter_count", 0)),
                "pedestrians": float(ped.shape[1]), "static": float(stat.shape[1])}
        failure = None
        if not stats.get("success", False) and status != "Maximum_Iterations_Exceeded":
            failure = f"ipopt: {status}"
        elif not (np.all(np.isfinite(x)) and np.all(np.isfinite(dts))):
            failure = "ipopt: non-finite band"
        if failure is not None:
            self.band_ = self.pose_ = self.dual_ = None
            dt = max(float(obs.dt), 1e-3)
            v, w = robot.clip(float(twist[0]) - robot.acc_v * dt, 0.0)
            return Command(v, w, CommandDebug(fallback=failure, info=info))
        self.band_ = np.column_stack([x, dts])
        self.pose_ = np.array(obs.pose, dtype=float)
        self.dual_ = np.array(lam, dtype=float).ravel()
        v0 = x[0, 0] / dts[0]  # s_0 = (0, 0, 0): the first segment's forward part
        w0 = x[0, 2] / dts[0]
        v, w = robot.clip(float(v0), float(w0))
        info["duration_s"] = float(dts.sum())
        return Command(v, w, CommandDebug(trajectory=x[:, :2].copy(),
                                          sample=np.array([v0, w0]), info=info))

    def _obstacles(self, obs: Observation, robot: RobotSpec,
                   horizon: float) -> tuple[np.ndarray, np.ndarray]:
        """Pedestrian slots (5, mp) and static slots (3, ms) for the NLP within reach of a
        band of ``horizon`` [s], padded to the ladder's slot counts."""
        p = self.params
        speed = max(abs(robot.v_min), robot.v_max)
        margin = p.min_obstacle_dist + p.inflation_dist
        near = nearby_tracks(obs.tracks, p.neighbor_range)
        pos = obs.tracks.positions[near]
        vel = obs.tracks.velocities[near]
        rad = np.full(len(near), robot.radius + p.pedestrian_radius + p.min_obstacle_dist)
        times = np.linspace(0.0, horizon, 11)
        keep = np.flatnonzero(reachable_tracks(pos, vel, rad, speed, times, margin))
        keep = keep[:p.max_pedestrians]
        mp = _slots_for(len(keep), p.max_pedestrians)
        ped = np.zeros((5, mp))
        ped[0, :] = _FAR
        ped[:2, :len(keep)] = pos[keep].T
        ped[2:4, :len(keep)] = vel[keep].T
        ped[4, :len(keep)] = rad[keep]
        pts = obstacle_points(obs.scan, p.obstacle_range, p.static_sectors,
                              exclude=pos, exclude_radius=p.pedestrian_radius + p.safety_margin)
        r_s = robot.radius + p.min_obstacle_dist
        d = np.hypot(pts[:, 0], pts[:, 1])
        order = np.argsort(d, kind="stable")
        order = order[d[order] - r_s <= speed * horizon + margin][:p.max_static]
        ms = _slots_for(len(order), p.max_static)
        stat = np.zeros((3, ms))
        stat[0, :] = _FAR
        stat[:2, :len(order)] = pts[order].T
        stat[2, :len(order)] = r_s
        return ped, stat
