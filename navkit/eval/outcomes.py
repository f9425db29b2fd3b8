"""How a leg ends and what a trial leaves: outcomes, leg and trial results.

:func:`leg_outcome` is the one place that decides how a leg ends (the definitions of
:class:`~navkit.eval.config.ProtocolConfig`); a :class:`LegResult` carries the outcome, the
leg's metrics as plain JSON data and its step log; legs that never ran to their end (a worker
died, the run was interrupted) are returned ``aborted`` and not counted in aggregates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navkit.eval.config import ProtocolConfig
from navkit.eval.task import TrialTask
from navkit.scenario import Scenario

OUTCOMES = ("success", "collision", "timeout", "error", "aborted")
#: a robot closing on a pedestrian at most this fast at contact was struck by it [m/s] (5 mm
#: in the last 0.1 s)
STRUCK_CLOSING_MPS = 0.05


@dataclass
class LegResult:
    """One leg: its outcome, its metrics (plain JSON data) and its step log (float32 columns).

    ``outcome`` is one of :data:`OUTCOMES`; ``aborted`` marks a leg that never ran to its end
    because its worker died or the run was interrupted (not counted in aggregates).
    """

    trial: int
    leg: int
    outcome: str
    metrics: dict[str, Any]
    log: dict[str, np.ndarray] = field(default_factory=dict)
    error: str | None = None

    @property
    def success(self) -> bool:
        return self.outcome == "success"


@dataclass
class TrialResult:
    """Every leg of one trial, the trial's wall time [s] and a trial-level error, if any."""

    trial: int
    legs: list[LegResult]
    wall_s: float
    error: str | None = None


def leg_outcome(proto: ProtocolConfig, collided: bool, goal_distance_m: float,
                tolerance_m: float, elapsed_s: float, timeout_s: float) -> str | None:
    """The outcome of a leg after a step, or None while it goes on (the definitions of
    :class:`~navkit.eval.config.ProtocolConfig`): a counted contact ends it as a collision
    (with ``on_collision = "end"``); reaching the goal is a success unless a contact came
    first; the timeout ends it as a timeout, or as a collision after a contact."""
    if collided and proto.on_collision == "end":
        return "collision"
    if goal_distance_m <= tolerance_m:
        return "collision" if collided else "success"
    if elapsed_s >= timeout_s - 1e-9:
        return "collision" if collided else "timeout"
    return None


def contact_geometry(robot_pose: np.ndarray, robot_v: float, ped_position: np.ndarray,
                     ped_velocity: np.ndarray) -> dict[str, float | bool]:
    """Who closed the gap at a pedestrian contact. ``robot_pose`` (x, y, theta) [m, rad],
    ``robot_v`` the robot's forward speed [m/s], the pedestrian's position [m] and velocity
    [m/s], all in the world frame. Returns ``collision_bearing_deg`` (the pedestrian's
    bearing in the robot frame, 0 ahead, +-180 behind), ``collision_robot_closing_mps`` (the
    robot's velocity along the line towards the pedestrian) and
    ``collision_ped_closing_mps`` (the pedestrian's velocity along the line towards the
    robot), and ``collision_struck``: the robot closed at most :data:`STRUCK_CLOSING_MPS`,
    so the pedestrian walked into a robot that stood, turned or drove away. (Comparing the
    two closing speeds would not do: a pedestrian at 1.3 m/s out-closes a robot at 0.5 m/s
    that drives at it head-on.)"""
    x, y, th = (float(v) for v in robot_pose[:3])
    dx, dy = float(ped_position[0]) - x, float(ped_position[1]) - y
    dist = math.hypot(dx, dy)
    ux, uy = (dx / dist, dy / dist) if dist > 1e-9 else (math.cos(th), math.sin(th))
    robot = robot_v * (math.cos(th) * ux + math.sin(th) * uy)
    ped = -(float(ped_velocity[0]) * ux + float(ped_velocity[1]) * uy)
    bearing = math.degrees(math.atan2(dy, dx) - th)
    bearing = (bearing + 180.0) % 360.0 - 180.0
    return {"collision_bearing_deg": bearing, "collision_robot_closing_mps": robot,
            "collision_ped_closing_mps": ped, "collision_struck": robot <= STRUCK_CLOSING_MPS}


def json_number(x: Any) -> Any:
    """``x`` as a plain JSON value: numpy numbers as Python ones, non-finite floats as None."""
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


def aborted_leg(trial: int, leg: int, goals: np.ndarray, error: str) -> LegResult:
    """The result of leg ``leg`` of trial ``trial`` that never ran (goals (G, 2) [m])."""
    g = goals[leg % len(goals)]
    metrics = {"goal_index": leg % len(goals), "goal_x": float(g[0]), "goal_y": float(g[1]),
               "outcome": "aborted", "success": False, "error": error}
    return LegResult(trial, leg, "aborted", metrics, {}, error)


def aborted_legs(task: TrialTask, done: set[int], error: str) -> list[LegResult]:
    """Placeholder results for the legs of ``task`` not in ``done``, marked ``aborted``."""
    goals = np.asarray(Scenario.model_validate_json(task.scenario_json).goals, dtype=float)
    return [aborted_leg(task.trial, k, goals, error) for k in range(task.config.goals)
            if k not in done]


__all__ = ["OUTCOMES", "STRUCK_CLOSING_MPS", "LegResult", "TrialResult", "aborted_leg",
           "aborted_legs", "contact_geometry", "json_number", "leg_outcome"]
