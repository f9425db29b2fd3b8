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
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation, RobotSpec
from navkit.planners.base import Planner
from navkit.planners.common import CrowdParams, nearby_tracks, obstacle_points, pedestrian_radii

_DIST_EPS = 1e-6  # [m^2] smooths |p - o| at p = o
_LIN_SPEED = 0.1  # [-] least forward speed of the OSQP linearisation point, times v_max
_OFF = 1e3  # [m] offset of an unused half-plane slot for IPOPT (inactive, but finite)
_REACH_MARGIN = 0.05  # [m] an obstacle this close to out of reach is still kept


@dataclass(frozen=True)
class _Scene:
    """One decision's data (robot frame): the sub-goal (2,); pedestrian slots: positions and
    velocities (Mp, 2), radii (Mp,) (0: unused); static slots: normals (Ms, 2) and offsets
    (Ms,) of the half-planes ``n . p <= b`` (inf: unused); the current twist (2,), clipped."""

    goal: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    twist: np.ndarray

    def in_reach(self, speed: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Which constraints can bind: (Mp, N) for the pedestrian slots and (Ms, N) for the
        static slots at the prediction times ``t`` (N,) [s], for a robot never faster than
        ``speed`` [m/s] (then ``|p_k| <= speed t_k``), with ``_REACH_MARGIN`` to spare."""
        reach = speed * t + _REACH_MARGIN
        pred = self.positions[:, None, :] + t[None, :, None] * self.velocities[:, None, :]
        gap = np.hypot(pred[..., 0], pred[..., 1]) - self.radii[:, None]
        peds = (gap <= reach[None, :]) & (self.radii[:, None] > 0.0)
        statics = self.offsets[:, None] <= reach[None, :]
        return peds, statics

    def subset(self, peds: np.ndarray, statics: np.ndarray, mp: int, ms: int) -> _Scene:
        """The scene with only the given pedestrian and static slots (index arrays), padded
        with unused slots to ``mp`` and ``ms`` slots."""
        pad_p, pad_s = mp - len(peds), ms - len(statics)
        return _Scene(self.goal, np.vstack([self.positions[peds], np.zeros((pad_p, 2))]),
                      np.vstack([self.velocities[peds], np.zeros((pad_p, 2))]),
                      np.concatenate([self.radii[peds], np.zeros(pad_p)]),
                      np.vstack([self.normals[statics], np.zeros((pad_s, 2))]),
                      np.concatenate([self.offsets[statics], np.full(pad_s, np.inf)]),
                      self.twist)


@functools.lru_cache(maxsize=64)
def slot_ladder(m: int) -> tuple[int, ...]:
    """The slot counts IPOPT gets an NLP for, up to ``m``: 0, 1, 2, 4, 8, ... and m."""
    sizes = {0, m} | {2 ** i for i in range(max(m, 1).bit_length()) if 2 ** i < m}
    return tuple(sorted(sizes))


def _slots_for(count: int, m: int) -> int:
    """The smallest ladder count that holds ``count`` obstacles."""
    return next(k for k in slot_ladder(m) if k >= count)


def rollout(u: np.ndarray, h: float) -> np.ndarray:
    """States (N, 3) after each control of ``u`` (N, 2) from (0, 0, 0) (midpoint rule)."""
    v, w = u[:, 0], u[:, 1]
    th = np.cumsum(h * w)
    phi = th - 0.5 * h * w  # the heading before the step plus half its turn
    x = np.empty((u.shape[0], 3))
    x[:, 0] = np.cumsum(h * v * np.cos(phi))
    x[:, 1] = np.cumsum(h * v * np.sin(phi))
    x[:, 2] = th
    return x


class _IpoptBackend:
    """The nonlinear program on casadi's Opti stack, solved by IPOPT."""

    def __init__(self, p: MPCPlanner.Params, robot: RobotSpec, n: int, mp: int,
                 ms: int) -> None:
        import casadi as ca

        h = p.step
        opti = ca.Opti()
        X = opti.variable(3, n)
        U = opti.variable(2, n)
        S = opti.variable(mp + ms)
        pos = opti.parameter(2, mp)
        vel = opti.parameter(2, mp)
        rad = opti.parameter(mp)
        nrm = opti.parameter(2, ms)
        off = opti.parameter(ms)
        goal = opti.parameter(2)
        twist = opti.parameter(2)
        cost = 0
        prev = ca.DM.zeros(3)
        for k in range(n):
            v, w = U[0, k], U[1, k]
            phi = prev[2] + 0.5 * h * w
            opti.subject_to(X[:, k] == prev + h * ca.vertcat(v * ca.cos(phi), v * ca.sin(phi), w))
            prev = X[:, k]
            t = h * (k + 1)
            for j in range(mp):
                d = X[:2, k] - (pos[:, j] + t * vel[:, j])
                opti.subject_to(ca.sqrt(ca.sumsqr(d) + _DIST_EPS) + S[j] >= rad[j])
            for j in range(ms):
                opti.subject_to(ca.dot(nrm[:, j], X[:2, k]) - S[mp + j] <= off[j])
            cost += p.goal_weight * ca.sumsqr(X[:2, k] - goal) + p.turn_weight * w ** 2
        cost += p.terminal_weight * ca.sumsqr(X[:2, n - 1] - goal)
        dU = ca.horzcat(U[:, 0] - twist, U[:, 1:] - U[:, :-1])
        cost += p.accel_weight * ca.sumsqr(dU[0, :]) + p.turn_accel_weight * ca.sumsqr(dU[1, :])
        cost += p.slack_weight * ca.sum1(S) + p.slack_weight_sq * ca.sumsqr(S)
        opti.minimize(cost)
        opti.subject_to(opti.bounded(robot.v_min, U[0, :], robot.v_max))
        opti.subject_to(opti.bounded(-robot.w_max, U[1, :], robot.w_max))
        opti.subject_to(opti.bounded(-robot.acc_v * h, dU[0, :], robot.acc_v * h))
        opti.subject_to(opti.bounded(-robot.acc_w * h, dU[1, :], robot.acc_w * h))
        if mp + ms:
            opti.subject_to(S >= 0)
        ipopt: dict[str, Any] = {
            # real-time settings: stop at the first iterate within 1 cm of feasibility with a
            # small complementarity; the next decision re-solves anyway
            "print_level": 0, "sb": "yes", "max_iter": p.max_iterations or 100, "tol": 1e-3,
            "acceptable_tol": 1e-1, "acceptable_iter": 1, "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6, "mu_init": 1e-3,
        }
        if p.time_budget_ms is not None:
            ipopt["max_wall_time"] = p.time_budget_ms / 1000.0
        opti.solver("ipopt", {"expand": True, "print_time": False}, ipopt)
        # a casadi Function around the solver: much less overhead per call than Opti.solve
        self.solver = opti.to_function(
            "mpc", [pos, vel, rad, nrm, off, goal, twist, X, U, S, opti.lam_g], [U, opti.lam_g])
        self.step = h
        self.n_dual = int(opti.ng)

    def solve(self, scene: _Scene, u_guess: np.ndarray,
              dual: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None, str | None, int]:
        """Controls (N, 2), duals for the next warm start, failure reason or None, iterations."""
        offsets = np.where(np.isfinite(scene.offsets), scene.offsets, _OFF)
        n_slack = scene.radii.shape[0] + offsets.shape[0]
        u, lam = self.solver(scene.positions.T, scene.velocities.T, scene.radii,
                             scene.normals.T, offsets, scene.goal, scene.twist,
                             rollout(u_guess, self.step).T, u_guess.T, np.zeros(n_slack),
                             dual if dual is not None else np.zeros(self.n_dual))
        stats = self.solver.stats()
        iters = int(stats.get("iter_count", 0))
        if not stats.get("success", False):
            return u_guess, None, f"ipopt: {stats.get('return_status', 'failed')}", iters
        return np.array(u, dtype=float).T, np.array(lam, dtype=float).ravel(), None, iters


@functools.lru_cache(maxsize=128)
def _ipopt_backend(p: MPCPlanner.Params, robot: RobotSpec, n: int, mp: int,
                   ms: int) -> _IpoptBackend:
    """Building the NLP takes about 0.1 s: one per (params, robot, number of pedestrian slots
    ``mp`` and of static slots ``ms``) and process.

    Every input of a solve (parameters, primal and dual guesses) is an argument of the solver
    function, so the shared function carries no state from one planner or episode to the next.
    """
    return _IpoptBackend(p, robot, n, mp, ms)


class _OsqpBackend:
    """The problem linearised around a guess, one sparse QP solved by OSQP (real-time
    iteration). Variables z = [x_1..x_N (3 each), u_0..u_{N-1} (2 each), s (Mp + Ms)]."""

    def __init__(self, p: MPCPlanner.Params, robot: RobotSpec, n: int) -> None:
        import osqp
        import scipy.sparse as sp

        mp, ms = p.max_pedestrians, p.max_static
        m = mp + ms
        self.p, self.robot, self.n, self.h = p, robot, n, p.step
        nz = 5 * n + m
        ks = np.arange(n)
        ix = 3 * ks  # index of x_{k+1}; +1 y, +2 theta
        iu = 3 * n + 2 * ks  # index of v_k; +1 w_k
        is_ = 5 * n + np.arange(m)
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        # dynamics rows 3k + c: x_{k+1} - A_k x_k - B_k u_k = c_k (x_0 = 0 is not a variable)
        k1 = ks[1:]
        for c in range(3):
            rows += [3 * ks + c, 3 * k1 + c]
            cols += [ix + c, ix[k1 - 1] + c]
        rows += [3 * k1, 3 * k1 + 1]
        cols += [ix[k1 - 1] + 2, ix[k1 - 1] + 2]
        rows += [3 * ks, 3 * ks, 3 * ks + 1, 3 * ks + 1, 3 * ks + 2]
        cols += [iu, iu + 1, iu, iu + 1, iu + 1]
        # obstacle rows 3n + j n + k (pedestrians, then static): a_x x_k + a_y y_k +- s_j
        self.r_obs = 3 * n
        jj, kk = np.meshgrid(np.arange(m), ks, indexing="ij")
        orow = (self.r_obs + jj * n + kk).ravel()
        rows += [orow, orow, orow]
        cols += [ix[kk.ravel()], ix[kk.ravel()] + 1, is_[jj.ravel()]]
        self.r_static = self.r_obs + mp * n
        # input bounds, rate bounds, slack bounds
        self.r_u = self.r_obs + m * n
        rows += [self.r_u + 2 * ks, self.r_u + 2 * ks + 1]
        cols += [iu, iu + 1]
        self.r_rate = self.r_u + 2 * n
        rr = self.r_rate + 2 * (k1 - 1)
        rows += [rr, rr + 1, rr, rr + 1]
        cols += [iu[k1], iu[k1] + 1, iu[k1 - 1], iu[k1 - 1] + 1]
        self.r_s = self.r_rate + 2 * (n - 1)
        rows += [self.r_s + np.arange(m)]
        cols += [is_]
        self.n_rows = self.r_s + m
        r = np.concatenate(rows)
        c = np.concatenate(cols)
        tag = sp.csc_matrix((np.arange(1, r.size + 1, dtype=float), (r, c)),
                            shape=(self.n_rows, nz))
        tag.sort_indices()
        self.perm = tag.data.astype(np.int64) - 1  # CSC entry -> position in the value list
        self.ix, self.iu, self.is_ = ix, iu, is_
        self.slack_sign = np.concatenate([np.ones(mp * n), -np.ones(ms * n)])

        # constant cost: 0.5 z' P z + q' z
        diag = np.zeros(nz)
        diag[ix] = diag[ix + 1] = 2.0 * p.goal_weight
        diag[ix[-1]] += 2.0 * p.terminal_weight
        diag[ix[-1] + 1] += 2.0 * p.terminal_weight
        appear = np.where(ks < n - 1, 2.0, 1.0)  # each u_k is in one or two rate terms
        diag[iu] = 2.0 * p.accel_weight * appear
        diag[iu + 1] = 2.0 * p.turn_weight + 2.0 * p.turn_accel_weight * appear
        diag[is_] = 2.0 * p.slack_weight_sq
        off_r = np.concatenate([iu[:-1], iu[:-1] + 1])
        off_c = np.concatenate([iu[1:], iu[1:] + 1])
        off_v = np.concatenate([np.full(n - 1, -2.0 * p.accel_weight),
                                np.full(n - 1, -2.0 * p.turn_accel_weight)])
        P = sp.csc_matrix((np.concatenate([diag, off_v]),
                           (np.concatenate([np.arange(nz), off_r]),
                            np.concatenate([np.arange(nz), off_c]))), shape=(nz, nz))
        self.nz = nz
        # 1e-2 tolerances: about 1 cm on the constraints, enough for a re-solved controller
        settings: dict[str, Any] = {"verbose": False, "eps_abs": 1e-2, "eps_rel": 1e-2,
                                    "check_termination": 5, "polishing": False,
                                    "warm_starting": True,
                                    "max_iter": p.max_iterations or 2000}
        if p.time_budget_ms is not None:
            settings["time_limit"] = p.time_budget_ms / 1000.0
        self.solver = osqp.OSQP()
        self.solver.setup(
            P=sp.triu(P, format="csc"), q=np.zeros(nz),
            A=sp.csc_matrix((np.ones(r.size)[self.perm], tag.indices, tag.indptr),
                            shape=tag.shape),
            l=np.full(self.n_rows, -np.inf), u=np.full(self.n_rows, np.inf), **settings)
        self.solved = {int(osqp.SolverStatus.OSQP_SOLVED),
                       int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)}

    def solve(self, scene: _Scene, u_guess: np.ndarray,
              dual: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None, str | None, int]:
        """Controls (N, 2), duals for the next warm start, failure reason or None, iterations."""
        p, robot, n, h = self.p, self.robot, self.n, self.h
        # linearise around a guess that moves: at v = 0 the heading has no first-order effect
        # on the position and the QP could never decide to turn
        u_lin = np.column_stack([np.maximum(u_guess[:, 0], _LIN_SPEED * robot.v_max),
                                 u_guess[:, 1]])
        xb = rollout(u_lin, h)
        th = np.concatenate([[0.0], xb[:-1, 2]])  # heading before each step
        vb, wb = u_lin[:, 0], u_lin[:, 1]
        phi = th + 0.5 * h * wb
        cphi, sphi = np.cos(phi), np.sin(phi)
        a02 = h * vb[1:] * sphi[1:]  # minus the Jacobian entries: theta_k in the x, y rows
        a12 = -h * vb[1:] * cphi[1:]
        b00, b01 = -h * cphi, 0.5 * h * h * vb * sphi
        b10, b11 = -h * sphi, -0.5 * h * h * vb * cphi
        b21 = np.full(n, -h)
        # c_k = x_{k+1} - A_k x_k - B_k u_k at the linearisation point
        prev = np.vstack([np.zeros((1, 3)), xb[:-1]])
        lin = np.zeros((n, 3))
        lin[:, 0] = xb[:, 0] - prev[:, 0] + b00 * vb + b01 * wb
        lin[:, 1] = xb[:, 1] - prev[:, 1] + b10 * vb + b11 * wb
        lin[:, 2] = xb[:, 2] - prev[:, 2] + b21 * wb
        lin[1:, 0] += a02 * prev[1:, 2]
        lin[1:, 1] += a12 * prev[1:, 2]

        t = h * np.arange(1, n + 1)
        obst = scene.positions[:, None, :] + t[None, :, None] * scene.velocities[:, None, :]
        diff = xb[None, :, :2] - obst  # (Mp, N, 2)
        dist = np.hypot(diff[..., 0], diff[..., 1])
        normal = np.where(dist[..., None] > 1e-6, diff / np.maximum(dist, 1e-6)[..., None],
                          np.array([-1.0, 0.0]))
        static_n = np.broadcast_to(scene.normals[:, None, :], (len(scene.offsets), n, 2))
        coef = np.concatenate([normal.reshape(-1, 2), static_n.reshape(-1, 2)])
        ones_n = np.ones(n)
        values = np.concatenate([
            ones_n, -ones_n[1:], ones_n, -ones_n[1:], ones_n, -ones_n[1:],
            a02, a12, b00, b01, b10, b11, b21,
            coef[:, 0], coef[:, 1], self.slack_sign,
            ones_n, ones_n, np.ones(n - 1), np.ones(n - 1), -np.ones(n - 1), -np.ones(n - 1),
            np.ones(len(self.is_))])
        lo = np.empty(self.n_rows)
        hi = np.empty(self.n_rows)
        lo[:3 * n] = hi[:3 * n] = lin.ravel()
        active = (scene.radii > 0.0)[:, None]
        bound = scene.radii[:, None] + (normal * obst).sum(axis=2)
        lo[self.r_obs:self.r_static] = np.where(active, bound, -np.inf).ravel()
        hi[self.r_obs:self.r_static] = np.inf
        lo[self.r_static:self.r_u] = -np.inf
        hi[self.r_static:self.r_u] = np.repeat(scene.offsets, n)
        lo[self.r_u:self.r_rate:2], hi[self.r_u:self.r_rate:2] = robot.v_min, robot.v_max
        lo[self.r_u + 1:self.r_rate:2], hi[self.r_u + 1:self.r_rate:2] = -robot.w_max, robot.w_max
        v0, w0 = scene.twist
        lo[self.r_u] = max(robot.v_min, v0 - robot.acc_v * h)
        hi[self.r_u] = min(robot.v_max, v0 + robot.acc_v * h)
        lo[self.r_u + 1] = max(-robot.w_max, w0 - robot.acc_w * h)
        hi[self.r_u + 1] = min(robot.w_max, w0 + robot.acc_w * h)
        lo[self.r_rate:self.r_s:2], hi[self.r_rate:self.r_s:2] = (-robot.acc_v * h,
                                                                  robot.acc_v * h)
        lo[self.r_rate + 1:self.r_s:2], hi[self.r_rate + 1:self.r_s:2] = (-robot.acc_w * h,
                                                                          robot.acc_w * h)
        lo[self.r_s:], hi[self.r_s:] = 0.0, np.inf

        q = np.zeros(self.nz)
        goal_w = np.full(n, 2.0 * p.goal_weight)
        goal_w[-1] += 2.0 * p.terminal_weight
        q[self.ix] = -goal_w * scene.goal[0]
        q[self.ix + 1] = -goal_w * scene.goal[1]
        q[self.iu[0]] = -2.0 * p.accel_weight * v0
        q[self.iu[0] + 1] = -2.0 * p.turn_accel_weight * w0
        q[self.is_] = p.slack_weight

        z0 = np.zeros(self.nz)
        z0[self.ix], z0[self.ix + 1], z0[self.ix + 2] = xb[:, 0], xb[:, 1], xb[:, 2]
        z0[self.iu], z0[self.iu + 1] = vb, wb
        self.solver.update(q=q, l=lo, u=hi, Ax=values[self.perm])
        self.solver.warm_start(x=z0, y=dual if dual is not None else np.zeros(self.n_rows))
        res = self.solver.solve(raise_error=False)
        iters = int(res.info.iter)
        if res.info.status_val not in self.solved or res.x is None:
            return u_guess, None, f"osqp: {res.info.status}", iters
        u = np.stack([res.x[self.iu], res.x[self.iu + 1]], axis=1)
        return u, np.array(res.y, dtype=float), None, iters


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
                        _ipopt_backend(p, robot, self.n_, mp, ms)
            self.backend_: _IpoptBackend | _OsqpBackend = _ipopt_backend(
                p, robot, self.n_, p.max_pedestrians, p.max_static)
        else:
            self.backend_ = _OsqpBackend(p, robot, self.n_)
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
            backend = _ipopt_backend(p, robot, self.n_, mp, ms)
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

    def _initial_guess(self, scene: _Scene, robot: RobotSpec) -> np.ndarray:
        """Turn towards the sub-goal over half the horizon at half speed (cold start)."""
        bearing = math.atan2(float(scene.goal[1]), float(scene.goal[0]))
        w = float(np.clip(2.0 * bearing / self.params.horizon, -robot.w_max, robot.w_max))
        guess = np.empty((self.n_, 2))
        guess[:, 0] = 0.5 * robot.v_max * max(math.cos(bearing), 0.0)
        guess[:, 1] = w
        return guess

    def _scene(self, obs: Observation) -> _Scene:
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
        return _Scene(np.array(obs.subgoal, dtype=float), positions, velocities, radii,
                      normals, offsets, twist)
