"""The MPC's solver backends: one decision's problem, built and solved by IPOPT or OSQP.

The problem is :mod:`navkit.planners.mpc`'s (its docstring gives the cost, the constraints and
the discretisation): :class:`MPCScene` holds one decision's data in the robot frame,
:class:`IpoptBackend` the nonlinear program (casadi's Opti stack, IPOPT, primal and dual warm
starts), :class:`OsqpBackend` the quadratic program linearised around the shifted previous
solution (OSQP, fixed sparsity pattern updated in place). casadi and osqp are imported when a
backend is built.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from navkit.contract import RobotSpec

if TYPE_CHECKING:
    from navkit.planners.mpc import MPCPlanner

_DIST_EPS = 1e-6  # [m^2] smooths |p - o| at p = o
_LIN_SPEED = 0.1  # [-] least forward speed of the OSQP linearisation point, times v_max
_OFF = 1e3  # [m] offset of an unused half-plane slot for IPOPT (inactive, but finite)
_REACH_MARGIN = 0.05  # [m] an obstacle this close to out of reach is still kept


@dataclass(frozen=True)
class MPCScene:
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

    def subset(self, peds: np.ndarray, statics: np.ndarray, mp: int, ms: int) -> MPCScene:
        """The scene with only the given pedestrian and static slots (index arrays), padded
        with unused slots to ``mp`` and ``ms`` slots."""
        pad_p, pad_s = mp - len(peds), ms - len(statics)
        return MPCScene(self.goal, np.vstack([self.positions[peds], np.zeros((pad_p, 2))]),
                        np.vstack([self.velocities[peds], np.zeros((pad_p, 2))]),
                        np.concatenate([self.radii[peds], np.zeros(pad_p)]),
                        np.vstack([self.normals[statics], np.zeros((pad_s, 2))]),
                        np.concatenate([self.offsets[statics], np.full(pad_s, np.inf)]),
                        self.twist)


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


class IpoptBackend:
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

    def solve(self, scene: MPCScene, u_guess: np.ndarray,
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
def ipopt_backend(p: MPCPlanner.Params, robot: RobotSpec, n: int, mp: int,
                  ms: int) -> IpoptBackend:
    """Building the NLP takes about 0.1 s: one per (params, robot, number of pedestrian slots
    ``mp`` and of static slots ``ms``) and process.

    Every input of a solve (parameters, primal and dual guesses) is an argument of the solver
    function, so the shared function carries no state from one planner or episode to the next.
    """
    return IpoptBackend(p, robot, n, mp, ms)


class OsqpBackend:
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

    def solve(self, scene: MPCScene, u_guess: np.ndarray,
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


__all__ = ["IpoptBackend", "MPCScene", "OsqpBackend", "ipopt_backend", "rollout"]
