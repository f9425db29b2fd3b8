"""Decision-time benchmark of planners in a synthetic crowd resembling DRL-VO's lobby.

``bench_planners()`` times ``Planner.act`` (wall clock, after warm-up), by default with each
planner driving a robot across :class:`SyntheticLobby` (a 20 x 10 m hall with pillars and
tables, 35 tracked pedestrians at N(1.34, 0.26) m/s, 1080-beam lidar over 270 degrees), or on
given observations (a recorded episode). ``bench_paired()`` compares planners on one
recorded sequence with their decisions interleaved, so that a slow spell of a shared machine
hits every planner alike, and reports each one's CPU time as a ratio to the first planner's.
``navkit bench planners`` prints the table (``--paired`` for :func:`bench_paired`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from navkit.contract import TURTLEBOT2, Observation, RobotSpec, Unicycle
from navkit.geometry import box_segments, polygon_segments
from navkit.planners.base import get_planner
from navkit.planners.synthetic import static_grid, synthetic_observation

#: Planners timed by default: every built-in, and MPC with both solvers.
DEFAULT_PLANNERS: tuple[str | tuple[str, Mapping[str, Any]], ...] = (
    "pure-pursuit", "dwa", "vo", "rvo", "orca", "sfm", "mpc", ("mpc", {"solver": "osqp"}), "rpp",
    "mppi", "teb",
)

class SyntheticLobby:
    """A 20 x 10 m hall with pillars and tables, pedestrians walking at N(1.34, 0.26) m/s that
    bounce off the walls and ignore the robot, and a robot that starts at (1.5, 3) heading for
    (18.5, 7). ``observation()`` is what the robot sees; ``step(v, w)`` advances one ``dt`` [s].
    """

    size = (20.0, 10.0)
    start = (1.5, 3.0)
    goal = (18.5, 7.0)

    def __init__(self, n_pedestrians: int = 35, seed: int = 0, robot: RobotSpec = TURTLEBOT2,
                 dt: float = 0.1) -> None:
        rng = np.random.default_rng(seed)
        w, h = self.size
        self.segments = np.vstack([
            polygon_segments(np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=float),
                             closed=True),
            box_segments(5.0, 5.0, 0.5, 0.5), box_segments(10.0, 6.5, 0.5, 0.5),
            box_segments(15.0, 4.0, 0.5, 0.5), box_segments(8.0, 3.0, 1.7, 0.1),
            box_segments(13.0, 7.5, 1.7, 0.1),
        ])
        start = np.array(self.start)
        pos = rng.uniform([0.5, 0.5], [w - 0.5, h - 0.5], size=(n_pedestrians, 2))
        pos[np.hypot(*(pos - start).T) < 1.5] += np.array([3.0, 0.0])
        ang = rng.uniform(-math.pi, math.pi, n_pedestrians)
        speed = np.clip(rng.normal(1.34, 0.26, n_pedestrians), 0.5, 2.0)
        self.pedestrians = np.column_stack([pos, speed * np.cos(ang), speed * np.sin(ang)])
        heading = math.atan2(self.goal[1] - start[1], self.goal[0] - start[0])
        self.robot = Unicycle(robot, (start[0], start[1], heading))
        self.dt = dt
        self.step_count = 0
        self.grid = static_grid(self.segments, np.zeros((0, 3)), (0.0, 0.0, w, h))
        self.history: list[np.ndarray] = []

    def observation(self) -> Observation:
        obs = synthetic_observation(
            self.robot.pose, self.goal, robot=self.robot.spec, segments=self.segments,
            pedestrians=self.pedestrians, twist=self.robot.twist, dt=self.dt,
            time=self.step_count * self.dt, step=self.step_count,
            path=np.array([self.start, self.goal]), grid=self.grid,
            scan_history=self.history[-9:])
        self.history.append(np.array(obs.scan.ranges))
        return obs

    def step(self, v: float, w: float) -> None:
        self.robot.apply(v, w, self.dt)
        peds = self.pedestrians
        peds[:, :2] += self.dt * peds[:, 2:]
        for axis, size in enumerate(self.size):
            hit = (peds[:, axis] < 0.4) | (peds[:, axis] > size - 0.4)
            peds[hit, 2 + axis] *= -1.0
            peds[:, axis] = np.clip(peds[:, axis], 0.4, size - 0.4)
        self.step_count += 1


def lobby_sequence(steps: int = 100, n_pedestrians: int = 35, seed: int = 0,
                   robot: RobotSpec = TURTLEBOT2, dt: float = 0.1) -> list[Observation]:
    """Observations of :class:`SyntheticLobby` with the robot driving straight at 0.4 m/s."""
    lobby = SyntheticLobby(n_pedestrians, seed, robot, dt)
    out = []
    for _ in range(steps):
        out.append(lobby.observation())
        lobby.step(0.4, 0.0)
    return out


def _map_goal(obs: Observation) -> np.ndarray:
    x, y, th = (float(v) for v in obs.pose)
    c, s = math.cos(th), math.sin(th)
    gx, gy = float(obs.goal[0]), float(obs.goal[1])
    return np.array([x + c * gx - s * gy, y + s * gx + c * gy])


def _label(name: str, params: Mapping[str, Any]) -> str:
    if not params:
        return name
    return f"{name}[{','.join(f'{k}={v}' for k, v in params.items())}]"


def _make(spec: str | tuple[str, Mapping[str, Any]]) -> tuple[str, Any]:
    name, params = (spec, {}) if isinstance(spec, str) else (spec[0], dict(spec[1]))
    return _label(name, params), get_planner(name)(params)


def _timed_act(planner: Any, obs: Observation) -> tuple[Any, float, float]:
    """(command, wall ms, this process's CPU ms) of one decision."""
    c0 = time.process_time()
    t0 = time.perf_counter()
    cmd = planner.act(obs)
    return (cmd, 1000.0 * (time.perf_counter() - t0), 1000.0 * (time.process_time() - c0))


def _timing_row(label: str, wall: list[float], cpu: list[float], fallbacks: int
                ) -> dict[str, Any]:
    """One planner's row: wall-clock and CPU statistics of its timed decisions [ms]."""
    t = np.array(wall) if wall else np.full(1, np.nan)
    c = np.array(cpu) if cpu else np.full(1, np.nan)
    return {"planner": label, "decision_ms_median": float(np.median(t)),
            "decision_ms_p99": float(np.percentile(t, 99)),
            "decision_ms_mean": float(np.mean(t)), "cpu_ms_median": float(np.median(c)),
            "cpu_ms_p99": float(np.percentile(c, 99)), "decisions": len(wall),
            "fallbacks": fallbacks}


def bench_paired(planners: Sequence[str | tuple[str, Mapping[str, Any]]], repeats: int = 3,
                 steps: int = 100, n_pedestrians: int = 35, warmup: int = 5,
                 seed: int = 0) -> list[dict[str, Any]]:
    """Decision times of planners side by side, as ratios to the first one (the baseline).

    The first planner drives a :class:`SyntheticLobby` (seeded crowd of ``n_pedestrians``)
    for ``steps`` decisions and the observations are recorded; then, ``repeats`` times, every
    planner is reset and the recording replayed with the planners' decisions interleaved
    (observation 1 to every planner, then observation 2, ...), each planner keeping its own
    warm start. The first ``warmup`` decisions of the first repeat are not timed. Rows: the
    fields of :func:`bench_planners` plus ``cpu_ratio_median`` and ``cpu_ratio_mean`` (CPU
    time over the baseline's), and ``max_dv`` [m/s] and ``max_dw`` [rad/s], the largest
    difference of the commands from the baseline's on the same observation.
    """
    if not planners:
        raise ValueError("bench_paired needs at least one planner (the first is the baseline)")
    made = [_make(spec) for spec in planners]
    lobby = SyntheticLobby(n_pedestrians, seed)
    obs = lobby.observation()
    base = made[0][1]
    base.reset(obs.robot, _map_goal(obs), seed=seed)
    recorded = []
    for _ in range(steps):
        recorded.append(obs)
        cmd = base.act(obs)
        lobby.step(cmd.v, cmd.w)
        obs = lobby.observation()
    k = len(made)
    wall: list[list[float]] = [[] for _ in made]
    cpu: list[list[float]] = [[] for _ in made]
    commands: list[list[tuple[float, float]]] = [[] for _ in made]
    fallbacks = [0] * k
    try:
        for r in range(repeats):
            for _, planner in made:
                planner.reset(recorded[0].robot, _map_goal(recorded[0]), seed=seed)
            for i, o in enumerate(recorded):
                for j, (_, planner) in enumerate(made):
                    cmd, w_ms, c_ms = _timed_act(planner, o)
                    if r > 0 or i >= warmup:
                        wall[j].append(w_ms)
                        cpu[j].append(c_ms)
                        commands[j].append((cmd.v, cmd.w))
                        fallbacks[j] += int(cmd.debug is not None
                                            and cmd.debug.fallback is not None)
    finally:
        for _, planner in made:
            planner.close()
    c0 = np.array(cpu[0])
    u0 = np.array(commands[0])
    rows = []
    for j, (label, _) in enumerate(made):
        c, u = np.array(cpu[j]), np.array(commands[j])
        rows.append(_timing_row(label, wall[j], cpu[j], fallbacks[j]) | {
            "cpu_ratio_median": float(np.median(c) / np.median(c0)),
            "cpu_ratio_mean": float(np.mean(c) / np.mean(c0)),
            "max_dv": float(np.abs(u[:, 0] - u0[:, 0]).max()),
            "max_dw": float(np.abs(u[:, 1] - u0[:, 1]).max())})
    return rows


def bench_planners(planners: Sequence[str | tuple[str, Mapping[str, Any]]] = DEFAULT_PLANNERS,
                   observations: Sequence[Observation] | None = None, repeats: int = 3,
                   steps: int = 100, n_pedestrians: int = 35, warmup: int = 5,
                   seed: int = 0) -> list[dict[str, Any]]:
    """Median and 99th percentile of the decision time of each planner [ms].

    ``planners``: names (or ``module:Class``), or (name, params) pairs. With ``observations``
    (a sequence one control period apart, e.g. a recorded episode) each planner replays them
    open loop; without, each planner drives the robot of a :class:`SyntheticLobby` (seeded
    crowd of ``n_pedestrians``) for ``steps`` decisions, closed loop, so that warm starts see
    the consequences of their own commands. Each of the ``repeats`` resets the planner; the
    first ``warmup`` decisions of the first repeat (JIT compilation, solver set-up) are not
    timed. Returns one dict per planner: ``planner`` (name with params),
    ``decision_ms_median``, ``decision_ms_p99``, ``decision_ms_mean`` (wall clock),
    ``cpu_ms_median``, ``cpu_ms_p99`` (this process's CPU time: far above the wall clock's
    share on a loaded machine), ``decisions`` (timed count) and ``fallbacks`` (commands with
    ``debug.fallback`` set).
    """
    results = []
    for spec in planners:
        label, planner = _make(spec)
        times: list[float] = []
        cpu: list[float] = []
        fallbacks = 0
        try:
            for r in range(repeats):
                lobby = None if observations is not None else SyntheticLobby(
                    n_pedestrians, seed)
                first = observations[0] if observations is not None else lobby.observation()
                planner.reset(first.robot, _map_goal(first), seed=seed)
                obs: Observation | None = first
                i = 0
                while obs is not None:
                    cmd, elapsed, used = _timed_act(planner, obs)
                    if r > 0 or i >= warmup:
                        times.append(elapsed)
                        cpu.append(used)
                        fallbacks += int(cmd.debug is not None and cmd.debug.fallback is not None)
                    i += 1
                    if lobby is None:
                        obs = observations[i] if i < len(observations) else None
                    elif i < steps:
                        lobby.step(cmd.v, cmd.w)
                        obs = lobby.observation()
                    else:
                        obs = None
        finally:
            planner.close()
        results.append(_timing_row(label, times, cpu, fallbacks))
    return results
