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
    except (ValueError, LookupError) as exc:  # a KeyError's text is its quoted key
        fail([str(exc).strip("'\"") if isinstance(exc, KeyError) else str(exc)])
    raise AssertionError("unreachable")


def format_rows(rows: list[dict[str, Any]], fmt: str) -> str:
    """Rows as text, newline-terminated: an aligned table, JSON (a list), CSV or a Markdown
    table (``md``)."""
    if fmt == "json":
        return json.dumps(rows, indent=2) + "\n"
    if not rows:
        return "(no rows)\n"
    cols = list(rows[0])
    cells = [[str(r[c]) for c in cols] for r in rows]
    if fmt == "csv":
        lines = [",".join(cols)] + [",".join(row) for row in cells]
    elif fmt == "md":
        lines = (["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
                 + ["| " + " | ".join(row) + " |" for row in cells])
    else:
        widths = [max(len(c), *(len(row[k]) for row in cells)) for k, c in enumerate(cols)]
        lines = ["  ".join(v.rjust(w) for v, w in zip(line, widths, strict=True))
                 for line in [cols] + cells]
    return "\n".join(lines) + "\n"


def print_text(text: str, fmt: str) -> None:
    """Print formatted rows (JSON on stdout alone)."""
    if fmt == "json":
        sys.stdout.write(text)
    else:
        typer.echo(text, nl=False)


def print_rows(rows: list[dict[str, Any]], fmt: str) -> None:
    """Print :func:`format_rows`."""
    print_text(format_rows(rows, fmt), fmt)
