"""Helpers shared by the CLI commands: error reporting and output formats."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from navkit.scenario import ScenarioError

T = TypeVar("T")


def fail(lines: list[str], code: int = 2) -> None:
    """Print each line to stderr as ``error: ...`` and exit with ``code``."""
    for line in lines:
        typer.echo(f"error: {line}", err=True)
    raise typer.Exit(code)


def guarded(fn: Callable[[], T]) -> T:
    """Run ``fn``; a scenario or input problem becomes a clear message, never a traceback."""
    try:
        return fn()
    except ScenarioError as exc:
        fail([f"{exc.source}: {p}" for p in exc.problems])
    except (ValueError, LookupError) as exc:
        fail([str(exc).strip("'\"")])
    raise AssertionError("unreachable")


def print_rows(rows: list[dict[str, Any]], fmt: str) -> None:
    """Print rows as an aligned table, JSON (a list, stdout only), CSV or a Markdown
    table (``md``)."""
    if fmt == "json":
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
        return
    if not rows:
        typer.echo("(no rows)")
        return
    cols = list(rows[0])
    if fmt == "csv":
        typer.echo(",".join(cols))
        for r in rows:
            typer.echo(",".join(str(r[c]) for c in cols))
        return
    if fmt == "md":
        typer.echo("| " + " | ".join(cols) + " |")
        typer.echo("|" + "---|" * len(cols))
        for r in rows:
            typer.echo("| " + " | ".join(str(r[c]) for c in cols) + " |")
        return
    cells = [[str(r[c]) for c in cols] for r in rows]
    widths = [max(len(c), *(len(row[k]) for row in cells)) for k, c in enumerate(cols)]
    typer.echo("  ".join(c.rjust(w) for c, w in zip(cols, widths, strict=True)))
    for row in cells:
        typer.echo("  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)))
