"""What the evaluation commands share: the results store (opening it, its errors, run
references), planner names, the protocol settings and running configurations with progress.

Used by :mod:`navkit.cli.eval_cmds` (``eval``, ``bench eval``, ``reproduce``),
:mod:`navkit.cli.report_cmds` (``runs``, ``report``, ``compare``) and
:mod:`navkit.cli.plot_cmds` (``plot``, ``render``).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

import typer

from navkit.cli.common import ProgressLine, choose, fail, format_rows, guarded, planner_name

T = TypeVar("T")

STORE_HELP = "results store: a directory or .sqlite file (default $NAVKIT_STORE or ./navkit-runs/)"
PERCEPTIONS = ("mht", "gnn", "ground-truth")


def guard(fn: Callable[[], T]) -> T:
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


def open_store(path: Path | None, create: bool = True):
    from navkit.eval.store import Store

    return guard(lambda: Store(path, create=create))


def note(msg: str) -> None:
    typer.echo(msg, err=True)


def check_format(fmt: str, allowed: tuple[str, ...]) -> str:
    return choose(fmt, allowed, "--format")


def progress_interval() -> float:
    """Seconds between progress lines without a terminal ($NAVKIT_PROGRESS_S, default 10)."""
    import os

    try:
        return max(0.0, float(os.environ.get("NAVKIT_PROGRESS_S", "10")))
    except ValueError:
        return 10.0


def split_planner_entry(entry: str) -> tuple[str, list[str]]:
    """``NAME[key=value,key=value]`` -> (``NAME``, ``["key=value", "key=value"]``): a ``-p``
    entry with parameters of its own (those of ``-P`` still apply; a key in both is an
    error). A plain name has none. Raises ValueError for a malformed entry."""
    name, bracket, rest = entry.partition("[")
    if not bracket:
        return entry, []
    if not rest.endswith("]") or not name:
        raise ValueError(f"--planner {entry!r}: write NAME[key=value,...] with the closing "
                         "bracket last")
    items = [a.strip() for a in rest[:-1].split(",") if a.strip()]
    bad = [a for a in items if "=" not in a or a.startswith("=")]
    if bad:
        raise ValueError(f"--planner {entry!r}: {bad[0]!r} is not key=value")
    return name, items


def planner_specs(planners: list[str], params: list[str]) -> tuple[list[str], list[str]]:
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
            cls = guard(lambda p=p: get_planner(p))
            reg = getattr(cls, "name", None)
            if reg and guard(lambda reg=reg: registered_planner(reg)) is cls:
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


def registered_planner(name: str):
    from navkit.planners.base import PlannerNotFoundError, get_planner

    try:
        return get_planner(name)
    except PlannerNotFoundError:
        return None


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGINT and SIGTERM stop the run as KeyboardInterrupt wherever they land, inside
    compiled code too (see :mod:`navkit.eval.interrupts`). A signal Python had to drop (it
    landed where no exception may leave) still stops the run when the block ends."""
    from navkit.eval.interrupts import check, signals

    with signals():
        yield
        check()


def protocol_config(**kw: Any):
    from pydantic import ValidationError

    from navkit.eval.config import ProtocolConfig

    try:
        return ProtocolConfig(**{k: v for k, v in kw.items() if v is not None})
    except ValidationError as exc:
        fail([f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()])
    raise AssertionError("unreachable")


def run_configs(prepared: list[Any], trials: int, store: Any, workers: int,
                scheduler: str | None, progress: bool, label: str | None,
                limits: Any = None) -> Any:
    """Evaluate with a progress bar on stderr; Ctrl-C / SIGTERM keep what is stored."""
    from navkit.eval.executors import make_executor
    from navkit.eval.runner import evaluate

    executor = guard(lambda: make_executor(workers, scheduler))
    state: dict[str, Any] = {"bar": None, "done": 0, "total": 0}

    def on_start(total: int) -> None:
        state["total"] = total
        if progress and total and sys.stderr.isatty():
            bar = typer.progressbar(length=total, label="legs", file=sys.stderr,
                                    show_eta=True, show_pos=True)
            state["bar"] = bar
            bar.__enter__()
        elif progress and total:  # a log or a pipe: a line at a steady interval
            state["line"] = ProgressLine(total, "legs", progress_interval())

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
        with sigterm_as_interrupt():
            report = guard(lambda: evaluate(store, prepared, trials, executor, on_progress,
                                             label, on_start, limits))
    except KeyboardInterrupt:
        finish_bar()
        note(f"interrupted: {state['done']} of the {state['total']} legs to compute are stored "
             f"in {store.path}; run the same command again to resume (finished trials are "
             "kept, unfinished ones start again from their first leg)")
        raise typer.Exit(130) from None
    finish_bar()
    report.wall_s = time.perf_counter() - tic
    for (run_id, trial), err in report.failed_trials.items():
        note(f"warning: run {run_id} trial {trial} failed: {err} (not counted; running the "
             "command again retries it)")
    for run_id, version in report.other_versions.items():
        note(f"warning: run {run_id} was stored by navkit {version}; its finished trials were "
             "reused (use --fresh to recompute them with this navkit)")
    if report.mismatched_legs:
        note(f"warning: {report.mismatched_legs} recomputed legs differ from their stored "
             "copies (expected only with --realtime)")
    return report


def run_ids(st: Any, refs: list[str]) -> list[str]:
    ids = guard(lambda: st.resolve(refs)) if refs else [r.run_id for r in guard(st.runs)]
    if not ids:
        fail(["no runs stored yet; run `navkit eval` first"])
    return ids


def rows_for(st: Any, ids: list[str], trials: int | None = None) -> list[dict[str, Any]]:
    from navkit.eval.runner import summarize

    rows = [guard(lambda r=r: summarize(st, r, trials)) for r in ids]
    return [r for r in rows if r["legs"]]


def barn_text(rows: list[dict[str, Any]], fmt: str) -> str:
    """BARN score rows as text: JSON and CSV carry every field (CSV without the run ids),
    the tables the formatted ones."""
    from navkit.eval.barn_suite import barn_table_rows

    if fmt == "latex":
        fail(["--format latex is not available for BARN scores; use table, md, json or csv"])
    if fmt in ("json", "csv"):
        return format_rows([{k: v for k, v in r.items() if fmt == "json" or k != "run_ids"}
                            for r in rows], fmt)
    return format_rows(barn_table_rows(rows), fmt)
