"""Public conformance check for planners (and the synthetic observations it runs them on).

``check_planner(MyPlanner)`` runs a planner class through a few short closed-loop scenes (the
robot integrates the commands; pedestrians walk at constant velocity; the scan is ray cast
with :func:`navkit.geometry.cast_scan`) and raises ``AssertionError`` naming the failed check:

- ``commands``: every command is a finite :class:`~navkit.contract.Command` within the
  robot's velocity limits (and a debug trajectory, if any, is finite with shape (K, 2));
- ``observation``: the observation is not modified (arrays compared with copies);
- ``determinism``: two planners reset with the same seed give the same commands;
- ``reset``: resetting a used planner gives the first sequence again;
- ``survives``: no exception with no tracks and an empty scan (all inf), the goal behind,
  boxed in by walls, and already in contact with a pedestrian and a wall.

:func:`synthetic_observation` (from :mod:`navkit.planners.synthetic`) builds an
:class:`~navkit.contract.Observation` from a pose, static circles / segments and pedestrians in
the map frame.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

import numpy as np

from navkit.contract import JACKAL, TURTLEBOT2, Command, CommandDebug, RobotSpec, Unicycle
from navkit.geometry import box_segments
from navkit.planners.base import Planner, PlannerParams
from navkit.planners.synthetic import static_grid, synthetic_observation

_TOL = 1e-9


@dataclass(frozen=True)
class CheckScene:
    """A short closed-loop scene of the conformance check (map frame)."""

    name: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    segments: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    circles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    pedestrians: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))


def check_scenes() -> list[CheckScene]:
    """The scenes :func:`check_planner` runs."""
    corridor = np.array([[-1.0, 2.5, 9.0, 2.5], [-1.0, -2.5, 9.0, -2.5]])
    return [
        CheckScene("crossing", (0.0, 0.0, 0.0), (6.0, 0.0), segments=corridor,
                   circles=np.array([[4.0, -1.5, 0.3]]),
                   pedestrians=np.array([[3.0, -2.0, 0.0, 0.8], [2.5, 1.5, 0.0, -0.6],
                                         [5.0, 0.3, -0.7, 0.0], [1.5, 0.8, 0.0, 0.0]])),
        CheckScene("empty", (0.0, 0.0, 0.3), (5.0, 2.0)),
        CheckScene("goal-behind", (0.0, 0.0, 0.0), (-4.0, 0.5),
                   pedestrians=np.array([[-2.0, 1.0, 0.5, 0.0]])),
        CheckScene("boxed-in", (0.0, 0.0, 0.5), (4.0, 0.0), segments=box_segments(0, 0, 1.4, 1.4)),
        CheckScene("in-contact", (0.0, 0.0, 0.0), (4.0, 0.0),
                   segments=np.array([[-1.0, -0.32, 3.0, -0.32]]),
                   pedestrians=np.array([[0.55, 0.1, -0.3, 0.0]])),
    ]


def _arrays(obj: Any, prefix: str = "obs") -> dict[str, Any]:
    """Copies of every array and scalar reachable from an observation, by field path."""
    out: dict[str, Any] = {}
    if isinstance(obj, np.ndarray):
        out[prefix] = obj.copy()
    elif isinstance(obj, tuple):
        for i, item in enumerate(obj):
            out.update(_arrays(item, f"{prefix}[{i}]"))
    elif is_dataclass(obj) and not isinstance(obj, type):
        for f in fields(obj):
            out.update(_arrays(getattr(obj, f.name), f"{prefix}.{f.name}"))
    else:
        out[prefix] = obj
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and bool(
            np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    return bool(a == b)


class _Check:
    def __init__(self, cls: type[Planner]) -> None:
        self.label = f"check_planner({cls.__qualname__})"

    def fail(self, check: str, message: str) -> None:
        raise AssertionError(f"{self.label} failed [{check}]: {message}")


def _validate_command(chk: _Check, cmd: Any, robot: RobotSpec, where: str) -> None:
    if not isinstance(cmd, Command):
        chk.fail("commands", f"{where}: act() returned {type(cmd).__name__}, not a Command")
    if not (math.isfinite(cmd.v) and math.isfinite(cmd.w)):
        chk.fail("commands", f"{where}: non-finite command (v={cmd.v}, w={cmd.w})")
    if not (robot.v_min - _TOL <= cmd.v <= robot.v_max + _TOL):
        chk.fail("commands", f"{where}: v={cmd.v} m/s outside [{robot.v_min}, {robot.v_max}] "
                             f"of {robot.name}")
    if abs(cmd.w) > robot.w_max + _TOL:
        chk.fail("commands", f"{where}: |w|={abs(cmd.w)} rad/s above w_max={robot.w_max} "
                             f"of {robot.name}")
    if cmd.debug is not None:
        if not isinstance(cmd.debug, CommandDebug):
            chk.fail("commands", f"{where}: debug is {type(cmd.debug).__name__}, "
                                 "not a CommandDebug")
        traj = cmd.debug.trajectory
        if traj is not None and (np.ndim(traj) != 2 or np.shape(traj)[1] != 2
                                 or not np.all(np.isfinite(traj))):
            chk.fail("commands", f"{where}: debug.trajectory must be finite (K, 2), got "
                                 f"shape {np.shape(traj)}")


def _run_scene(chk: _Check, planner: Planner, scene: CheckScene, robot: RobotSpec, seed: int,
               steps: int, dt: float) -> list[tuple[float, float]]:
    where0 = f"scene {scene.name!r} on {robot.name}"
    try:
        planner.reset(robot, np.array(scene.goal), seed=seed)
    except Exception as exc:
        chk.fail("survives", f"{where0}: reset raised {type(exc).__name__}: {exc}")
    body = Unicycle(robot, scene.start)
    peds = np.array(scene.pedestrians, dtype=float).reshape(-1, 4)
    lo = np.minimum(scene.start[:2], scene.goal) - 3.0
    hi = np.maximum(scene.start[:2], scene.goal) + 3.0
    grid = static_grid(scene.segments, scene.circles, (lo[0], lo[1], hi[0], hi[1]))
    history: list[np.ndarray] = []
    commands: list[tuple[float, float]] = []
    for k in range(steps):
        where = f"{where0}, step {k}"
        obs = synthetic_observation(body.pose, scene.goal, robot=robot, segments=scene.segments,
                                    circles=scene.circles, pedestrians=peds,
                                    twist=body.twist, dt=dt, time=k * dt, step=k, grid=grid,
                                    scan_history=history[-9:])
        before = _arrays(obs)
        try:
            cmd = planner.act(obs)
        except Exception as exc:
            chk.fail("survives", f"{where}: act raised {type(exc).__name__}: {exc}")
        after = _arrays(obs)
        changed = [key for key in before if not _same(before[key], after[key])]
        if changed:
            chk.fail("observation", f"{where}: act() modified {', '.join(changed)}")
        _validate_command(chk, cmd, robot, where)
        commands.append((cmd.v, cmd.w))
        history.append(np.array(obs.scan.ranges))
        body.apply(cmd.v, cmd.w, dt)
        peds[:, :2] += dt * peds[:, 2:]
    return commands


def _run_all(chk: _Check, planner: Planner, robots: Sequence[RobotSpec], seed: int,
             steps: int, dt: float) -> dict[tuple[str, str], list[tuple[float, float]]]:
    return {(robot.name, scene.name): _run_scene(chk, planner, scene, robot, seed, steps, dt)
            for robot in robots for scene in check_scenes()}


def _compare(chk: _Check, check: str, what: str, a: dict, b: dict) -> None:
    for key, seq in a.items():
        other = b[key]
        for k, (c1, c2) in enumerate(zip(seq, other, strict=True)):
            if not np.allclose(c1, c2, rtol=0.0, atol=1e-9):
                chk.fail(check, f"scene {key[1]!r} on {key[0]}, step {k}: {what}: "
                                f"(v, w) = {c1} vs {c2}")


def check_planner(planner_class: type[Planner],
                  params: PlannerParams | Mapping[str, Any] | None = None, *,
                  robots: Sequence[RobotSpec] = (TURTLEBOT2, JACKAL), seed: int = 0,
                  steps: int = 8, dt: float = 0.1) -> None:
    """Run the conformance checks on ``planner_class`` built with ``params``.

    Raises ``AssertionError("check_planner(Cls) failed [check]: ...")`` on the first failure.
    Planners that cut a computation by wall-clock time (a solver time budget) are deterministic
    only while the budget is not hit: give them a generous one here.
    """
    chk = _Check(planner_class)
    if not (isinstance(planner_class, type) and issubclass(planner_class, Planner)):
        raise AssertionError(f"{chk.label} failed [class]: not a navkit Planner subclass")
    first = planner_class(params)
    second = planner_class(params)
    try:
        runs = _run_all(chk, first, robots, seed, steps, dt)
        _compare(chk, "determinism", "two planners reset with the same seed differ", runs,
                 _run_all(chk, second, robots, seed, steps, dt))
        _compare(chk, "reset", "the same planner differs after reset", runs,
                 _run_all(chk, first, robots, seed, steps, dt))
    finally:
        first.close()
        second.close()
