"""Planner commands: ``navkit planners`` and ``navkit bench planners``."""

from __future__ import annotations

import typer

from navkit.cli.common import guarded, print_rows


def register(app: typer.Typer) -> None:
    """Add ``planners`` to ``app`` and ``planners`` to the ``bench`` group."""
    from navkit.cli.sim_cmds import bench_app

    app.command("planners")(planners)
    bench_app.command("planners")(bench_planners)


def planners(fmt: str = typer.Option("table", "--format", help="table | json | csv"),
             params: bool = typer.Option(False, "--params", help="list every parameter")) -> None:
    """List the planners: name, description, source paper, parameters."""
    import navkit.planners  # noqa: F401  (built-ins register on import)
    from navkit.planners.base import available_planners

    rows = []
    for info in available_planners():
        props = info["params"].get("properties", {})
        row = {"name": info["name"], "description": info["description"],
               "paper": info["paper"]}
        if params or fmt == "json":
            row["params"] = {k: {"default": v.get("default"), "description":
                                 v.get("description", "")} for k, v in props.items()}
        else:
            row["params"] = ", ".join(props)
        rows.append(row)
    if params and fmt == "table":
        for r in rows:
            typer.echo(f"{r['name']}: {r['description']} ({r['paper']})")
            for key, p in r["params"].items():
                typer.echo(f"    {key} = {p['default']!r}: {p['description']}")
        return
    print_rows(rows, fmt)


def bench_planners(
    planner: list[str] = typer.Option(
        ["pure-pursuit", "dwa", "vo", "rvo", "orca", "sfm", "mpc", "mpc:solver=osqp", "rpp",
         "mppi", "teb"],
        "--planner", "-p", help="planner names; NAME:key=value,... sets parameters"),
    steps: int = typer.Option(100, "--steps", min=5, help="decisions per repeat"),
    repeats: int = typer.Option(3, "--repeats", min=1),
    peds: int = typer.Option(35, "--peds", min=0, help="tracked pedestrians"),
    paired: bool = typer.Option(False, "--paired", help="replay the first planner's run with "
                                "every planner's decisions interleaved; CPU time as a ratio "
                                "to the first planner's"),
    fmt: str = typer.Option("table", "--format", help="table | json | csv"),
) -> None:
    """Decision time per planner (median, p99 [ms]) with 35 tracked pedestrians, one core."""
    import navkit.planners  # noqa: F401
    from navkit.planners.base import get_planner, parse_params
    from navkit.planners.bench import bench_paired, bench_planners

    run = bench_paired if paired else bench_planners

    specs = []
    for item in planner:
        name, _, assignments = item.partition(":")
        cls = guarded(lambda name=name: get_planner(name))
        pairs = [a for a in assignments.split(",") if a]
        values = guarded(lambda cls=cls, pairs=pairs: parse_params(cls, pairs))
        specs.append((name, values.model_dump(exclude_unset=True)))
    rows = guarded(lambda: run(specs, repeats=repeats, steps=steps, n_pedestrians=peds))
    for r in rows:
        for k, v in r.items():
            if isinstance(v, float):
                r[k] = round(v, 3)
    print_rows(rows, fmt)
