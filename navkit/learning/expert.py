"""The demonstrator: a privileged sampling planner with ground-truth pedestrians.

The supervised CNN (Xie, Xin & Dames, IROS 2021) and the PPO fine-tuning both start from
demonstrations. The original collected them from a human-tuned controller in Gazebo; navkit
uses this expert, which is *privileged* in the way it is run by
:mod:`navkit.learning.demos`: it receives the true pedestrians all around the robot (not the
camera's 90 deg view) with their true velocities, and it reads the exact static map
(``Observation.grid`` at the robot's pose) instead of the scan.

Each decision is a dynamic-window style search (Fox, Burgard & Thrun 1997) with predicted
pedestrians: ``v_samples`` x ``w_samples`` target twists are rolled out for ``horizon``
seconds under the robot's acceleration limits; pedestrians move at constant velocity, their
discs growing with the prediction time (``uncertainty_growth``). A rollout that comes within
``ped_margin`` of a pedestrian disc or within ``static_margin`` of the static map before
``hard_horizon`` is invalid; a predicted contact later costs in proportion to the share of
the horizon it spoils. Valid rollouts are scored by the distance of
their end point to the pure-pursuit sub-goal, the heading error there, the time spent close to
pedestrians and walls, and a small turning cost; when none is valid, the one that stays valid
longest wins (ties: the widest gap).

It is a Planner like any other (``navkit eval --planner expert --perception ground-truth``
runs it under the evaluation protocol), registered as ``expert``.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation
from navkit.planners.base import Planner, PlannerParams


class ExpertPlanner(Planner, name="expert",
                    description="privileged sampling planner (true pedestrians, exact map): "
                                "the demonstrator of the learned planners",
                    paper="Fox, Burgard & Thrun 1997 (dynamic window), with predicted "
                          "pedestrians"):
    """Privileged dynamic-window expert with constant-velocity pedestrian prediction."""

    class Params(PlannerParams):
        horizon: float = Field(2.5, gt=0, le=10, description="rollout length [s]")
        rollout_dt: float = Field(0.1, gt=0, le=1, description="rollout step [s]")
        v_samples: int = Field(6, ge=2, le=50, description="forward-speed samples [-]")
        w_samples: int = Field(17, ge=3, le=101, description="turn-rate samples [-]")
        pedestrian_radius: float = Field(0.35, gt=0, description="pedestrian disc radius [m]")
        uncertainty_growth: float = Field(0.15, ge=0, description="a predicted pedestrian's "
                                          "radius grows by this per second ahead [m/s]")
        ped_margin: float = Field(0.12, ge=0, description="clearance from a pedestrian disc "
                                  "below which a rollout is invalid [m]")
        static_margin: float = Field(0.08, ge=0, description="clearance from the static map "
                                     "below which a rollout is invalid [m]")
        hard_horizon: float = Field(1.2, gt=0, description="a predicted contact within this "
                                    "time makes a rollout invalid; a later one only costs "
                                    "[s]")
        late_contact_weight: float = Field(3.0, ge=0, description="cost of a predicted "
                                           "contact after hard_horizon, times the share of "
                                           "the horizon lost [-]")
        comfort: float = Field(0.7, ge=0, description="extra clearance from pedestrians that "
                               "is still penalised [m]")
        wall_comfort: float = Field(0.25, ge=0, description="extra clearance from walls that "
                                    "is still penalised [m]")
        goal_weight: float = Field(1.0, ge=0, description="cost per metre of end distance to "
                                   "the sub-goal [1/m]")
        heading_weight: float = Field(0.25, ge=0, description="cost per radian of end heading "
                                      "error towards the sub-goal [1/rad]")
        proximity_weight: float = Field(2.0, ge=0, description="cost of intruding the comfort "
                                        "zones, per metre and second [1/(m s)]")
        turn_weight: float = Field(0.03, ge=0, description="cost per rad/s of turn rate "
                                   "[s/rad]")
        smooth_weight: float = Field(0.08, ge=0, description="cost per rad/s of change from "
                                     "the current turn rate (keeps a turn going instead of "
                                     "dithering) [s/rad]")
        neighbor_range: float = Field(8.0, gt=0, description="pedestrians farther than this "
                                      "are ignored [m]")

    def reset(self, robot, goal, *, seed=None) -> None:  # type: ignore[override]
        super().reset(robot, goal, seed=seed)

    def _candidates(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        r = obs.robot
        p = self.params
        vs = np.linspace(max(r.v_min, 0.0), r.v_max, p.v_samples)
        ws = np.linspace(-r.w_max, r.w_max, p.w_samples)
        vv, ww = np.meshgrid(vs, ws, indexing="ij")
        return vv.ravel(), ww.ravel()

    def rollouts(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray, np.ndarray]:
        """(v targets (S,), w targets (S,), times (K,), positions (S, K, 2), headings (S, K))
        of every candidate, robot frame, under the acceleration limits."""
        p = self.params
        r = obs.robot
        vt, wt = self._candidates(obs)
        k = max(1, int(round(p.horizon / p.rollout_dt)))
        dt = p.horizon / k
        t = dt * np.arange(1, k + 1)
        v0, w0 = float(obs.twist[0]), float(obs.twist[1])
        v = v0 + np.clip(vt[:, None] - v0, -r.acc_v * t, r.acc_v * t)
        w = w0 + np.clip(wt[:, None] - w0, -r.acc_w * t, r.acc_w * t)
        th = np.cumsum(w * dt, axis=1) - 0.5 * w * dt
        x = np.cumsum(v * np.cos(th) * dt, axis=1)
        y = np.cumsum(v * np.sin(th) * dt, axis=1)
        return vt, wt, t, np.stack([x, y], axis=2), th + 0.5 * w * dt

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        vt, wt, t, pos, th = self.rollouts(obs)
        s, k = vt.shape[0], t.shape[0]
        dt = float(t[0])
        # static map: clearance of every rollout point, looked up in the map-frame grid
        x0, y0, h0 = (float(a) for a in obs.pose)
        c, sn = math.cos(h0), math.sin(h0)
        mx = x0 + c * pos[..., 0] - sn * pos[..., 1]
        my = y0 + sn * pos[..., 0] + c * pos[..., 1]
        grid = obs.grid
        ny, nx = grid.clearance.shape
        j = np.clip(((mx - grid.origin[0]) / grid.resolution).astype(np.int64), 0, nx - 1)
        i = np.clip(((my - grid.origin[1]) / grid.resolution).astype(np.int64), 0, ny - 1)
        wall = grid.clearance[i, j] - robot.radius - 0.5 * grid.resolution  # (S, K)
        here = grid.clearance[grid.cell_of(x0, y0)] - robot.radius - 0.5 * grid.resolution
        # pedestrians at constant velocity
        tr = obs.tracks
        if len(tr):
            d0 = np.hypot(tr.positions[:, 0], tr.positions[:, 1])
            near = np.flatnonzero(d0 <= p.neighbor_range)
        else:
            near = np.zeros(0, dtype=np.int64)
        if near.shape[0]:
            pp = tr.positions[near][None, :, :] + t[:, None, None] * tr.velocities[near][None]
            diff = pos[:, :, None, :] - pp[None]  # (S, K, P, 2)
            gap = np.hypot(diff[..., 0], diff[..., 1]).min(axis=2) - robot.radius \
                - p.pedestrian_radius - p.uncertainty_growth * t[None, :]  # (S, K)
            gap_now = float(d0[near].min()) - robot.radius - p.pedestrian_radius
        else:
            gap = np.full((s, k), np.inf)
            gap_now = math.inf
        # a rollout that starts in violation is only judged on getting worse
        ped_lim = min(p.ped_margin, gap_now - 0.02)
        wall_lim = min(p.static_margin, here - 0.02)
        bad = (gap < ped_lim) | (wall < wall_lim)
        first_bad = np.where(bad.any(axis=1), bad.argmax(axis=1), k)  # steps valid
        k_hard = min(k, max(1, int(round(p.hard_horizon / dt))))
        valid = first_bad >= k_hard
        late = (k - first_bad) / k  # share of the horizon after a predicted contact
        # cost of the valid ones
        sub = np.asarray(obs.subgoal, dtype=float)
        end = pos[:, -1]
        dist = np.hypot(sub[0] - end[:, 0], sub[1] - end[:, 1])
        head_err = np.abs((np.arctan2(sub[1] - end[:, 1], sub[0] - end[:, 0]) - th[:, -1]
                           + math.pi) % (2 * math.pi) - math.pi)
        head_err = np.where(dist < 0.3, 0.0, head_err)
        intrude = (np.clip(p.comfort - gap, 0.0, None).sum(axis=1)
                   + np.clip(p.wall_comfort - wall, 0.0, None).sum(axis=1)) * dt
        cost = (p.goal_weight * dist + p.heading_weight * head_err
                + p.proximity_weight * intrude + p.turn_weight * np.abs(wt)
                + p.smooth_weight * np.abs(wt - float(obs.twist[1]))
                + p.late_contact_weight * late)
        if valid.any():
            cost = np.where(valid, cost, np.inf)
            best = int(np.argmin(cost))
            fallback = None
        else:
            # none valid: survive longest, then keep the widest gap, then the usual cost
            widest = np.minimum(gap[:, :k_hard], wall[:, :k_hard]).min(axis=1)
            key = -first_bad * 1000.0 - np.clip(widest, -5.0, 5.0) * 10.0 + cost * 1e-3
            best = int(np.argmin(key))
            fallback = "no collision-free rollout; the longest-surviving one"
        v, w = robot.clip(float(vt[best]), float(wt[best]))
        return Command(v, w, CommandDebug(trajectory=pos[best].copy(),
                                          sample=np.array([v, w]), fallback=fallback,
                                          info={"cost": float(cost[best]),
                                                "valid": float(valid.sum())}))


__all__ = ["ExpertPlanner"]
