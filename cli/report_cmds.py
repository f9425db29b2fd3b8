"""Commands that read the stored runs: ``runs``, ``report`` and ``compare``."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from navkit.cli.common import choose, fail, print_rows, world_name
from navkit.cli.results import (
    PERCEPTIONS,
    STORE_HELP,
    barn_text,
    check_format,
    guard,
    note,
    open_store,
    rows_for,
    run_ids,
)


def runs_cmd(store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
             fmt: str = typer.Option("table", "--format", help="table | json | csv")) -> None:
    """List the stored runs."""
    import datetime

    fmt = check_format(fmt, ("table", "json", "csv"))
    st = open_store(store, create=False)
    with st:
        infos = guard(st.runs)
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

    fmt = check_format(fmt, ("table", "md", "latex", "csv", "json"))
    metric = [choose(m, tuple(METRICS), "--metric") for m in metric]
    st = open_store(store, create=False)
    with st:
        ids = run_ids(st, list(runs or []))
        barn_ids = [r for r in ids if is_barn_run(st.config(r))]
        rows = rows_for(st, [r for r in ids if r not in barn_ids], trials)
        barn = guard(lambda: barn_rows(st, barn_ids)) if barn_ids else []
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
            parts.append(barn_text(barn, md))
        text = "\n".join(parts)
        if fmt == "table":
            text = _aligned(text)
    if out is None:
        typer.echo(text, nl=False)
    else:
        out.write_text(text, encoding="utf-8")
        note(f"wrote {out}")


# --------------------------------------------------------------------------- compare


def compare_cmd(run_a: str = typer.Argument(..., help="baseline: run id, label or planner; "
                                             "A1,A2,... pools several seed sets"),
                run_b: str = typer.Argument(..., help="compared with it: run id, label or "
                                                      "planner; B1,B2,... paired with A1,A2,..."),
                world: str | None = typer.Option(None, "--world", "-w",
                                                 help="with planner names: the world"),
                peds: int | None = typer.Option(None, "--peds", min=0,
                                                help="with planner names: the crowd size"),
                perception: str | None = typer.Option(None, "--perception",
                                                      help="with planner names: mht | gnn | "
                                                           "ground-truth"),
                pool: bool = typer.Option(False, "--pool", help="pool every stored run of A "
                                          "with the run of B that shares its crowds (every "
                                          "seed set both were run on)"),
                store: Path | None = typer.Option(None, "--store", help=STORE_HELP),
                fmt: str = typer.Option("table", "--format",
                                        help="table | json | csv | md")) -> None:
    """Paired differences B - A with 95% intervals and a test of the success difference.
    Runs by id, label or planner name (``navkit compare dwa drlvo --world lobby --peds 35``);
    several seed sets pooled by lists (``A1,A2 B1,B2``) or ``--pool``."""
    from navkit.eval.compare import compare_pooled, select_pairs

    fmt = check_format(fmt, ("table", "json", "csv", "md"))
    if perception is not None:
        perception = choose(perception, PERCEPTIONS, "--perception")
    world = None if world is None else world_name(world)
    st = open_store(store, create=False)
    with st:
        infos = guard(st.runs)
        pairs = guard(lambda: select_pairs(infos, run_a, run_b, st.resolve, world, peds,
                                           perception, pool))
        if any(a == b for a, b in pairs):
            fail(["give two different runs"])
        rows, problems = guard(lambda: compare_pooled(st, pairs))
        configs = {i: st.config(i) for pair in pairs for i in pair}
    for p in problems:
        note(f"warning: not a paired design: {p}; differences are not paired")
    if fmt != "json":
        for side, ids in (("A", [a for a, _ in pairs]), ("B", [b for _, b in pairs])):
            c = configs[ids[0]]
            seeds = ", ".join(str(configs[i].seed) for i in ids)
            note(f"{side} = {', '.join(ids)} ({c.planner}, {c.world}, {c.peds} peds"
                 + (f"; seeds {seeds})" if len(ids) > 1 else ")"))
    if fmt in ("table", "md"):
        rows = [{k: ("-" if v is None else v) for k, v in r.items()} for r in rows]
    print_rows(rows, fmt)


__all__ = ["compare_cmd", "report_cmd", "runs_cmd"]
