"""The evaluation protocol: trials of consecutive goal legs in one continuous crowd run.

Xie & Dames (DRL-VO, T-RO 2023) evaluate each configuration with 4 trials; in a trial the
robot visits the world's fixed sequence of 25 goals one after the other while the crowd keeps
walking. navkit does the same: a *trial* is one simulation (one crowd run) and each goal is a
*leg*. The definitions of success, collision, timeout and of the restart after a failed leg
are those of :class:`~navkit.eval.config.ProtocolConfig`.

Paired design: trial ``i`` of base seed ``s`` simulates with ``SeedSequence(s, spawn_key=(i,))``
whatever the planner, so every planner meets the same crowd start and the same pedestrian,
sensor and detector randomness (each drawn from its own named stream, so a planner's own
randomness never shifts them). Leg ``k`` resets the planner with a seed drawn from that
trial's stream ``planner/leg-k``.

Each step of a leg: perception (camera detector + tracker, or ground truth) at
``perception_hz``; at the decision rate the observation is built in the robot frame
(:mod:`navkit.sim.observe`) and the planner's ``act`` is timed; the command is clipped to the
robot's limits and the world advances one step; the step's state is logged for the metrics
(:mod:`navkit.eval.metrics`). A planner that raises or returns a non-finite command fails the
leg with the error recorded, and the trial goes on with the next leg.

Unknown maps (``navigation.map: unknown`` in the scenario, as in the BARN Challenge): the
robot starts each trial with an empty :class:`~navkit.world.mapping.ScanMapper`, every scan is
integrated into it at its odometry pose, the global path is planned on it (unseen cells
free) and replanned when :meth:`~navkit.world.mapping.ScanMapper.should_replan` says so, and
the observation's ``grid`` is that map. The leg's timeout is still computed from the path on
the true static map (the protocol's definition, not the robot's knowledge).

Nothing here depends on wall-clock time unless ``realtime`` is on, so a trial gives the same
numbers in any process, on any executor.

This module holds the running trial (:class:`Trial`: its setup, restarts and the one leg loop,
:meth:`Trial.leg_steps`) and :func:`run_trial`; what a trial starts from (task, seeds, planner
class) is :mod:`navkit.eval.task`, its perception :mod:`navkit.eval.perception`, how a leg
ends and the results :mod:`navkit.eval.outcomes`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import numbers
import time
import traceback
from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any

import numpy as np

from navkit.contract import Observation, Tracks
from navkit.eval import interrupts, limits
from navkit.eval.metrics import STEP_COLUMNS, append_step, leg_metrics
from navkit.eval.outcomes import (
    LegResult,
    TrialResult,
    aborted_leg,
    aborted_legs,
    contact_geometry,
    json_number,
    leg_outcome,
)
from navkit.eval.perception import Perception, score_tracking
from navkit.eval.task import TrialTask, leg_seed, resolve_planner, trial_seed
from navkit.geometry import path_length
from navkit.scenario import Scenario
from navkit.sim.observe import ScanHistory, build_observation, tracks_in_robot_frame
from navkit.world.pure_pursuit import PurePursuit

# --------------------------------------------------------------------------- the loop


@dataclass
class StepView:
    """What an observer (the renderer) sees after each step of a leg."""

    leg: int
    goal: np.ndarray
    snap: Any
    tracks_odom: Tracks
    path: np.ndarray
    subgoal: np.ndarray
    command: Any
    outcome: str | None


#: receives, before each decision, the Observation that ground-truth perception would have
#: given (true pedestrians as tracks); for teachers with privileged pedestrians in training
TruthSink = Callable[[Observation], None]
Observer = Callable[[StepView], None]


def _every(rate_hz: float | None, dt: float) -> int:
    if rate_hz is None:
        return 1
    return max(1, int(round(1.0 / (rate_hz * dt))))


def pedestrian_contact(snap: Any, ped_id: int) -> dict[str, Any]:
    """:func:`~navkit.eval.outcomes.contact_geometry` of the contact with pedestrian
    ``ped_id`` in snapshot ``snap`` (empty if that pedestrian has left the snapshot)."""
    rows = np.nonzero(snap.ped_ids == ped_id)[0]
    if len(rows) == 0:
        return {}
    i = int(rows[0])
    return contact_geometry(snap.robot_pose, float(snap.robot_twist[0]), snap.ped_positions[i],
                            snap.ped_velocities[i])


def _error_text(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" (at {tb[-1].filename}:{tb[-1].lineno})" if tb else ""
    msg = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {msg[0] if msg else ''}{where}"


@dataclass(frozen=True)
class Decision:
    """What a leg's driver sends back for an Observation: the planner's ``command``
    (anything; checked by the leg), its decision time [s], or the ``error`` it raised."""

    command: Any = None
    seconds: float = 0.0
    error: str | None = None


class Trial:
    """The state of one running trial (one simulation; its legs one after the other)."""

    def __init__(self, task: TrialTask, observer: Observer | None = None):
        from navkit.sim.engine import Simulation

        self.task = task
        cfg = task.config
        self.cfg = cfg
        self.proto = cfg.protocol
        self.scenario = Scenario.model_validate_json(task.scenario_json)
        self.seq = trial_seed(cfg.seed, task.trial)
        self.sim = Simulation(self.scenario, peds=cfg.peds, seed=self.seq)
        self.spec = self.sim.robot_spec
        self.dt = self.sim.dt
        self.grid = self.sim.grid
        self.grid.clearance.setflags(write=False)
        self.goals = np.asarray(self.scenario.goals, dtype=float)
        self.tolerance = (self.proto.goal_tolerance if self.proto.goal_tolerance is not None
                          else self.scenario.goal_tolerance)
        self.ctrl_every = _every(self.proto.control_hz, self.dt)
        self.perc_every = _every(self.proto.perception_hz, self.dt)
        # tracking quality is scored at up to 2 Hz (on every 5th frame at 10 Hz)
        self.track_every = self.perc_every * max(1, int(round(
            self.proto.perception_hz / min(self.proto.perception_hz, 2.0))))
        lidar = self.sim.lidar.config
        self.range_min, self.range_max = lidar.range_min, lidar.range_max
        self.counted = frozenset(self.proto.collision_kinds)
        self.observer = observer
        self.history = ScanHistory()
        self.snap = self.sim.reset()
        self.perception = Perception(cfg.perception, self.sim.static_map,
                                     self.sim.rng("detector"))
        self.history.restart(self.snap.scan)
        self.perception.update(self.snap)
        self.truth: Perception | None = None
        """ground-truth perception for :meth:`truth_observation` (built at its first use)"""
        self.ped_radius = self.snap.ped_radius
        self.inflation = self.spec.radius + self.proto.path_margin_m
        self.mapper = None
        if self.scenario.navigation.map == "unknown":
            from navkit.world.mapping import ScanMapper, beam_angles

            self.mapper = ScanMapper.for_scenario(self.scenario)
            self.beam_angles = beam_angles(self.snap.scan_angle_min,
                                           self.snap.scan_angle_increment,
                                           len(self.snap.scan))
            self.map_scan(self.snap)

    # -- helpers ---------------------------------------------------------------------------

    def map_scan(self, snap) -> None:
        """Integrate the snapshot's scan into the unknown-map mapper (if there is one)."""
        if self.mapper is not None:
            self.mapper.update(snap.odom_pose, snap.scan, self.beam_angles, self.range_max)

    @property
    def robot_grid(self):
        """The map the robot navigates by: the static map, or the one built from scans."""
        return self.grid if self.mapper is None else self.mapper.grid

    def plan(self, start_xy: np.ndarray, goal: np.ndarray, time_s: float | None = None,
             known: bool = False) -> tuple[np.ndarray, bool]:
        """A global path (K, 2) from ``start_xy`` to ``goal`` and whether the planner found
        one (else the straight segment). On the robot's map, or with ``known`` on the true
        static map (for the timeout)."""
        s = (float(start_xy[0]), float(start_xy[1]))
        g = (float(goal[0]), float(goal[1]))
        if self.mapper is None or known:
            path = self.grid.plan(s, g, self.inflation)
        else:
            path = self.mapper.plan(s, g, self.inflation, time=time_s)
        if path is None or len(path) < 2:
            return np.array([start_xy[:2], goal], dtype=float), False
        return path, True

    def restart_pose(self, goal: np.ndarray, heading: float) -> np.ndarray:
        """A clear pose at (or near) ``goal``: see ProtocolConfig.

        Candidates: the goal, then rings of 16 points 0.25 m apart up to
        ``max_restart_search_m``. A candidate is clear when the robot's disc keeps 0.1 m from
        the static map and 0.1 m from every pedestrian's disc for ``restart_horizon_s`` with
        the pedestrians walking on at their current velocities. Failing that, the first
        candidate clear right now; failing that, the goal itself.
        """
        snap = self.snap
        peds = snap.ped_positions
        vel = snap.ped_velocities
        need_ped = self.spec.radius + self.ped_radius + 0.1
        need_static = self.spec.radius + 0.1
        horizon = self.proto.restart_horizon_s
        x0, y0, x1, y1 = self.sim.static_map.bounds
        candidates = [(float(goal[0]), float(goal[1]))]
        r = 0.25
        while r <= self.proto.max_restart_search_m + 1e-9:
            for k in range(16):
                a = 2.0 * math.pi * k / 16
                candidates.append((goal[0] + r * math.cos(a), goal[1] + r * math.sin(a)))
            r += 0.25
        speed2 = (vel * vel).sum(axis=1) if len(peds) else np.zeros(0)
        now_clear = None
        for cx, cy in candidates:
            if not (x0 < cx < x1 and y0 < cy < y1):
                continue
            i, j = self.grid.cell_of(cx, cy)
            if self.grid.clearance[i, j] < need_static:
                continue
            if len(peds) == 0:
                return np.array([cx, cy, heading])
            dx = peds[:, 0] - cx
            dy = peds[:, 1] - cy
            if np.hypot(dx, dy).min() < need_ped:
                continue
            if now_clear is None:
                now_clear = (cx, cy)
            # closest approach of each pedestrian within the horizon
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(speed2 > 1e-12, -(dx * vel[:, 0] + dy * vel[:, 1]) / speed2, 0.0)
            t = np.clip(t, 0.0, horizon)
            closest = np.hypot(dx + vel[:, 0] * t, dy + vel[:, 1] * t)
            if closest.min() >= need_ped:
                return np.array([cx, cy, heading])
        if now_clear is not None:
            return np.array([now_clear[0], now_clear[1], heading])
        return np.array([float(goal[0]), float(goal[1]), heading])

    def restart(self, leg: int) -> None:
        goal = self.goals[leg % len(self.goals)]
        nxt = self.goals[(leg + 1) % len(self.goals)]
        heading = math.atan2(nxt[1] - goal[1], nxt[0] - goal[0])
        if np.allclose(nxt, goal):
            heading = float(self.snap.robot_pose[2])
        pose = self.restart_pose(goal, heading)
        self.sim.place_robot(tuple(float(v) for v in pose))
        self.snap = self.sim.step(0.0, 0.0)
        self.history.restart(self.snap.scan)
        self.map_scan(self.snap)
        self.perception.reset()
        self.perception.update(self.snap)

    def fork(self) -> Trial:
        """An independent copy of the running trial: its simulation, perception, scan
        history and random streams, so that under the same commands it repeats this trial's
        future exactly (common random numbers); it shares only the parts that never change
        (the task, the scenario, the static map and its grid) and has no observer. A new
        :meth:`leg_steps` on it drives on from the current state; the lookahead labels of
        :mod:`navkit.learning.lookahead` branch the trial this way."""
        sim = self.sim
        shared = (self.task, self.scenario, self.grid, self.observer, sim.static_map,
                  sim.static_index, sim.scenario, sim.grid)
        clone = copy.deepcopy(self, {id(o): o for o in shared})
        clone.observer = None
        return clone

    def truth_observation(self, obs: Observation) -> Observation:
        """``obs`` with the true pedestrians of the current snapshot as its tracks (what
        ground-truth perception gives, fresh at this decision; robot frame by odometry). For
        teachers in training only: a planner under evaluation never sees it."""
        if self.truth is None:
            self.truth = Perception("ground-truth", self.sim.static_map,
                                    np.random.default_rng(0))
        tracks = self.truth.update(self.snap)
        return dataclasses.replace(obs, tracks=tracks_in_robot_frame(tracks, obs.pose))

    # -- one leg ---------------------------------------------------------------------------

    def run_leg(self, planner: Any, leg: int, restarted: bool,
                truth_to: TruthSink | None = None) -> LegResult:
        """Drive leg ``leg`` with ``planner`` (reset at the leg's start, asked at every
        decision of :meth:`leg_steps`, its errors failing the leg); ``truth_to``, when given,
        receives :meth:`truth_observation` before each decision."""
        goal = self.goals[leg % len(self.goals)]
        reset_error = None
        try:
            limits.reset(planner, self.spec, goal.copy(), seed=leg_seed(self.seq, leg))
        except Exception as exc:  # noqa: BLE001 - a planner's failure is the leg's outcome
            reset_error = f"planner reset failed: {_error_text(exc)}"
        steps = self.leg_steps(leg, restarted, reset_error)
        try:
            obs = next(steps)
            while True:
                if truth_to is not None:
                    truth_to(self.truth_observation(obs))
                tic = time.perf_counter()
                try:
                    cmd = limits.act(planner, obs)
                    decision = Decision(cmd, time.perf_counter() - tic)
                except Exception as exc:  # noqa: BLE001
                    decision = Decision(error=f"planner raised {_error_text(exc)}")
                obs = steps.send(decision)
        except StopIteration as stop:
            return stop.value

    def leg_steps(self, leg: int, restarted: bool, reset_error: str | None = None
                  ) -> Generator[Observation, Decision, LegResult]:
        """Leg ``leg`` as a generator: it yields the Observation of each decision, takes the
        :class:`Decision` sent back, and returns the leg's :class:`LegResult` (the value of
        its ``StopIteration``). The one leg loop of the evaluation, the training trials and
        the gymnasium environment (:mod:`navkit.learning.env`)."""
        proto = self.proto
        goal_index = leg % len(self.goals)
        goal = self.goals[goal_index]
        snap = self.snap
        odom = snap.odom_pose
        start = snap.robot_pose.copy()
        path, planned = self.plan(odom[:2], goal, snap.time)
        global_len = path_length(path if self.mapper is None
                                 else self.plan(odom[:2], goal, known=True)[0])
        timeout_s = proto.timeout_min_s + proto.timeout_factor * global_len / self.spec.v_max
        pursuit = PurePursuit(path, proto.lookahead_m)
        log: dict[str, list[float]] = {c: [] for c in STEP_COLUMNS}
        append_step(log, snap, math.nan, math.nan, math.nan, self.spec.radius,
                    proto.ttc_horizon_s)
        t0 = snap.time
        meta: dict[str, Any] = {
            "goal_index": goal_index, "goal_x": float(goal[0]), "goal_y": float(goal[1]),
            "start_x": float(start[0]), "start_y": float(start[1]),
            "start_theta": float(start[2]), "restarted": restarted,
            "global_path_m": global_len, "straight_m": float(np.hypot(*(goal - start[:2]))),
            "path_found": planned, "timeout_limit_s": timeout_s,
            "robot_v_min": self.spec.v_min, "robot_v_max": self.spec.v_max,
            "robot_w_max": self.spec.w_max, "robot_radius": self.spec.radius,
            "goal_tolerance": self.tolerance,
        }
        tracking = None
        if not self.perception.truth:
            from navkit.tracking.metrics import TrackingMetrics

            tracking = TrackingMetrics(match_threshold=proto.track_match_m)
        outcome: str | None = None
        error: str | None = None
        collided = False
        n_ped = n_static = 0
        first_kind: str | None = None
        collision_time: float | None = None
        geometry: dict[str, Any] = {}
        replans = 0
        fallbacks = 0
        v_apply, w_apply = 0.0, 0.0
        pending: tuple[float, float, int] | None = None
        next_decision = 0
        subgoal = path[-1]
        cmd = None
        k = 0
        if reset_error is not None:
            outcome, error = "error", reset_error
        while outcome is None:
            snap = self.snap
            odom = snap.odom_pose
            dec_ms = math.nan
            if pending is not None and k >= pending[2]:
                v_apply, w_apply = pending[0], pending[1]
                pending = None
            if k >= next_decision and pending is None:
                ox, oy = float(odom[0]), float(odom[1])
                off_path = np.hypot(path[:, 0] - ox, path[:, 1] - oy).min() \
                    > proto.replan_distance_m
                if off_path or (self.mapper is not None and self.mapper.should_replan(
                        snap.time, path, odom[:2], self.inflation)):
                    new_path, ok = self.plan(odom[:2], goal, snap.time)
                    if ok:
                        path = new_path
                        pursuit = PurePursuit(path, proto.lookahead_m)
                        replans += 1
                subgoal = pursuit.subgoal(ox, oy)
                obs = build_observation(
                    time=snap.time, step=snap.step, dt=self.dt * self.ctrl_every,
                    robot=self.spec, twist=snap.robot_twist, odom_pose=odom,
                    history=self.history, angle_min=snap.scan_angle_min,
                    angle_increment=snap.scan_angle_increment, range_min=self.range_min,
                    range_max=self.range_max, tracks_odom=self.perception.tracks_at(snap.time),
                    path=path, subgoal=subgoal, goal=goal, grid=self.robot_grid)
                decision = yield obs
                if decision.error is not None:
                    outcome, error = "error", decision.error
                    break
                cmd = decision.command
                dec_s = decision.seconds
                dec_ms = dec_s * 1e3
                v_new = getattr(cmd, "v", None)
                w_new = getattr(cmd, "w", None)
                if not (isinstance(v_new, numbers.Real) and isinstance(w_new, numbers.Real)):
                    outcome, error = "error", (f"planner returned {type(cmd).__name__}, "
                                               "not a Command(v, w)")
                    break
                if not (math.isfinite(v_new) and math.isfinite(w_new)):
                    outcome, error = "error", (f"planner returned a non-finite command "
                                               f"(v={v_new}, w={w_new})")
                    break
                debug = getattr(cmd, "debug", None)
                if debug is not None and getattr(debug, "fallback", None):
                    fallbacks += 1
                v_new, w_new = self.spec.clip(float(v_new), float(w_new))
                lag = int(dec_s / self.dt + 0.5) if proto.realtime else 0
                if lag == 0:
                    v_apply, w_apply = v_new, w_new
                else:
                    pending = (v_new, w_new, k + lag)
                next_decision = k + max(self.ctrl_every, lag)
            snap = self.sim.step(v_apply, w_apply)
            self.snap = snap
            k += 1
            self.history.push(snap.scan)
            self.map_scan(snap)
            if snap.step % self.perc_every == 0:
                tracks = self.perception.update(snap)
                if tracking is not None and snap.step % self.track_every == 0:
                    score_tracking(tracking, snap, tracks, proto.track_eval_range_m)
            append_step(log, snap, v_apply, w_apply, dec_ms, self.spec.radius,
                        proto.ttc_horizon_s)
            for ev in snap.collisions:
                if ev.kind in self.counted:
                    if ev.kind == "pedestrian":
                        n_ped += 1
                    else:
                        n_static += 1
                    if not collided:
                        collided = True
                        first_kind = ev.kind
                        collision_time = snap.time - t0
                        if ev.kind == "pedestrian":
                            geometry = pedestrian_contact(snap, ev.other)
            outcome = leg_outcome(proto, collided, math.hypot(snap.robot_pose[0] - goal[0],
                                                              snap.robot_pose[1] - goal[1]),
                                  self.tolerance, snap.time - t0, timeout_s)
            if self.observer is not None:
                self.observer(StepView(leg, goal, snap, self.perception.tracks_at(snap.time),
                                       path, subgoal, cmd, outcome))
        arrays = {c: np.asarray(v, dtype=np.float32) for c, v in log.items()}
        metrics: dict[str, Any] = dict(meta)
        metrics.update(leg_metrics({c: np.asarray(v, dtype=float) for c, v in log.items()},
                                   intimate_m=proto.intimate_m, personal_m=proto.personal_m))
        metrics.update({
            "outcome": outcome, "success": outcome == "success",
            "collision": collided, "collision_kind": first_kind,
            "collision_time_s": collision_time, "collisions_pedestrian": n_ped,
            "collisions_static": n_static, "timeout": outcome == "timeout",
            "error": error, "replans": replans, "fallbacks": fallbacks,
            "steps": k, "end_x": float(self.snap.robot_pose[0]),
            "end_y": float(self.snap.robot_pose[1]),
        })
        metrics.update(geometry)
        if tracking is not None:
            s = tracking.summary()
            metrics.update({
                "track_mota": s["mota"], "track_motp_m": s["motp"],
                "track_id_switches": s["id_switches"], "track_ospa_m": s["ospa"],
                "track_velocity_rmse_mps": s["velocity_rmse"], "track_gt_count": s["gt_count"],
            })
        metrics = {key: json_number(v) for key, v in metrics.items()}
        return LegResult(self.task.trial, leg, str(outcome), metrics, arrays, error)

def run_trial(task: TrialTask, on_leg: Callable[[LegResult], None] | None = None,
              observer: Observer | None = None, stop_after_leg: int | None = None,
              planner: Any = None, truth_to: TruthSink | None = None,
              trial_to: Callable[[Trial], None] | None = None) -> TrialResult:
    """Run one trial; ``on_leg`` is called with each leg as soon as it ends.

    ``planner``: an already constructed planner to drive the trial instead of one built from
    the configuration (the training stages drive protocol trials with a recording planner);
    it is not closed at the end. ``truth_to``: called before each decision with the
    Observation under ground-truth perception (:meth:`Trial.truth_observation`), for a
    training teacher with privileged pedestrians. ``trial_to``: called once with the running
    :class:`Trial` before its first leg, for a training labeller that forks it
    (:meth:`Trial.fork`); a planner under evaluation never sees it.

    Planner errors fail single legs. An error of the simulation itself (a bug, not the
    planner's doing) ends the trial: its remaining legs are returned ``aborted`` and the
    trial's ``error`` is set, so that a resume computes the trial again.
    """
    tic = time.perf_counter()
    cfg = task.config
    limits.begin_trial(task.limits)
    legs: list[LegResult] = []
    given = planner is not None
    try:
        trial = Trial(task, observer)
        if trial_to is not None:
            trial_to(trial)
        construct_error = None
        if not given:
            cls = resolve_planner(cfg.planner, task.planner_source)
            try:
                planner = cls(cfg.planner_params)
            except Exception as exc:  # noqa: BLE001
                construct_error = f"planner could not be constructed: {_error_text(exc)}"
        restarted = False
        last = cfg.goals - 1 if stop_after_leg is None else min(stop_after_leg, cfg.goals - 1)
        for leg in range(last + 1):
            if construct_error is not None:
                res = aborted_leg(task.trial, leg, trial.goals, construct_error)
                res.outcome = "error"
                res.metrics["outcome"] = "error"
            else:
                res = trial.run_leg(planner, leg, restarted, truth_to)
            legs.append(res)
            if on_leg is not None:
                on_leg(res)
            restarted = res.outcome != "success"
            if restarted and leg < last and construct_error is None:
                trial.restart(leg)
    except (Exception, limits.PlannerExited) as exc:  # noqa: BLE001 - reported, the run goes on
        interrupts.reraise(exc)  # an interrupt that came back as another error
        err = f"trial failed: {_error_text(exc)}"
        rest = aborted_legs(task, {r.leg for r in legs}, err)
        for r in rest:
            if on_leg is not None:
                on_leg(r)
        return TrialResult(task.trial, legs + rest, time.perf_counter() - tic, err)
    finally:
        if planner is not None and not given:
            try:
                planner.close()
            except Exception:  # noqa: BLE001
                pass
    return TrialResult(task.trial, legs, time.perf_counter() - tic, None)


__all__ = ["Decision", "Observer", "StepView", "Trial", "TruthSink", "run_trial"]
