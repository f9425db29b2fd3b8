"""Evaluation commands: ``eval``, ``runs``, ``report``, ``compare``, ``plot``, ``render``,
``reproduce``. Every command reads or writes the results store (``--store``,
``NAVKIT_STORE``, default ``./navkit-runs/``)."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import typer

from navkit.cli.common import (
    ProgressLine,
    choose,
    fail,
    format_rows,
    guarded,
    planner_name,
    plural,
    print_rows,
    print_text,
    world_name,
)
from navkit.eval.limits import DEFAULT_DECISION_S, DEFAULT_LEG_S

T = TypeVar("T")

plot_app = typer.Typer(no_args_is_help=True, help="Figures from stored runs.")

STORE_HELP = "results store: a directory or .sqlite file (default $NAVKIT_STORE or ./navkit-runs/)"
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


# --------------------------------------------------------------------------- helpers


def _guard(fn: Callable[[], T]) -> T:
    """:func:`guarded` plus the store's and the executors' errors."""
    import sqlite3

    from navkit.eval.executors import ExecutorError
    from navkit.eval.store import StoreError
    from navkit.planners.base import PlannerNotFoundError

    try:
        return guarded(fn)
    except (StoreError, ExecutorError, PlannerNotFoundError) as exc:
        fail([str(exc.args[0]) if exc.args else str(exc)])
    except sqlite3.Error as exc:
        fail([f"results store: {type(exc).__name__}: {exc} (what was stored before is kept)"])
    raise AssertionError("unreachable")


def _open_store(path: Path | None, create: bool = True):
    from navkit.eval.store import Store

    return _guard(lambda: Store(path, create=create))


def _note(msg: str) -> None:
    typer.echo(msg, err=True)


def _check_format(fmt: str, allowed: tuple[str, ...]) -> str:
    return choose(fmt, allowed, "--format")


def _progress_interval() -> float:
    """Seconds between progress lines without a terminal ($NAVKIT_PROGRESS_S, default 10)."""
    import os

    try:
        return max(0.0, float(os.environ.get("NAVKIT_PROGRESS_S", "10")))
    except ValueError:
        return 10.0


def _planner_specs(planners: list[str], params: list[str]) -> tuple[list[str], list[str]]:
    """Planner names as the registry spells them (``DWA`` -> ``dwa``); a ``module:Class`` or
    ``file.py:Class`` whose class registered a name becomes that name, so that its rows are
    labelled with it. ``-P SPEC/key=value`` follows the renaming."""
    from navkit.eval.task import load_builtin_planners
    from navkit.planners.base import get_planner

    load_builtin_planners()
    out: list[str] = []
    renamed: dict[str, str] = {}
    for p in planners:
        name = planner_name(p)
        if ":" in p:
            cls = _guard(lambda p=p: get_planner(p))
            reg = getattr(cls, "name", None)
            if reg and _guard(lambda reg=reg: _registered(reg)) is cls:
                name = reg
        renamed[p] = name
        out.append(name)
    fixed = []
    for a in params:
        head, sep, rest = a.partition("=")
        spec, slash, key = head.rpartition("/")
        if slash and spec in renamed:
            a = f"{renamed[spec]}/{key}{sep}{rest}"
        elif slash and planner_name(spec) in out:
            a = f"{planner_name(spec)}/{key}{sep}{rest}"
        fixed.append(a)
    return out, fixed


def _registered(name: str):
    from navkit.planners.base import PlannerNotFoundError, get_planner

    try:
        return get_planner(name)
    except PlannerNotFoundError:
        return None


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


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGINT and SIGTERM stop the run as KeyboardInterrupt wherever they land, inside
    compiled code too (see :mod:`navkit.eval.interrupts`). A signal Python had to drop (it
    landed where no exception may leave) still stops the run when the block ends."""
    from navkit.eval.interrupts import check, signals

    with signals():
        yield
        check()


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


def _protocol(**kw: Any):
    from pydantic import ValidationError

    from navkit.eval.config import ProtocolConfig

    try:
        return ProtocolConfig(**{k: v for k, v in kw.items() if v is not None})
    except ValidationError as exc:
        fail([f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()])
    raise AssertionError("unreachable")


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


def _run_configs(prepared: list[Any], trials: int, store: Any, workers: int,
                 scheduler: str | None, progress: bool, label: str | None,
                 limits: Any = None) -> Any:
    """Evaluate with a progress bar on stderr; Ctrl-C / SIGTERM keep what is stored."""
    from navkit.eval.executors import make_executor
    from navkit.eval.runner import evaluate

    executor = _guard(lambda: make_executor(workers, scheduler))
    state: dict[str, Any] = {"bar": None, "done": 0, "total": 0}

    def on_start(total: int) -> None:
        state["total"] = total
        if progress and total and sys.stderr.isatty():
            bar = typer.progressbar(length=total, label="legs", file=sys.stderr,
                                    show_eta=True, show_pos=True)
            state["bar"] = bar
            bar.__enter__()
        elif progress and total:  # a log or a pipe: a line at a steady interval
            state["line"] = ProgressLine(total, "legs", _progress_interval())

    def on_progress(n: int) -> None:
        state["done"] += n
        if state["bar"] is not None:
            state["bar"].update(n)
        elif state.get("line") is not None:
            state["line"].update(n)

    def finish_bar() -> None:
        if state["bar"] is not None:
            state["bar"].__exit__(None, None, None)
            state["bar"] = None

    tic = time.perf_counter()
    try:
        with _sigterm_as_interrupt():
            report = _guard(lambda: evaluate(store, prepared, trials, executor, on_progress,
                                             label, on_start, limits))
    except KeyboardInterrupt:
        finish_bar()
        _note(f"interrupted: {state['done']} of the {state['total']} legs to compute are stored "
              f"in {store.path}; run the same command again to resume (finished trials are "
              "kept, unfinished ones start again from their first leg)")
        raise typer.Exit(130) from None
    finish_bar()
    report.wall_s = time.perf_counter() - tic
    for (run_id, trial), err in report.failed_trials.items():
        _note(f"warning: run {run_id} trial {trial} failed: {err} (not counted; running the "
              "command again retries it)")
    for run_id, version in report.other_versions.items():
        _note(f"warning: run {run_id} was stored by navkit {version}; its finished trials were "
              "reused (use --fresh to recompute them with this navkit)")
    if report.mismatched_legs:
        _note(f"warning: {report.mismatched_legs} recomputed legs differ from their stored "
              "copies (expected only with --realtime)")
    return report


# --------------------------------------------------------------------------- eval


def eval_cmd(
    planner: list[str] = typer.Option(..., "--planner", "-p",
                                      help="planner name, module:Class or path/to/file.py:Class "
                                           "(repeatable)"),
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

    fmt = _check_format(fmt, EVAL_FORMATS)
    planner, param = _planner_specs(list(planner), list(param))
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
        worlds = _guard(lambda: barn_suite.split_worlds(split))
        proto = _guard(lambda: barn_suite.barn_protocol(_protocol(), flags))
        perception = perception or "ground-truth"
    else:
        worlds = [world]
        proto = _protocol(**flags)
        perception = perception or "mht"
    prepared = [_guard(lambda p=p, n=n, w=w: prepare(p, w, n, perception, goals, seed, param,
                                                      proto, planner))
                for p in planner for n in sizes for w in worlds]
    st = _open_store(store)
    with st:
        if fresh:
            for prep in prepared:
                st.delete_run(prep.config.run_id)
        report = _run_configs(prepared, trials, st, workers, scheduler, progress, label,
                              _wall_limits(decision_timeout, leg_timeout))
        if suite:
            rows = _guard(lambda: barn_suite.barn_rows(st, report.run_ids))
        else:
            limit = None if all_trials else trials
            rows = [_guard(lambda r=r: summarize(st, r, limit)) for r in report.run_ids]
        _note(f"stored in {st.path}: {plural(report.trials_run, 'trial')} computed, "
              f"{report.trials_skipped} already stored ({report.wall_s:.1f} s)")
        _note_sizes(rows, all_trials)
    if suite:
        print_text(_barn_text(rows, fmt), fmt)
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


def _check_errors(rows: list[dict[str, Any]], failed_runs: frozenset[str] = frozenset()) -> None:
    """A warning per run with legs that ended in error; exit :data:`ALL_LEGS_ERRORED` when
    every leg of a configuration did, or when a configuration whose trials failed in this
    command (``failed_runs``) has no complete trial (the results were printed and stored all
    the same)."""
    failed = False
    for r in rows:
        n, bad = r.get("legs") or 0, r.get("errors") or 0
        what = f"run {r['run_id']} ({r.get('label') or r['planner']})"
        if not r.get("trials") and r["run_id"] in failed_runs:
            failed = True
            _note(f"error: {what}: every trial failed (see the warnings above): nothing was "
                  "measured")
            continue
        if not bad:
            continue
        if bad == n:
            failed = True
            _note(f"error: {what}: every one of its {n} legs ended in error: "
                  f"{r.get('first_error')}")
        else:
            _note(f"warning: {what}: {bad} of {n} legs ended in error: "
                  f"{r.get('first_error')}")
    if failed:
        raise typer.Exit(ALL_LEGS_ERRORED)


def _note_sizes(rows: list[dict[str, Any]], all_trials: bool) -> None:
    """Say so when the rows hold different numbers of trials or legs."""
    sizes = {(r.get("trials"), r.get("legs")) for r in rows if "legs" in r}
    if len(sizes) > 1:
        _note("note: the rows hold different numbers of trials / legs (see the trials and legs "
              "columns)" + ("" if all_trials else "; a run with missing trials is shown with "
                            "the trials it has"))


PERCEPTIONS = ("mht", "gnn", "ground-truth")


def _barn_text(rows: list[dict[str, Any]], fmt: str) -> str:
    """BARN score rows as text: JSON and CSV carry every field (CSV without the run ids),
    the tables the formatted ones."""
    from navkit.eval.barn_suite import barn_table_rows

    if fmt == "latex":
        fail(["--format latex is not available for BARN scores; use table, md, json or csv"])
    if fmt in ("json", "csv"):
        return format_rows([{k: v for k, v in r.items() if fmt == "json" or k != "run_ids"}
                            for r in rows], fmt)
    return format_rows(barn_table_rows(rows), fmt)


# --------------------------------------------------------------------------- runs


def runs_cmd(store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
             fmt: str = typer.Option("table", "--format", help="table | json | csv")) -> None:
    """List the stored runs."""
    import datetime

    fmt = _check_format(fmt, ("table", "json", "csv"))
    st = _open_store(store, create=False)
    with st:
        infos = _guard(st.runs)
    rows = []
    for r in infos:
        c = r.config
        rows.append({
            "run": r.run_id, "planner": c.planner, "world": c.world, "peds": c.peds,
            "perception": c.perception, "goals": c.goals, "seed": c.seed,
            "trials": f"{r.complete_trials}/{r.trials}", "legs": r.legs,
            "success_rate": round(r.successes / r.legs, 3) if r.legs else None,
            "status": r.status, "label": r.label or "",
            "updated": datetime.datetime.fromtimestamp(r.updated).strftime("%Y-%m-%d %H:%M"),
        })
    if fmt == "table" and not rows:
        typer.echo("(no runs stored yet: try `navkit eval --planner pure-pursuit --world "
                   "lobby`)")
        return
    print_rows(rows, fmt)


# --------------------------------------------------------------------------- report


def _run_ids(st: Any, refs: list[str]) -> list[str]:
    ids = _guard(lambda: st.resolve(refs)) if refs else [r.run_id for r in _guard(st.runs)]
    if not ids:
        fail(["no runs stored yet; run `navkit eval` first"])
    return ids


def _rows_for(st: Any, ids: list[str], trials: int | None = None) -> list[dict[str, Any]]:
    from navkit.eval.runner import summarize

    rows = [_guard(lambda r=r: summarize(st, r, trials)) for r in ids]
    return [r for r in rows if r["legs"]]


def _aligned(md: str) -> str:
    """A Markdown table with its columns padded (still Markdown, readable in a terminal)."""
    out: list[str] = []
    block: list[list[str]] = []

    def flush() -> None:
        if not block:
            return
        widths = [max(len(r[k]) for r in block if k < len(r)) for k in range(len(block[0]))]
        for r in block:
            if set("".join(r)) <= set("-:"):
                r = ["-" * w for w in widths]
            out.append("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths,
                                                                    strict=False)) + " |")
        block.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            block.append([c.strip() for c in line.strip().strip("|").split("|")])
        else:
            flush()
            out.append(line)
    flush()
    return "\n".join(out) + "\n"


def report_cmd(runs: list[str] = typer.Argument(None, help="run ids or labels (default: all)"),
               store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
               fmt: str = typer.Option("table", "--format",
                                       help="table (Markdown, aligned) | md | latex | csv | "
                                            "json"),
               metric: list[str] = typer.Option([], "--metric", "-m",
                                                help="metrics to show (default: the paper's "
                                                     "four; repeatable)"),
               trials: int | None = typer.Option(None, "--trials", min=1,
                                                 help="only the first N complete trials of "
                                                      "each run (default: all)"),
               out: Path | None = typer.Option(None, "--out", help="write to a file")) -> None:
    """Stored results laid out like the paper's Tables II-IV (planners across); BARN runs
    as one score row per planner."""
    from navkit.eval.barn_suite import barn_rows, is_barn_run
    from navkit.report.tables import METRICS, PAPER_METRICS, render_table

    fmt = _check_format(fmt, ("table", "md", "latex", "csv", "json"))
    metric = [choose(m, tuple(METRICS), "--metric") for m in metric]
    st = _open_store(store, create=False)
    with st:
        ids = _run_ids(st, list(runs or []))
        barn_ids = [r for r in ids if is_barn_run(st.config(r))]
        rows = _rows_for(st, [r for r in ids if r not in barn_ids], trials)
        barn = _guard(lambda: barn_rows(st, barn_ids)) if barn_ids else []
    if not rows and not barn:
        fail(["the selected runs have no complete trials yet"])
    if barn and fmt == "latex":
        fail(["--format latex is not available for BARN scores; use md, csv or json"])
    if fmt == "json":
        text = json.dumps({"runs": rows, "barn": barn} if barn else rows, indent=2) + "\n"
    else:
        md = "md" if fmt == "table" else fmt
        parts = [render_table(rows, md, tuple(metric) or PAPER_METRICS)] if rows else []
        if barn:
            parts.append(_barn_text(barn, md))
        text = "\n".join(parts)
        if fmt == "table":
            text = _aligned(text)
    if out is None:
        typer.echo(text, nl=False)
    else:
        out.write_text(text, encoding="utf-8")
        _note(f"wrote {out}")


# --------------------------------------------------------------------------- compare


def compare_cmd(run_a: str = typer.Argument(..., help="baseline: run id, label or planner"),
                run_b: str = typer.Argument(..., help="compared with it: run id, label or "
                                                      "planner"),
                world: str | None = typer.Option(None, "--world", "-w",
                                                 help="with planner names: the world"),
                peds: int | None = typer.Option(None, "--peds", min=0,
                                                help="with planner names: the crowd size"),
                perception: str | None = typer.Option(None, "--perception",
                                                      help="with planner names: mht | gnn | "
                                                           "ground-truth"),
                store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
                fmt: str = typer.Option("table", "--format",
                                        help="table | json | csv | md")) -> None:
    """Paired differences B - A with 95% intervals and a test of the success difference.
    Runs by id, label or planner name (``navkit compare dwa drlvo --world lobby --peds 35``)."""
    from navkit.eval.compare import compare_runs, select_runs

    fmt = _check_format(fmt, ("table", "json", "csv", "md"))
    if perception is not None:
        perception = choose(perception, PERCEPTIONS, "--perception")
    world = None if world is None else world_name(world)
    st = _open_store(store, create=False)
    with st:
        infos = _guard(st.runs)
        ids = _guard(lambda: select_runs(infos, [run_a, run_b], st.resolve, world, peds,
                                         perception))
        if len(ids) != 2:
            fail(["give two different runs"])
        rows, problems = _guard(lambda: compare_runs(st, ids[0], ids[1]))
        ca, cb = st.config(ids[0]), st.config(ids[1])
    for p in problems:
        _note(f"warning: not a paired design: {p}; differences are not paired")
    if fmt != "json":
        _note(f"A = {ids[0]} ({ca.planner}, {ca.world}, {ca.peds} peds), "
              f"B = {ids[1]} ({cb.planner}, {cb.world}, {cb.peds} peds)")
    if fmt in ("table", "md"):
        rows = [{k: ("-" if v is None else v) for k, v in r.items()} for r in rows]
    print_rows(rows, fmt)


# --------------------------------------------------------------------------- plots


def _check_image(out: Path, kinds: tuple[str, ...] = (".png", ".pdf", ".svg")) -> None:
    if out.suffix.lower() not in kinds:
        fail([f"--out {out}: expected a {' / '.join(kinds)} file"])


def plot_histograms(runs: list[str] = typer.Argument(None, help="run ids or labels (default: "
                                                                 "all runs of lobby, 35 peds)"),
                    out: Path = typer.Option(..., "--out", help="image file (.png/.pdf/.svg)"),
                    layout: str = typer.Option("grouped", "--layout",
                                               help="grouped (one chart, a bar per planner) | "
                                                    "panels (one panel per planner, as the "
                                                    "paper's Fig. 6)"),
                    store: Path | None = typer.Option(None, "--store", help=STORE_HELP)
                    ) -> None:
    """The paper's Fig. 6: linear velocity (0.1 m/s bins) and |w|/w_max (0.25 bins)."""
    from navkit.report.histograms import histogram_series, histogram_title, save_histograms

    _check_image(out)
    layout = choose(layout, ("grouped", "panels"), "--layout")
    st = _open_store(store, create=False)
    with st:
        if runs:
            ids = _guard(lambda: st.resolve(list(runs)))
        else:
            infos = _guard(st.runs)
            ids = [r.run_id for r in infos if r.config.world == "lobby" and r.config.peds == 35
                   and r.legs] or [r.run_id for r in infos if r.legs]
        if not ids:
            fail(["no stored runs to plot; run `navkit eval` first"])
        series = _guard(lambda: histogram_series(st, ids))
        title = histogram_title([st.config(i) for i in ids])
    save_histograms(series, out, title=title, layout=layout)
    _note(f"wrote {out} ({len(series)} runs)")


def plot_trajectories(run: str = typer.Argument(..., help="run id or label"),
                      trial: int = typer.Option(0, "--trial", min=0),
                      out: Path = typer.Option(..., "--out", help="image file"),
                      store: Path | None = typer.Option(None, "--store", help=STORE_HELP)
                      ) -> None:
    """The robot's paths of one trial on the map, coloured by leg outcome."""
    from navkit.report.trajectories import save_trajectories

    _check_image(out)
    st = _open_store(store, create=False)
    with st:
        run_id = _guard(lambda: st.resolve([run]))[0]
        n = _guard(lambda: save_trajectories(st, run_id, trial, out))
    _note(f"wrote {out} ({n} legs)")


class _RenderProgress:
    """``navkit render``'s progress on stderr, stage after stage (the trial's legs replayed,
    then the frames drawn): a bar per stage on a terminal, otherwise a :class:`ProgressLine`
    every ``$NAVKIT_PROGRESS_S`` seconds (done/total, rate, time left), as ``eval`` does."""

    def __init__(self) -> None:
        self.stage: str | None = None
        self.done = 0
        self.bar: Any = None
        self.line: ProgressLine | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage != self.stage:
            self.close()
            self.stage, self.done = stage, 0
            if sys.stderr.isatty():
                self.bar = typer.progressbar(length=total, label=stage, file=sys.stderr,
                                             show_eta=True, show_pos=True)
                self.bar.__enter__()
            else:
                self.line = ProgressLine(total, stage, _progress_interval())
        step, self.done = done - self.done, done
        if self.bar is not None:
            self.bar.update(step)
        elif self.line is not None:
            self.line.update(step)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
        self.bar = self.line = None


def render_cmd(run: str = typer.Argument(..., help="run id or label"),
               trial: int = typer.Option(0, "--trial", min=0),
               leg: int = typer.Option(0, "--leg", min=0),
               out: Path = typer.Option(..., "--out", help="animation file (.gif or .mp4)"),
               every: int = typer.Option(2, "--every", min=1, help="draw every n-th step"),
               store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
               progress: bool = typer.Option(True, "--progress/--no-progress",
                                             help="progress bar")) -> None:
    """Animate one stored leg (re-simulated from the stored configuration)."""
    from navkit.report.render import render_stored_leg

    if out.suffix.lower() not in (".gif", ".mp4"):
        fail([f"--out {out}: expected a .gif or .mp4 file"])
    st = _open_store(store, create=False)
    with st:
        run_id = _guard(lambda: st.resolve([run]))[0]
        asked = next((r.trials for r in _guard(st.runs) if r.run_id == run_id), 0)
        if trial >= asked:
            fail([f"--trial {trial}: run {run_id} has trials 0..{asked - 1}"])
        shown = _RenderProgress() if progress else None
        try:
            info = _guard(lambda: render_stored_leg(st, run_id, trial, leg, out, every, shown))
        finally:
            if shown is not None:
                shown.close()
    msg = f"wrote {out} ({info['frames']} frames; leg outcome: {info['outcome']})"
    if info["stored_outcome"] and info["stored_outcome"] != info["outcome"]:
        msg += f"; warning: the stored outcome was {info['stored_outcome']}"
    _note(msg)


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

    fmt = _check_format(fmt, ("table", "json", "csv"))
    planner = _planner_specs([planner], [])[0][0]
    perception = choose(perception, PERCEPTIONS, "--perception")
    prep = _guard(lambda: prepare(planner, world, peds, perception, goals, 0, (), None))
    base_ms = _sim_step_ms(prep.scenario_json, peds)
    with tempfile.TemporaryDirectory() as tmp:
        st = _open_store(Path(tmp) / "bench.sqlite")
        with st:
            r0 = resource.getrusage(resource.RUSAGE_SELF)
            c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            tic = time.perf_counter()
            report = _run_configs([prep], trials, st, workers, None, False, None)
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
    names = _planner_specs(list(planner), [])[0] or available_planner_names()
    if not names:
        fail(["no planner can be constructed with its defaults"])
    n_trials, goals = (1, 5) if quick else (4, None)
    trials = trials or n_trials
    proto = _protocol()
    prepared = [_guard(lambda w=world, n=n, p=name: prepare(p, w, n, perception, goals, seed,
                                                             (), proto, names))
                for name in names for world, n in _guard(lambda: configurations(table))]
    st = _open_store(store)
    with st:
        tic = time.perf_counter()
        report = _run_configs(prepared, trials, st, workers, scheduler, progress,
                              "reproduce-quick" if quick else "reproduce")
        files = _guard(lambda: write_report(st, report.run_ids, out, quick=quick,
                                            wall_s=time.perf_counter() - tic, tables=table))
    _note(f"wrote {out}/ ({', '.join(files)}); {plural(report.trials_run, 'trial')} computed, "
          f"{report.trials_skipped} reused, {time.perf_counter() - tic:.1f} s")


__all__ = ["register"]
