"""Evaluation commands: ``eval``, ``bench eval`` and ``reproduce``; :func:`register` adds
them with the commands that read the stored runs (:mod:`navkit.cli.report_cmds`,
:mod:`navkit.cli.plot_cmds`). Every command reads or writes the results store (``--store``,
``NAVKIT_STORE``, default ``./navkit-runs/``)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import typer

from navkit.cli.common import choose, fail, plural, print_rows, print_text, world_name
from navkit.cli.plot_cmds import plot_app, plot_histograms, plot_trajectories, render_cmd
from navkit.cli.report_cmds import compare_cmd, report_cmd, runs_cmd
from navkit.cli.results import (
    PERCEPTIONS,
    STORE_HELP,
    barn_text,
    check_format,
    guard,
    note,
    open_store,
    planner_specs,
    protocol_config,
    run_configs,
    split_planner_entry,
)
from navkit.eval.limits import DEFAULT_DECISION_S, DEFAULT_LEG_S

EVAL_FORMATS = ("table", "json", "csv", "md", "latex")


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_cmd)
    app.command("runs")(runs_cmd)
    app.command("report")(report_cmd)
    app.command("compare")(compare_cmd)
    app.command("render")(render_cmd)
    app.command("reproduce")(reproduce_cmd)
    plot_app.command("histograms")(plot_histograms)
    plot_app.command("trajectories")(plot_trajectories)
    app.add_typer(plot_app, name="plot")
    from navkit.cli.sim_cmds import bench_app

    bench_app.command("eval")(bench_eval)


# --------------------------------------------------------------------------- eval


def _parse_peds(peds: str | None) -> list[int | None]:
    if peds is None:
        return [None]
    out: list[int | None] = []
    for part in peds.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            n = int(part)
        except ValueError:
            fail([f"--peds {peds!r}: expected comma-separated whole numbers, like 5,15,25"])
        if n < 0:
            fail([f"--peds: crowd sizes must be >= 0, got {n}"])
        out.append(n)
    if not out:
        fail(["--peds: give at least one crowd size"])
    return out


def _fmt_rate(r: dict[str, Any], name: str) -> str:
    v = r.get(f"{name}_rate")
    if v is None:
        return "-"
    lo, hi = r.get(f"{name}_ci_low"), r.get(f"{name}_ci_high")
    return f"{v:.2f} [{lo:.2f},{hi:.2f}]" if lo is not None else f"{v:.2f}"


def _fmt(v: Any, nd: int = 2) -> str:
    return "-" if v is None else f"{float(v):.{nd}f}"


def _table_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{
        "planner": r.get("label") or r["planner"], "world": r["world"], "peds": r["peds"],
        "perception": r["perception"], "trials": r["trials"], "legs": r["legs"],
        "success": _fmt_rate(r, "success"), "collision": _fmt(r.get("collision_rate")),
        "static": _fmt(r.get("collision_static_rate")),
        "struck": _fmt(r.get("collision_struck_rate")),
        "timeout": _fmt(r.get("timeout_rate")), "errors": r.get("errors", 0),
        "time_s": _fmt(r.get("avg_time_s")),
        "length_m": _fmt(r.get("avg_length_m")), "speed_mps": _fmt(r.get("avg_speed_mps")),
        "min_dist_m": _fmt(r.get("min_ped_dist_m")),
        "decision_ms": _fmt(r.get("decision_ms_mean")), "run": r["run_id"],
    } for r in rows]


def _print_results(rows: list[dict[str, Any]], fmt: str) -> None:
    from navkit.report.tables import render_table

    if fmt == "json":
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
    elif fmt == "csv":
        print_rows(rows, "csv")
    elif fmt in ("md", "latex"):
        typer.echo(render_table(rows, fmt), nl=False)
    else:
        print_rows(_table_rows(rows), "table")


def _protocol_assignments(items: list[str]) -> dict[str, Any]:
    """``--protocol key=value`` items as a mapping (values parsed by the protocol model;
    comma-separated values become lists)."""
    from navkit.eval.config import ProtocolConfig

    out: dict[str, Any] = {}
    fields = ProtocolConfig.model_fields
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not key:
            fail([f"--protocol {item!r}: expected key=value"])
        if key not in fields:
            import difflib

            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            fail([f"--protocol: unknown setting {key!r}.{hint} Settings: {', '.join(fields)}"])
        value = value.strip()
        out[key] = ([v.strip() for v in value.split(",")] if "," in value
                    else None if value.lower() in ("none", "null") else value)
        if key == "collision_kinds" and isinstance(out[key], str):
            out[key] = [out[key]]
    return out


def eval_cmd(
    planner: list[str] = typer.Option(..., "--planner", "-p",
                                      help="planner name, module:Class or path/to/file.py:Class "
                                           "(repeatable); NAME[key=value,...] gives this entry "
                                           "its own parameters, so one planner can be listed "
                                           "twice"),
    world: str = typer.Option("lobby", "--world", "-w",
                              help="built-in world name or file; 'barn': the BARN benchmark "
                                   "(every world of --split)"),
    split: str = typer.Option("test", "--split", help="BARN split with --world barn: "
                                                      "train | test | all"),
    peds: str | None = typer.Option(None, "--peds",
                                    help="crowd sizes, comma-separated (default: the world's)"),
    trials: int = typer.Option(4, "--trials", min=1, help="trials per configuration"),
    goals: int | None = typer.Option(None, "--goals", min=1,
                                     help="legs per trial (default: the world's goal count)"),
    seed: int = typer.Option(0, "--seed", min=0, help="base seed (paired across planners)"),
    perception: str | None = typer.Option(None, "--perception",
                                          help="mht | gnn | ground-truth (default: mht; "
                                               "ground-truth for BARN)"),
    all_trials: bool = typer.Option(False, "--all-trials",
                                    help="report every stored trial of a run, not just the "
                                         "first --trials"),
    workers: int = typer.Option(1, "--workers", "-j", min=1, help="local worker processes"),
    scheduler: str | None = typer.Option(None, "--scheduler",
                                         help="Dask scheduler address, tcp://HOST:PORT"),
    param: list[str] = typer.Option([], "--param", "-P",
                                    help="planner parameter key=value, or PLANNER/key=value"),
    store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
    fmt: str = typer.Option("table", "--format", help="table | json | csv | md | latex"),
    goal_tolerance: float | None = typer.Option(None, "--goal-tolerance",
                                                help="success radius [m] (default: world's)"),
    timeout_factor: float | None = typer.Option(None, "--timeout-factor",
                                                help="timeout per second of path at v_max"),
    timeout_min: float | None = typer.Option(None, "--timeout-min",
                                             help="fixed part of the leg timeout [s]"),
    on_collision: str | None = typer.Option(None, "--on-collision", help="end | continue"),
    control_hz: float | None = typer.Option(None, "--control-hz",
                                            help="decision rate [Hz] (default: the planner's, "
                                                 "else every step)"),
    perception_hz: float | None = typer.Option(None, "--perception-hz",
                                               help="detector + tracker rate [Hz]"),
    realtime: bool = typer.Option(False, "--realtime",
                                  help="commands take effect after the measured decision time"),
    protocol: list[str] = typer.Option([], "--protocol",
                                       help="any protocol setting key=value (see "
                                            "docs/evaluation.md), e.g. personal_m=1.5"),
    label: str | None = typer.Option(None, "--label", help="a name for the stored runs"),
    fresh: bool = typer.Option(False, "--fresh",
                               help="discard stored results of these configurations first"),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress bar"),
    decision_timeout: float = typer.Option(
        DEFAULT_DECISION_S, "--decision-timeout",
        help="wall-clock limit of one planner decision [s]; past it the leg ends as error "
             "'timeout' (0: none)"),
    leg_timeout: float = typer.Option(DEFAULT_LEG_S, "--leg-timeout",
                                      help="wall-clock limit of one leg [s] (0: none)"),
) -> None:
    """Evaluate planners with the DRL-VO protocol; store the runs and print the results."""
    from navkit.eval import barn_suite
    from navkit.eval.runner import prepare, summarize

    fmt = check_format(fmt, EVAL_FORMATS)
    entries = [guard(lambda p=p: split_planner_entry(p)) for p in planner]
    planner, param = planner_specs([name for name, _ in entries], list(param))
    own = [assigned for _, assigned in entries]
    if perception is not None:
        perception = choose(perception, PERCEPTIONS, "--perception")
    if on_collision is not None:
        on_collision = choose(on_collision, ("end", "continue"), "--on-collision")
    if world.lower() == barn_suite.SUITE_NAME:
        world = barn_suite.SUITE_NAME
        split = choose(split, ("train", "test", "all"), "--split")
    world = world_name(world)
    sizes = _parse_peds(peds)
    extra = _protocol_assignments(protocol)
    flags = {**extra, **{k: v for k, v in dict(
        goal_tolerance=goal_tolerance, timeout_factor=timeout_factor, timeout_min_s=timeout_min,
        on_collision=on_collision, control_hz=control_hz, perception_hz=perception_hz,
        realtime=realtime or None).items() if v is not None}}
    suite = world == barn_suite.SUITE_NAME
    if suite:
        worlds = guard(lambda: barn_suite.split_worlds(split))
        proto = guard(lambda: barn_suite.barn_protocol(protocol_config(), flags))
        perception = perception or "ground-truth"
    else:
        worlds = [world]
        proto = protocol_config(**flags)
        perception = perception or "mht"
    prepared = [guard(lambda p=p, a=a, n=n, w=w: prepare(p, w, n, perception, goals, seed,
                                                           param + a, proto, planner))
                for p, a in zip(planner, own, strict=True) for n in sizes for w in worlds]
    st = open_store(store)
    with st:
        if fresh:
            for prep in prepared:
                st.delete_run(prep.config.run_id)
        report = run_configs(prepared, trials, st, workers, scheduler, progress, label,
                             _wall_limits(decision_timeout, leg_timeout))
        if suite:
            rows = guard(lambda: barn_suite.barn_rows(st, report.run_ids))
        else:
            limit = None if all_trials else trials
            rows = [guard(lambda r=r: summarize(st, r, limit)) for r in report.run_ids]
        note(f"stored in {st.path}: {plural(report.trials_run, 'trial')} computed, "
             f"{report.trials_skipped} already stored ({report.wall_s:.1f} s)")
        _note_sizes(rows, all_trials)
    if suite:
        print_text(barn_text(rows, fmt), fmt)
    else:
        _print_results(rows, fmt)
        _check_errors(rows, frozenset(run_id for run_id, _ in report.failed_trials))


#: the largest wall-clock limit [s] (one week; SIGALRM's timer cannot take much more)
MAX_WALL_LIMIT_S = 7 * 24 * 3600.0


def _wall_limits(decision_s: float, leg_s: float) -> Any:
    from navkit.eval.limits import WallLimits

    for name, v in (("--decision-timeout", decision_s), ("--leg-timeout", leg_s)):
        if not (0 <= v <= MAX_WALL_LIMIT_S):
            fail([f"{name} {v}: give a number of seconds from 0 to {MAX_WALL_LIMIT_S:.0f} "
                  "(0: no limit)"])
    return WallLimits(decision_s or None, leg_s or None)


#: exit status of ``navkit eval`` when every leg of a configuration ended in error, or every
#: trial of it failed (nothing was measured)
ALL_LEGS_ERRORED = 3


#: said after the errors: a leg that ended in error is a stored result like any other, so the
#: same command after a fix would show it again
RERUN_ERRORS_HINT = ("note: the legs that ended in error are stored with their runs; once the "
                     "cause is fixed, add --fresh to the same command to compute them again")


def _check_errors(rows: list[dict[str, Any]], failed_runs: frozenset[str] = frozenset()) -> None:
    """A warning per run with legs that ended in error; exit :data:`ALL_LEGS_ERRORED` when
    every leg of a configuration did, or when a configuration whose trials failed in this
    command (``failed_runs``) has no complete trial (the results were printed and stored all
    the same)."""
    failed = errored = False
    for r in rows:
        n, bad = r.get("legs") or 0, r.get("errors") or 0
        errored = errored or bad > 0
        what = f"run {r['run_id']} ({r.get('label') or r['planner']})"
        if not r.get("trials") and r["run_id"] in failed_runs:
            failed = True
            note(f"error: {what}: every trial failed (see the warnings above): nothing was "
                 "measured")
            continue
        if not bad:
            continue
        if bad == n:
            failed = True
            note(f"error: {what}: every one of its {n} legs ended in error: "
                 f"{r.get('first_error')}")
        else:
            note(f"warning: {what}: {bad} of {n} legs ended in error: "
                 f"{r.get('first_error')}")
    if errored:
        note(RERUN_ERRORS_HINT)
    if failed:
        raise typer.Exit(ALL_LEGS_ERRORED)


def _note_sizes(rows: list[dict[str, Any]], all_trials: bool) -> None:
    """Say so when the rows hold different numbers of trials or legs."""
    sizes = {(r.get("trials"), r.get("legs")) for r in rows if "legs" in r}
    if len(sizes) > 1:
        note("note: the rows hold different numbers of trials / legs (see the trials and legs "
             "columns)" + ("" if all_trials else "; a run with missing trials is shown with "
                            "the trials it has"))


# --------------------------------------------------------------------------- bench


def bench_eval(
    planner: str = typer.Option("dwa", "--planner", "-p"),
    world: str = typer.Option("lobby", "--world", "-w"),
    peds: int = typer.Option(35, "--peds", min=0),
    perception: str = typer.Option("mht", "--perception"),
    trials: int = typer.Option(4, "--trials", min=1),
    goals: int | None = typer.Option(None, "--goals", min=1),
    workers: int = typer.Option(2, "--workers", "-j", min=1),
    fmt: str = typer.Option("table", "--format", help="table | json | csv"),
) -> None:
    """Wall and CPU time of the full protocol for one configuration (a fresh temporary store),
    against the bare simulation step measured in the same run."""
    import resource
    import tempfile

    from navkit.eval.runner import prepare

    fmt = check_format(fmt, ("table", "json", "csv"))
    planner = planner_specs([planner], [])[0][0]
    perception = choose(perception, PERCEPTIONS, "--perception")
    prep = guard(lambda: prepare(planner, world, peds, perception, goals, 0, (), None))
    base_ms = _sim_step_ms(prep.scenario_json, peds)
    with tempfile.TemporaryDirectory() as tmp:
        st = open_store(Path(tmp) / "bench.sqlite")
        with st:
            r0 = resource.getrusage(resource.RUSAGE_SELF)
            c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            tic = time.perf_counter()
            report = run_configs([prep], trials, st, workers, None, False, None)
            wall = time.perf_counter() - tic
            r1 = resource.getrusage(resource.RUSAGE_SELF)
            c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            legs = st.legs(report.run_ids[0])
    cpu = sum(getattr(b, f) - getattr(a, f) for a, b in ((r0, r1), (c0, c1))
              for f in ("ru_utime", "ru_stime"))
    steps = sum(int(lg.get("steps") or 0) for lg in legs)
    cpu_ms = 1e3 * cpu / max(steps, 1)
    print_rows([{
        "planner": planner, "world": world, "peds": peds, "perception": perception,
        "trials": trials, "legs": len(legs), "workers": workers, "steps": steps,
        "wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "cpu_ms_per_step": round(cpu_ms, 3),
        "sim_only_ms_per_step": round(base_ms, 3),
        "vs_sim_only": round(cpu_ms / base_ms, 2) if base_ms > 0 else None,
    }], fmt)


def _sim_step_ms(scenario_json: str, peds: int, steps: int = 400) -> float:
    """The bare simulation step (crowd, robot, lidar; autopilot driving) [ms], one core."""
    from navkit.scenario import Scenario
    from navkit.sim.autopilot import Autopilot
    from navkit.sim.engine import Simulation

    sim = Simulation(Scenario.model_validate_json(scenario_json), peds=peds, seed=0)
    snap = sim.reset()
    pilot = Autopilot(sim)
    for _ in range(50):
        snap = sim.step(*pilot.command(snap))
    tic = time.process_time()
    for _ in range(steps):
        snap = sim.step(*pilot.command(snap))
    return (time.process_time() - tic) / steps * 1e3


# --------------------------------------------------------------------------- reproduce


def reproduce_cmd(
    quick: bool = typer.Option(False, "--quick", help="1 trial x 5 goals per configuration"),
    trials: int | None = typer.Option(None, "--trials", min=1,
                                      help="trials per configuration (default: 4 as in the "
                                           "paper; 1 with --quick)"),
    planner: list[str] = typer.Option([], "--planner", "-p",
                                      help="planners (default: every available one)"),
    table: list[str] = typer.Option([], "--table", help="only these tables: densities, "
                                    "environments25, environments35 (repeatable; default: "
                                    "all)"),
    out: Path = typer.Option(Path("navkit-reproduce"), "--out", help="report folder"),
    workers: int = typer.Option(1, "--workers", "-j", min=1),
    scheduler: str | None = typer.Option(None, "--scheduler"),
    perception: str = typer.Option("mht", "--perception", help="mht | gnn | ground-truth"),
    seed: int = typer.Option(0, "--seed", min=0),
    store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
    progress: bool = typer.Option(True, "--progress/--no-progress"),
) -> None:
    """Run every configuration of the paper's Tables II-IV and Fig. 6; write a report folder
    (README.md with our numbers beside the paper's, histograms, trajectories)."""
    from navkit.eval.runner import prepare
    from navkit.report.reproduce import available_planner_names, configurations, write_report

    perception = choose(perception, PERCEPTIONS, "--perception")
    table = [choose(t, ("densities", "environments25", "environments35"), "--table")
             for t in table]
    names = planner_specs(list(planner), [])[0] or available_planner_names()
    if not names:
        fail(["no planner can be constructed with its defaults"])
    n_trials, goals = (1, 5) if quick else (4, None)
    trials = trials or n_trials
    proto = protocol_config()
    prepared = [guard(lambda w=world, n=n, p=name: prepare(p, w, n, perception, goals, seed,
                                                             (), proto, names))
                for name in names for world, n in guard(lambda: configurations(table))]
    st = open_store(store)
    with st:
        tic = time.perf_counter()
        report = run_configs(prepared, trials, st, workers, scheduler, progress,
                             "reproduce-quick" if quick else "reproduce")
        files = guard(lambda: write_report(st, report.run_ids, out, quick=quick,
                                            wall_s=time.perf_counter() - tic, tables=table))
    note(f"wrote {out}/ ({', '.join(files)}); {plural(report.trials_run, 'trial')} computed, "
         f"{report.trials_skipped} reused, {time.perf_counter() - tic:.1f} s")


__all__ = ["register"]
