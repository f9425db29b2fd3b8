"""Running configurations into the store, resuming what is missing, and summarising runs.

:func:`prepare` resolves a planner, a world, its parameters and the protocol into an
:class:`~navkit.eval.config.EvalConfig` (checking everything up front, so a typo is reported
before any work starts); :func:`evaluate` runs the trials that the store does not hold yet on
an executor, storing each leg as it arrives; :func:`summarize` turns a stored run into one
row of aggregate metrics.

What is resumable: a *trial* is the unit of work. Finished trials are never recomputed. The
legs of a trial that was interrupted are kept in the store (``navkit runs`` shows them), but
the trial is computed again from its first leg on the next run, because its legs share one
continuous crowd run; the recomputed legs replace the kept ones, and a leg that comes out
differently (only possible with ``--realtime``) is counted in ``mismatched_legs``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navkit.eval.aggregate import aggregate
from navkit.eval.config import PERCEPTION_MODES, EvalConfig, ProtocolConfig, scenario_digest
from navkit.eval.executors import Event
from navkit.eval.outcomes import aborted_legs
from navkit.eval.store import Store, navkit_version
from navkit.eval.task import TrialTask, planner_source, resolve_planner
from navkit.scenario import MAX_PEDS, MAX_SEED

#: Decision rates of planners whose published configuration fixes one, used when neither the
#: command line nor the planner class (a ``control_hz`` attribute) says otherwise: ROS
#: dwa_local_planner ran at 5 Hz in the DRL-VO baseline.
PREFERRED_RATES_HZ = {"dwa": 5.0}


class EvalError(ValueError):
    """A configuration that cannot be run (unknown planner, world, parameter, ...)."""


@dataclass(frozen=True)
class Prepared:
    """A resolved configuration and the world's content (shipped to the workers)."""

    config: EvalConfig
    scenario_json: str
    planner_source: str | None = None


def _split_params(planner: str, assignments: Sequence[str], all_planners: Sequence[str]
                  ) -> list[str]:
    """The ``-P`` assignments that apply to ``planner``: ``key=value`` applies to every
    planner; ``NAME/key=value`` only to planner NAME."""
    out = []
    for a in assignments:
        head, sep, rest = a.partition("=")
        if "/" in head:
            name, _, key = head.rpartition("/")
            if name not in all_planners:
                raise EvalError(f"-P {a}: {name!r} is not one of the planners given "
                                f"({', '.join(all_planners)})")
            if name == planner:
                out.append(f"{key}{sep}{rest}")
        else:
            out.append(a)
    return out


def world_label(world: str, scenario: Any) -> str:
    """How a run names its world: a built-in or generated world by its name; a world from a
    file by the scenario's own ``name``, not the file's path, so that the run id depends on the
    file's content (the configuration also holds its digest) and not on where the file lies.
    A file whose scenario takes a built-in world's name gets its digest's first 8 hex digits
    appended, so that it never reads as the built-in world."""
    from navkit.world import barn, offices
    from navkit.world.catalog import builtin_world_names

    builtin = builtin_world_names()
    if world in builtin or barn.is_barn_name(world) or offices.is_office_name(world):
        return world
    name = scenario.name
    taken = name in builtin or barn.is_barn_name(name) or offices.is_office_name(name)
    return f"{name}@{scenario_digest(scenario)[:8]}" if taken else name


def prepare(planner: str, world: str, peds: int | None = None, perception: str = "mht",
            goals: int | None = None, seed: int = 0, params: Sequence[str] = (),
            protocol: ProtocolConfig | None = None, all_planners: Sequence[str] | None = None
            ) -> Prepared:
    """Resolve and validate one configuration; raises :class:`EvalError` with a clear message
    (and the scenario's own :class:`~navkit.scenario_files.ScenarioError` for a bad world file)."""
    from navkit.planners.base import PlannerNotFoundError, PlannerParamsError, parse_params
    from navkit.world.catalog import load_world

    if perception not in PERCEPTION_MODES:
        raise EvalError(f"unknown perception {perception!r}; choose one of "
                        f"{', '.join(PERCEPTION_MODES)}")
    scenario = load_world(world)
    try:
        cls = resolve_planner(planner)
    except PlannerNotFoundError as exc:
        raise EvalError(str(exc)) from None
    mine = _split_params(planner, params, list(all_planners or [planner]))
    try:
        p = parse_params(cls, mine)
    except PlannerParamsError as exc:
        raise EvalError(str(exc)) from None
    try:
        built = cls(p)
        data = built.data_digest()
        built.close()
    except Exception as exc:  # noqa: BLE001 - a planner that cannot even be built
        raise EvalError(f"planner {planner!r} cannot be constructed: "
                        f"{type(exc).__name__}: {exc}") from None
    protocol = protocol or ProtocolConfig()
    if protocol.control_hz is None:
        rate = getattr(cls, "control_hz", None) or PREFERRED_RATES_HZ.get(cls.name or "")
        if rate:
            protocol = protocol.model_copy(update={"control_hz": float(rate)})
    n_peds = scenario.crowd.size if peds is None else int(peds)
    if not 0 <= n_peds <= MAX_PEDS:
        raise EvalError(f"--peds {n_peds}: crowd sizes must lie in 0..{MAX_PEDS}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise EvalError(f"--seed {seed}: seeds must lie in 0..2^63-1 (they are stored as "
                        "64-bit integers)")
    goals = len(scenario.goals) if goals is None else int(goals)
    if not 1 <= goals <= 10_000:
        raise EvalError(f"--goals {goals}: legs per trial must lie in 1..10000")
    js = scenario.model_dump_json()
    cfg = EvalConfig(planner=planner, planner_params=p.model_dump(mode="json"),
                     planner_data=dict(data), world=world_label(world, scenario),
                     world_digest=scenario_digest(scenario),
                     peds=n_peds, perception=perception, goals=goals, seed=seed,
                     protocol=protocol)
    return Prepared(cfg, js, planner_source(cls))


@dataclass
class EvalReport:
    """What one :func:`evaluate` call did."""

    run_ids: list[str]
    trials_run: int = 0
    trials_skipped: int = 0
    legs_stored: int = 0
    failed_trials: dict[tuple[str, int], str] = field(default_factory=dict)
    mismatched_legs: int = 0
    other_versions: dict[str, str] = field(default_factory=dict)
    wall_s: float = 0.0


def evaluate(store: Store, prepared: Sequence[Prepared], trials: int, executor: Any,
             progress: Callable[[int], None] | None = None, label: str | None = None,
             on_start: Callable[[int], None] | None = None, limits: Any = None) -> EvalReport:
    """Run every missing trial of each configuration and store it (see the module docstring).

    ``limits``: the :class:`~navkit.eval.limits.WallLimits` of the planner calls (None: the
    defaults).

    ``progress(n)`` is called with the number of legs just finished; ``on_start(total)`` once
    with the number of legs to compute. KeyboardInterrupt propagates after every finished
    leg has been stored.
    """
    if trials < 1:
        raise EvalError("--trials must be >= 1")
    report = EvalReport([])
    tasks: list[TrialTask] = []
    for prep in prepared:
        run_id = store.ensure_run(prep.config, trials, label, prep.scenario_json)
        if run_id not in report.run_ids:
            report.run_ids.append(run_id)
        done = store.complete_trials(run_id)
        version = store.run_version(run_id)
        if done and version != navkit_version():
            report.other_versions[run_id] = version
        for t in range(trials):
            if t in done:
                report.trials_skipped += 1
            else:
                tasks.append(TrialTask(prep.config, prep.scenario_json, t,
                                       prep.planner_source, limits))
    # trial-major order: every configuration gets its first trial before any gets a second,
    # so an interrupted sweep still covers every configuration
    order = {rid: i for i, rid in enumerate(report.run_ids)}
    tasks.sort(key=lambda t: (t.trial, order[t.config.run_id]))
    by_key = {t.key: t for t in tasks}
    written: dict[tuple[str, int], set[int]] = {t.key: set() for t in tasks}
    if on_start is not None:
        on_start(sum(t.config.goals for t in tasks))

    def put_leg(key: tuple[str, int], leg: Any) -> None:
        if leg.leg in written[key]:
            return
        if not store.write_leg(key[0], leg):
            report.mismatched_legs += 1
        written[key].add(leg.leg)
        report.legs_stored += 1
        if progress is not None:
            progress(1)

    def handle(ev: Event) -> None:
        key = ev.key
        if ev.kind == "leg" and ev.leg is not None:
            put_leg(key, ev.leg)
        elif ev.kind == "trial" and ev.result is not None:
            for leg in ev.result.legs:
                put_leg(key, leg)
            status = "complete" if ev.result.error is None else "failed"
            store.finish_trial(key[0], key[1], status, ev.result.wall_s, ev.result.error)
            report.trials_run += 1
            if ev.result.error is not None:
                report.failed_trials[key] = ev.result.error
        elif ev.kind == "failed":
            err = ev.error or "failed"
            for leg in aborted_legs(by_key[key], written[key], err):
                put_leg(key, leg)
            store.finish_trial(key[0], key[1], "failed", None, err)
            report.trials_run += 1
            report.failed_trials[key] = err

    if tasks:
        executor.run(tasks, handle)
    return report


def decision_times(store: Store, run_id: str, trials: set[int] | None = None) -> np.ndarray:
    """Every decision time [ms] of a run's complete trials (of those in ``trials``)."""
    parts = [log["decision_ms"] for t, _, log in store.step_logs(run_id)
             if "decision_ms" in log and (trials is None or t in trials)]
    if not parts:
        return np.zeros(0)
    d = np.concatenate(parts).astype(float)
    return d[np.isfinite(d)]


def planner_label(cfg: EvalConfig) -> str:
    """The planner's name with the parameters that differ from its defaults, e.g.
    ``mpc[solver=osqp]`` (just the name when the class cannot be found)."""
    try:
        defaults = resolve_planner(cfg.planner).Params().model_dump(mode="json")
    except Exception:  # noqa: BLE001 - a planner no longer installed: its name will do
        return cfg.planner
    changed = [f"{k}={v}" for k, v in sorted(cfg.planner_params.items())
               if defaults.get(k) != v]
    return f"{cfg.planner}[{','.join(changed)}]" if changed else cfg.planner


def summarize(store: Store, run_id: str, trials: int | None = None) -> dict[str, Any]:
    """One row: the configuration's key fields and the aggregate metrics of its complete
    trials (see :mod:`navkit.eval.aggregate`); with ``trials``, of the first ``trials``
    complete ones only. ``label`` is :func:`planner_label`; ``first_error`` the error of the
    first leg that ended in error (None when none did)."""
    cfg = store.config(run_id)
    done = sorted(store.complete_trials(run_id))
    keep = set(done if trials is None else done[:trials])
    row: dict[str, Any] = {"run_id": run_id, "planner": cfg.planner,
                           "label": planner_label(cfg), "world": cfg.world,
                           "peds": cfg.peds, "perception": cfg.perception, "trials": len(keep)}
    legs = [lg for lg in store.legs(run_id) if lg["trial"] in keep]
    row.update(aggregate(legs, decision_times(store, run_id, keep)))
    row["first_error"] = next((str(lg.get("error")) for lg in legs
                               if lg.get("outcome") == "error"), None)
    return row


__all__ = ["EvalError", "EvalReport", "Prepared", "decision_times", "evaluate",
           "planner_label", "prepare", "summarize"]
