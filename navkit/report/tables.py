"""Result tables laid out like the DRL-VO paper's Tables II-IV, in Markdown, LaTeX or CSV.

Worlds and crowd sizes go down, planners across; each (world, crowd size) block has one line
per metric (by default the paper's four: success rate, average time, average path length,
average speed), after a line giving each column's trials and legs; each cell the value with
its 95% interval. The best value of a line is bold (highest success rate and speed, lowest
time and length). The input is the rows of :func:`navkit.eval.runner.summarize`; nothing here
runs a simulation.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

#: metric key -> (label, unit, digits, better: "max" | "min" | None)
METRICS: dict[str, tuple[str, str, int, str | None]] = {
    "success_rate": ("success rate", "", 2, "max"),
    "avg_time_s": ("average time", "s", 2, "min"),
    "avg_length_m": ("average length", "m", 2, "min"),
    "avg_speed_mps": ("average speed", "m/s", 2, "max"),
    "collision_rate": ("collision rate", "", 2, "min"),
    "collision_ped_rate": ("pedestrian collision rate", "", 2, "min"),
    "collision_static_rate": ("static collision rate", "", 2, "min"),
    "collision_struck_rate": ("struck by a pedestrian", "", 2, "min"),
    "timeout_rate": ("timeout rate", "", 2, "min"),
    "min_ped_dist_m": ("min. pedestrian distance", "m", 2, "max"),
    "time_personal_s": ("time in personal space", "s", 2, "min"),
    "min_ttc_s": ("min. time to collision", "s", 2, "max"),
    "path_irregularity_radpm": ("path irregularity", "rad/m", 2, "min"),
    "linear_jerk_mps3": ("linear jerk", "m/s^3", 1, "min"),
    "angular_jerk_radps3": ("angular jerk", "rad/s^3", 1, "min"),
    "decision_ms_mean": ("decision time", "ms", 2, "min"),
    "decision_ms_p99": ("decision time p99", "ms", 2, "min"),
    "errors": ("legs ended in error", "", 0, None),
}
PAPER_METRICS = ("success_rate", "avg_time_s", "avg_length_m", "avg_speed_mps")


def column_labels(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """One column label per row: the planner (with its non-default parameters, the row's
    ``label``), plus the perception mode when the rows mix modes, plus the run id when that
    is still ambiguous."""
    mixed = len({r.get("perception") for r in rows}) > 1
    names = [str(r.get("label") or r["planner"]) for r in rows]
    labels = [f"{n} ({r['perception']})" if mixed else n for n, r in zip(names, rows,
                                                                          strict=True)]
    seen: dict[tuple[str, str, int], int] = {}
    for i, r in enumerate(rows):
        key = (labels[i], str(r["world"]), int(r["peds"]))
        seen[key] = seen.get(key, 0) + 1
    out = []
    for i, r in enumerate(rows):
        key = (labels[i], str(r["world"]), int(r["peds"]))
        out.append(f"{labels[i]} [{r['run_id'][:6]}]" if seen[key] > 1 else labels[i])
    return out


def _grid(rows: Sequence[Mapping[str, Any]]):
    labels = column_labels(rows)
    columns: list[str] = []
    for lab in labels:
        if lab not in columns:
            columns.append(lab)
    blocks: list[tuple[str, int]] = []
    cell: dict[tuple[str, int, str], Mapping[str, Any]] = {}
    for lab, r in zip(labels, rows, strict=True):
        b = (str(r["world"]), int(r["peds"]))
        if b not in blocks:
            blocks.append(b)
        cell[(b[0], b[1], lab)] = r
    return columns, blocks, cell


def _fmt(x: Any, digits: int) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{float(x):.{digits}f}"


def _best(values: list[float | None], better: str | None) -> float | None:
    vals = [v for v in values if v is not None]
    if not vals or better is None or len(vals) < 2:
        return None
    return max(vals) if better == "max" else min(vals)


def _cells(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], ci: bool,
           bold: tuple[str, str]):
    columns, blocks, cell = _grid(rows)
    lines = []
    sized = any("trials" in r and "legs" in r for r in rows)
    for world, peds in blocks:
        if sized:  # the sample behind each column
            lines.append((world, peds, "trials / legs",
                          [_size(cell.get((world, peds, c))) for c in columns]))
        for m in metrics:
            label, unit, digits, better = METRICS.get(m, (m, "", 3, None))
            vals = [cell.get((world, peds, c), {}).get(m) for c in columns]
            best = _best([None if v is None else round(float(v), digits) for v in vals],
                         better)
            texts = []
            for c, v in zip(columns, vals, strict=True):
                r = cell.get((world, peds, c))
                if r is None:
                    texts.append("")
                    continue
                t = _fmt(v, digits)
                if v is not None and best is not None and round(float(v), digits) == best:
                    t = f"{bold[0]}{t}{bold[1]}"
                lo, hi = r.get(f"{_ci_base(m)}_ci_low"), r.get(f"{_ci_base(m)}_ci_high")
                if ci and lo is not None and hi is not None and v is not None:
                    t += f" [{_fmt(lo, digits)}, {_fmt(hi, digits)}]"
                texts.append(t)
            name = f"{label} [{unit}]" if unit else label
            lines.append((world, peds, name, texts))
    return columns, lines


def _size(r: Mapping[str, Any] | None) -> str:
    return "" if r is None else f"{r.get('trials', '-')} / {r.get('legs', '-')}"


def _ci_base(metric: str) -> str:
    return metric[:-5] if metric.endswith("_rate") else metric


def markdown_table(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str] = PAPER_METRICS,
                   ci: bool = True) -> str:
    """A Markdown table (see the module docstring)."""
    columns, lines = _cells(rows, metrics, ci, ("**", "**"))
    out = ["| world | peds | metric | " + " | ".join(columns) + " |",
           "|---|---:|---|" + "---:|" * len(columns)]
    last = None
    for world, peds, name, texts in lines:
        w, p = (world, str(peds)) if (world, peds) != last else ("", "")
        last = (world, peds)
        out.append(f"| {w} | {p} | {name} | " + " | ".join(texts) + " |")
    return "\n".join(out) + "\n"


def _tex(s: str) -> str:
    return (s.replace("\\", r"\textbackslash{}").replace("_", r"\_").replace("%", r"\%")
            .replace("&", r"\&").replace("#", r"\#").replace("^3", r"$^3$"))


def latex_table(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str] = PAPER_METRICS,
                ci: bool = True, caption: str = "") -> str:
    """A LaTeX ``table`` with a booktabs ``tabular`` (see the module docstring)."""
    columns, lines = _cells(rows, metrics, ci, ("\\textbf{", "}"))
    spec = "llll" + "r" * (len(columns) - 1)
    out = ["\\begin{table}[t]", "\\centering"]
    if caption:
        out.append(f"\\caption{{{_tex(caption)}}}")
    out += [f"\\begin{{tabular}}{{{spec[:3 + len(columns)]}}}", "\\toprule",
            "World & Peds & Metric & " + " & ".join(_tex(c) for c in columns) + " \\\\",
            "\\midrule"]
    last = None
    for world, peds, name, texts in lines:
        if last is not None and (world, peds) != last:
            out.append("\\midrule")
        w, p = (_tex(world), str(peds)) if (world, peds) != last else ("", "")
        last = (world, peds)
        cells = [t.replace("[", "{\\scriptsize [").replace("]", "]}") if "[" in t else t
                 for t in texts]
        out.append(f"{w} & {p} & {_tex(name)} & " + " & ".join(cells) + " \\\\")
    out += ["\\bottomrule", "\\end{tabular}", "\\end{table}"]
    return "\n".join(out) + "\n"


def csv_table(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str] = PAPER_METRICS) -> str:
    """Long-form CSV: one line per (world, peds, planner, metric) with value and interval."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    sized = any("trials" in r and "legs" in r for r in rows)  # the sample behind a value
    w.writerow(["world", "peds", "planner", "perception", "run_id", "metric", "value",
                "ci_low", "ci_high"] + (["trials", "legs"] if sized else []))
    for lab, r in zip(column_labels(rows), rows, strict=True):
        for m in metrics:
            base = _ci_base(m)
            w.writerow([r["world"], r["peds"], lab, r.get("perception", ""), r["run_id"], m,
                        _blank(r.get(m)), _blank(r.get(f"{base}_ci_low")),
                        _blank(r.get(f"{base}_ci_high"))]
                       + ([r.get("trials", ""), r.get("legs", "")] if sized else []))
    return buf.getvalue()


def _blank(x: Any) -> str:
    return "" if x is None else repr(float(x)) if isinstance(x, float) else str(x)


def render_table(rows: Sequence[Mapping[str, Any]], fmt: str,
                 metrics: Sequence[str] = PAPER_METRICS, caption: str = "") -> str:
    """``fmt`` one of md, latex, csv. When a run has legs that ended in error, an ``errors``
    line is added (such a run is never shown as a plain result)."""
    if "errors" not in metrics and any(r.get("errors") for r in rows):
        metrics = (*metrics, "errors")
    if fmt in ("md", "markdown"):
        return markdown_table(rows, metrics)
    if fmt in ("latex", "tex"):
        return latex_table(rows, metrics, caption=caption)
    if fmt == "csv":
        return csv_table(rows, metrics)
    raise ValueError(f"unknown table format {fmt!r}; choose md, latex or csv")


__all__ = ["METRICS", "PAPER_METRICS", "column_labels", "csv_table", "latex_table",
           "markdown_table", "render_table"]
