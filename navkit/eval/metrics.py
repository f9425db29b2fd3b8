"""Per-leg metrics, each a pure function of the leg's step log.

A leg's step log holds one row per simulation step, row 0 being the state at the start of the
leg (before the first command): time ``t`` [s], the robot's true pose ``x``, ``y`` [m],
``theta`` [rad], its actual twist ``v`` [m/s], ``w`` [rad/s], the command applied during the
step that ended at this row ``v_cmd``, ``w_cmd`` (NaN in row 0), the smallest body clearance
to any pedestrian ``clear`` [m] and the smallest time to collision ``ttc`` [s].

Definitions (``K`` rows, ``k = 0 .. K-1``, ``dt_k = t_k - t_{k-1}``):

========================  =========================================================  ========
metric                    formula                                                    unit
========================  =========================================================  ========
time_s                    ``t_{K-1} - t_0``                                          s
path_length_m             ``sum_k |p_k - p_{k-1}|``, ``p = (x, y)``                  m
avg_speed_mps             ``path_length_m / time_s``                                 m/s
min_ped_dist_m            ``min_k clear_k``; clearance = centre distance minus the   m
                          robot's and the pedestrian's radius (negative: overlap)
time_intimate_s           ``sum_k dt_k [clear_k < intimate_m]`` (default 0.45 m,     s
                          Hall's intimate distance)
time_personal_s           ``sum_k dt_k [clear_k < personal_m]`` (default 1.2 m)      s
min_ttc_s                 ``min_k ttc_k``: time until the robot's body would touch   s
                          a pedestrian's if both kept their current velocities,
                          capped at ``ttc_horizon_s`` (default 10 s)
path_irregularity_radpm   ``sum_k |wrap(theta_k - theta_{k-1})| / path_length_m``:   rad/m
                          total turning per metre travelled
linear_jerk_mps3          ``mean_k |v_{k+1} - 2 v_k + v_{k-1}| / dt^2``              m/s^3
angular_jerk_radps3       ``mean_k |w_{k+1} - 2 w_k + w_{k-1}| / dt^2``              rad/s^3
decision_ms_mean / _p99   mean / 99th percentile of the planner's wall-clock time    ms
                          per decision (``time.perf_counter`` around ``act``)
========================  =========================================================  ========

The outcome of a leg (success, collision, timeout, error) is decided by the protocol
(:mod:`navkit.eval.protocol`); the aggregate metrics across legs are in
:func:`navkit.eval.aggregate.aggregate`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numba import njit

#: Columns of the per-step log, in storage order (all float32 in the store).
STEP_COLUMNS = ("t", "x", "y", "theta", "v", "w", "v_cmd", "w_cmd", "clear", "ttc",
                "decision_ms")


def body_clearance(robot_xy: np.ndarray, ped_xy: np.ndarray, robot_radius: float,
                   ped_radius: float) -> float:
    """Smallest centre distance minus both radii [m] between the robot and the pedestrians
    (N, 2); ``inf`` without pedestrians."""
    if len(ped_xy) == 0:
        return math.inf
    d = np.hypot(ped_xy[:, 0] - robot_xy[0], ped_xy[:, 1] - robot_xy[1])
    return float(d.min()) - robot_radius - ped_radius


def time_to_collision(robot_xy: np.ndarray, robot_vel: np.ndarray, ped_xy: np.ndarray,
                      ped_vel: np.ndarray, combined_radius: float, horizon: float) -> float:
    """Smallest time [s] until the robot's disc touches a pedestrian's, at constant velocities.

    With relative position ``p = p_ped - p_robot`` and relative velocity
    ``u = v_robot - v_ped``, the first ``t >= 0`` with ``|u t - p| = R`` (``R`` the sum of the
    radii). Already overlapping counts as 0; never touching, or later than ``horizon`` [s],
    gives ``horizon``.
    """
    if len(ped_xy) == 0:
        return float(horizon)
    px = ped_xy[:, 0] - robot_xy[0]
    py = ped_xy[:, 1] - robot_xy[1]
    ux = robot_vel[0] - ped_vel[:, 0]
    uy = robot_vel[1] - ped_vel[:, 1]
    c = px * px + py * py - combined_radius * combined_radius
    if (c <= 0.0).any():
        return 0.0
    b = ux * px + uy * py  # approaching when b > 0
    a = ux * ux + uy * uy
    disc = b * b - a * c
    ok = (b > 0.0) & (disc >= 0.0) & (a > 0.0)
    if not ok.any():
        return float(horizon)
    t = (b[ok] - np.sqrt(disc[ok])) / a[ok]
    return float(min(float(t.min()), horizon))


@njit(cache=True)
def clearance_and_ttc(rx: float, ry: float, rvx: float, rvy: float, peds: np.ndarray,
                      vels: np.ndarray, robot_radius: float, ped_radius: float,
                      horizon: float) -> tuple[float, float]:
    """:func:`body_clearance` and :func:`time_to_collision` in one compiled pass (the
    protocol calls it every step): (smallest clearance [m], smallest time to collision [s])."""
    n = peds.shape[0]
    rr = robot_radius + ped_radius
    best_d = math.inf
    best_t = horizon
    for i in range(n):
        px = peds[i, 0] - rx
        py = peds[i, 1] - ry
        d2 = px * px + py * py
        d = math.sqrt(d2)
        if d < best_d:
            best_d = d
        c = d2 - rr * rr
        if c <= 0.0:
            best_t = 0.0
            continue
        ux = rvx - vels[i, 0]
        uy = rvy - vels[i, 1]
        b = ux * px + uy * py
        a = ux * ux + uy * uy
        if b <= 0.0 or a <= 0.0:
            continue
        disc = b * b - a * c
        if disc < 0.0:
            continue
        t = (b - math.sqrt(disc)) / a
        if t < best_t:
            best_t = t
    return best_d - rr, best_t


def append_step(log: dict[str, list[float]], snap: Any, v_cmd: float, w_cmd: float,
                decision_ms: float, robot_radius: float, ttc_horizon_s: float) -> None:
    """Append one row of :data:`STEP_COLUMNS` to the step ``log`` from a simulation snapshot:
    the command (v_cmd [m/s], w_cmd [rad/s]) applied during the step that ended there (NaN
    in row 0) and the decision time [ms] of a decision taken at its start (NaN otherwise)."""
    pose = snap.robot_pose
    v = float(snap.robot_twist[0])
    th = float(pose[2])
    log["t"].append(snap.time)
    log["x"].append(float(pose[0]))
    log["y"].append(float(pose[1]))
    log["theta"].append(th)
    log["v"].append(v)
    log["w"].append(float(snap.robot_twist[1]))
    log["v_cmd"].append(v_cmd)
    log["w_cmd"].append(w_cmd)
    clear, ttc = clearance_and_ttc(float(pose[0]), float(pose[1]), v * math.cos(th),
                                   v * math.sin(th), snap.ped_positions, snap.ped_velocities,
                                   robot_radius, float(snap.ped_radius), ttc_horizon_s)
    log["clear"].append(clear)
    log["ttc"].append(ttc)
    log["decision_ms"].append(decision_ms)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def leg_metrics(log: Mapping[str, np.ndarray], *, intimate_m: float = 0.45,
                personal_m: float = 1.2) -> dict[str, float | None]:
    """The motion, safety, comfort and compute metrics of one leg (see the module table).

    ``log`` maps :data:`STEP_COLUMNS` to arrays of equal length (at least one row). A metric
    that is undefined for the leg (no pedestrians, no motion, no decision) is ``None``.
    """
    t = np.asarray(log["t"], dtype=float)
    x = np.asarray(log["x"], dtype=float)
    y = np.asarray(log["y"], dtype=float)
    th = np.asarray(log["theta"], dtype=float)
    v = np.asarray(log["v"], dtype=float)
    w = np.asarray(log["w"], dtype=float)
    clear = np.asarray(log["clear"], dtype=float)
    ttc = np.asarray(log["ttc"], dtype=float)
    dec = np.asarray(log["decision_ms"], dtype=float)
    n = t.shape[0]
    out: dict[str, float | None] = {}
    time_s = float(t[-1] - t[0]) if n else 0.0
    length = float(np.hypot(np.diff(x), np.diff(y)).sum()) if n > 1 else 0.0
    out["time_s"] = time_s
    out["path_length_m"] = length
    out["avg_speed_mps"] = length / time_s if time_s > 0 else None

    finite = np.isfinite(clear)
    out["min_ped_dist_m"] = float(clear[finite].min()) if finite.any() else None
    dts = np.diff(t)
    inside = clear[1:]
    out["time_intimate_s"] = float(dts[inside < intimate_m].sum()) if n > 1 else 0.0
    out["time_personal_s"] = float(dts[inside < personal_m].sum()) if n > 1 else 0.0
    out["min_ttc_s"] = _finite_or_none(float(ttc.min())) if n else None

    if n > 1 and length > 1e-6:
        dth = np.diff(th)
        dth = (dth + math.pi) % (2.0 * math.pi) - math.pi
        out["path_irregularity_radpm"] = float(np.abs(dth).sum()) / length
    else:
        out["path_irregularity_radpm"] = None
    if n > 2:
        dt = float(np.median(dts))
        out["linear_jerk_mps3"] = float(np.abs(np.diff(v, 2)).mean()) / (dt * dt)
        out["angular_jerk_radps3"] = float(np.abs(np.diff(w, 2)).mean()) / (dt * dt)
    else:
        out["linear_jerk_mps3"] = None
        out["angular_jerk_radps3"] = None

    d = dec[np.isfinite(dec)]
    out["decisions"] = float(d.size)
    out["decision_ms_mean"] = float(d.mean()) if d.size else None
    out["decision_ms_p99"] = float(np.percentile(d, 99)) if d.size else None
    out["decision_ms_max"] = float(d.max()) if d.size else None
    return out


#: Leg metrics that depend on wall-clock time and so differ between otherwise identical runs.
TIMING_KEYS = frozenset({"decision_ms_mean", "decision_ms_p99", "decision_ms_max",
                         "wall_s"})


def deterministic_part(metrics: Mapping[str, object]) -> dict[str, object]:
    """``metrics`` without the wall-clock entries (what must agree bit for bit between
    executors and reruns)."""
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}


__all__ = ["STEP_COLUMNS", "TIMING_KEYS", "append_step", "body_clearance", "clearance_and_ttc",
           "deterministic_part",
           "leg_metrics", "time_to_collision"]
