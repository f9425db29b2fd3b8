"""Model predictive control of the unicycle among predicted pedestrians.

The textbook crowd MPC (e.g. Rawlings, Mayne & Diehl, *Model Predictive Control: Theory,
Computation and Design*, 2017), pedestrians predicted at constant velocity; the ``osqp``
variant is a real-time iteration (Diehl, Bock & Schloder, "A real-time iteration scheme for
nonlinear optimization in optimal feedback control", SIAM J. Control Optim. 43(5), 2005)
solved with OSQP (Stellato et al., Math. Prog. Comp. 12, 2020).

Problem, robot frame, N = horizon / step steps of length h, state (x, y, theta), control
(v, w), midpoint discretisation
``x+ = x + h v cos(theta + h w / 2)``, ``y+ = y + h v sin(theta + h w / 2)``,
``theta+ = theta + h w``, from (0, 0, 0):

    minimise  sum_k goal_weight |p_k - g|^2 + terminal_weight |p_N - g|^2 + turn_weight w_k^2
              + accel_weight (v_k - v_{k-1})^2 + turn_accel_weight (w_k - w_{k-1})^2
              + slack_weight sum_j s_j + slack_weight_sq sum_j s_j^2
    subject to  velocity limits, |v_k - v_{k-1}| <= a_v h, |w_k - w_{k-1}| <= a_w h
                (v_{-1}, w_{-1}: the current twist), s_j >= 0,
                pedestrians j, steps k:  |p_k - o_j(t_k)| + s_j >= R_j,
                scan points j, steps k:  n_j . p_k - s_j <= |q_j| - R_s.

g is the sub-goal. Pedestrians: the ``max_pedestrians`` nearest tracks, predicted at constant
velocity ``o_j(t) = p_j + v_j t``; R_j is the robot radius + pedestrian radius + margin, the
pedestrian radius grown by ``covariance_sigma`` standard deviations of the track's position
uncertainty. Static obstacles: the nearest scan return q_j (not within a track) in each of
``max_static`` equal sectors around the robot, each turned into the half-plane facing the
robot at that point (``n_j = q_j / |q_j|``, R_s the robot radius + margin): a wall then
constrains the robot along its whole length instead of at one point. One slack per obstacle
keeps the problem feasible (soft constraints); unused slots are switched off.

Obstacles out of reach are left out: the robot is within ``v t_k`` of the origin at step k
(v the largest speed magnitude), so a pedestrian with ``|o_j(t_k)| - R_j > v t_k`` at every
step, or a half-plane with ``b_j > v t_N``, cannot bind any feasible plan and dropping it
changes neither the problem's solution nor its cost (its slack is 0 at the optimum). In a
crowd most slots are out of reach (lobby, 35 pedestrians: one to four reachable pedestrians
and mostly no reachable wall within the 2 s horizon), so the solver sees a much smaller
problem: IPOPT gets one compiled NLP per count of pedestrian and of static slots on the ladder
0, 1, 2, 4, ..., max (:func:`slot_ladder`; the reachable obstacles fill the smallest that
holds them, the rest of its slots unused). OSQP keeps every row: switching out-of-reach rows
off (infinite bounds) changes OSQP's per-row step sizes, and measured paired it was no faster
(median 1.03x, mean 1.23x of the full QP).

``solver="ipopt"``: the nonlinear program, written with casadi's Opti stack and solved by
IPOPT, warm-started from the previous solution shifted by one control period (primal and
dual). ``solver="osqp"``: one quadratic program per decision, the problem linearised around
the shifted previous solution (dynamics by their Jacobians, a pedestrian constraint by the
tangent half-plane ``n . (p_k - o_j) + s_j >= R_j``, n the unit vector from the predicted
pedestrian to the linearisation point), with a fixed sparsity pattern updated in place.

A solver failure, or a solve longer than ``time_budget_ms``, gives a safe fallback instead:
brake at the acceleration limit and stop turning, with ``debug.fallback`` saying why.
casadi and osqp are imported only when the planner is reset.

This module holds the planner (parameters, the scene of a decision, warm starts, pruning,
fallback); the two backends that build and solve the problem are
:mod:`navkit.planners.mpc_solvers`.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Literal

import numpy as np
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation, RobotSpec
from navkit.planners.base import Planner
from navkit.planners.common import CrowdParams, nearby_tracks, obstacle_points, pedestrian_radii
from navkit.planners.mpc_solvers import IpoptBackend, MPCScene, OsqpBackend, ipopt_backend, rollout


@functools.lru_cache(maxsize=64)
def slot_ladder(m: int) -> tuple[int, ...]:
    """The slot counts IPOPT gets an NLP for, up to ``m``: 0, 1, 2, 4, 8, ... and m."""
    sizes = {0, m} | {2 ** i for i in range(max(m, 1).bit_length()) if 2 ** i < m}
    return tuple(sorted(sizes))


def _slots_for(count: int, m: int) -> int:
    """The smallest ladder count that holds ``count`` obstacles."""
    return next(k for k in slot_ladder(m) if k >= count)


class MPCPlanner(Planner, name="mpc",
                 paper="Rawlings, Mayne & Diehl, Model Predictive Control, 2017; real-time "
                       "iteration: Diehl, Bock & Schloder, SIAM J. Control Optim. 2005"):
    """Unicycle MPC among constant-velocity pedestrians and scan half-planes (IPOPT / OSQP).

    Collision constraints are soft (one slack per obstacle); see the module docstring.
    """

    class Params(CrowdParams):
        horizon: float = Field(2.0, gt=0, description="prediction horizon [s]")
        step: float = Field(0.1, gt=0, description="discretisation step h [s]")
        solver: Literal["ipopt", "osqp"] = Field("ipopt", description="ipopt: the nonlinear "
                                                 "program (casadi Opti + IPOPT); osqp: one "
                                                 "linearised QP per decision (OSQP) [-]")
        max_pedestrians: int = Field(5, ge=0, le=50, description="obstacle slots for the "
                                     "nearest tracked pedestrians [-]")
        max_static: int = Field(6, ge=0, le=50, description="obstacle slots for scan points: "
                                "the nearest return in each of this many equal sectors of the "
                                "full circle [-]")
        covariance_sigma: float = Field(2.0, ge=0, description="a pedestrian's radius grows by "
                                        "this many standard deviations of its position "
                                        "uncertainty [-]")
        goal_weight: float = Field(0.1, ge=0, description="weight of |p_k - g|^2 at every step "
                                   "[1/m^2]")
        terminal_weight: float = Field(1.0, ge=0, description="extra weight of |p_N - g|^2 "
                                       "[1/m^2]")
        turn_weight: float = Field(0.01, ge=0, description="weight of w_k^2 [s^2/rad^2]")
        accel_weight: float = Field(0.1, ge=0, description="weight of (v_k - v_{k-1})^2 "
                                    "[s^2/m^2]")
        turn_accel_weight: float = Field(0.01, ge=0, description="weight of (w_k - w_{k-1})^2 "
                                         "[s^2/rad^2]")
        slack_weight: float = Field(1000.0, ge=0, description="linear weight of a collision "
                                    "constraint violation s_j [1/m]")
        slack_weight_sq: float = Field(1000.0, ge=0, description="quadratic weight of a "
                                       "violation s_j [1/m^2]")
        max_iterations: int | None = Field(None, ge=1, description="solver iteration limit; "
                                           "None: 100 for IPOPT, 2000 for OSQP [-]")
        prune_unreachable: bool = Field(True, description="IPOPT: leave out the obstacles "
                                        "that cannot bind within the horizon (the solution is "
                                        "unchanged, the NLP smaller); False: every slot in "
                                        "every solve [-]")
        precompile: bool = Field(True, description="IPOPT: build the NLP for every ladder "
                                 "of reachable-obstacle counts at the first reset (about 3.5 s "
                                 "per parameter set and process) so that no decision waits "
                                 "for one; False: build each on first use (about 0.1 s) [-]")
        time_budget_ms: float | None = Field(
            None, gt=0, description="a solve taking longer is replaced by the safe fallback "
            "(the planner then depends on the machine's load); None: no budget [ms]")

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        p = self.params
        self.n_ = max(1, int(round(p.horizon / p.step)))
        self.times_ = p.step * np.arange(1, self.n_ + 1)
        if p.solver == "ipopt":
            # one NLP per ladder of reachable-obstacle counts, picked at each decision
            if p.precompile and p.prune_unreachable:
                for mp in slot_ladder(p.max_pedestrians):
                    for ms in slot_ladder(p.max_static):
                        ipopt_backend(p, robot, self.n_, mp, ms)
            self.backend_: IpoptBackend | OsqpBackend = ipopt_backend(
                p, robot, self.n_, p.max_pedestrians, p.max_static)
        else:
            self.backend_ = OsqpBackend(p, robot, self.n_)
        self.plan_: np.ndarray | None = None
        self.dual_: np.ndarray | None = None

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        scene = self._scene(obs)
        if self.plan_ is None:
            guess = self._initial_guess(scene, robot)
        else:
            shift = min(int(round(float(obs.dt) / p.step)), self.n_)
            guess = np.vstack([self.plan_[shift:], np.repeat(self.plan_[-1:], shift, axis=0)])
        guess = np.column_stack([np.clip(guess[:, 0], robot.v_min, robot.v_max),
                                 np.clip(guess[:, 1], -robot.w_max, robot.w_max)])
        start = time.perf_counter()
        backend = self.backend_
        if p.solver == "ipopt" and p.prune_unreachable:
            peds, statics = scene.in_reach(max(abs(robot.v_min), robot.v_max), self.times_)
            near_p = np.flatnonzero(peds.any(axis=1))
            near_s = np.flatnonzero(statics.any(axis=1))
            mp = _slots_for(len(near_p), p.max_pedestrians)
            ms = _slots_for(len(near_s), p.max_static)
            scene = scene.subset(near_p, near_s, mp, ms)
            backend = ipopt_backend(p, robot, self.n_, mp, ms)
        dual = self.dual_ if backend is self.backend_ else None
        self.backend_ = backend
        u, dual, failure, iters = backend.solve(scene, guess, dual)
        elapsed_ms = 1000.0 * (time.perf_counter() - start)
        if failure is None and p.time_budget_ms is not None and elapsed_ms > p.time_budget_ms:
            failure = f"time budget exceeded ({elapsed_ms:.1f} ms > {p.time_budget_ms:g} ms)"
        if failure is None and not np.all(np.isfinite(u)):
            failure = f"{p.solver}: non-finite solution"
        info = {"solve_ms": elapsed_ms, "iterations": float(iters)}
        if failure is not None:
            self.plan_ = None
            self.dual_ = None
            dt = max(float(obs.dt), 1e-3)
            v, w = robot.clip(float(scene.twist[0]) - robot.acc_v * dt, 0.0)
            return Command(v, w, CommandDebug(fallback=failure, info=info))
        self.plan_ = u
        self.dual_ = dual
        v, w = robot.clip(float(u[0, 0]), float(u[0, 1]))
        return Command(v, w, CommandDebug(trajectory=rollout(u, p.step)[:, :2],
                                          sample=u[0].copy(), info=info))

    def _initial_guess(self, scene: MPCScene, robot: RobotSpec) -> np.ndarray:
        """Turn towards the sub-goal over half the horizon at half speed (cold start)."""
        bearing = math.atan2(float(scene.goal[1]), float(scene.goal[0]))
        w = float(np.clip(2.0 * bearing / self.params.horizon, -robot.w_max, robot.w_max))
        guess = np.empty((self.n_, 2))
        guess[:, 0] = 0.5 * robot.v_max * max(math.cos(bearing), 0.0)
        guess[:, 1] = w
        return guess

    def _scene(self, obs: Observation) -> MPCScene:
        p = self.params
        robot = obs.robot
        near = nearby_tracks(obs.tracks, p.neighbor_range)
        idx = near[:p.max_pedestrians]
        mp, n_ped = p.max_pedestrians, len(idx)
        positions = np.zeros((mp, 2))
        velocities = np.zeros((mp, 2))
        radii = np.zeros(mp)
        positions[:n_ped] = obs.tracks.positions[idx]
        velocities[:n_ped] = obs.tracks.velocities[idx]
        radii[:n_ped] = (pedestrian_radii(obs.tracks, idx, p.pedestrian_radius,
                                          p.covariance_sigma) + robot.radius + p.safety_margin)
        normals = np.zeros((p.max_static, 2))
        offsets = np.full(p.max_static, np.inf)
        if p.max_static:
            static = obstacle_points(obs.scan, p.obstacle_range, p.max_static,
                                     exclude=obs.tracks.positions[near],
                                     exclude_radius=p.pedestrian_radius + p.safety_margin)
            d = np.hypot(static[:, 0], static[:, 1])
            ok = d > 1e-6
            k = int(ok.sum())
            normals[:k] = static[ok] / d[ok, None]
            offsets[:k] = d[ok] - robot.radius - p.safety_margin
        twist = np.array(robot.clip(float(obs.twist[0]), float(obs.twist[1])))
        return MPCScene(np.array(obs.subgoal, dtype=float), positions, velocities, radii,
                        normals, offsets, twist)
