"""``navkit reproduce``: every configuration of the DRL-VO paper's Tables II-IV and Fig. 6,
for every available planner, written up as a report folder beside the paper's numbers.

The folder holds ``README.md`` (one table per paper table: our planners' success rate,
average time, path length and speed with 95% intervals, then the paper's methods),
``fig6_histograms.png`` (lobby, 35 pedestrians) and ``trajectories_<planner>.png`` (trial 0 of
lobby with 35 pedestrians). Runs are stored as usual, so a second call reuses them.
"""

from __future__ import annotations

import datetime
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from navkit.eval.paper import FIGURE6, METHOD_NAMES, TABLES, paper_configurations, paper_rows

PAPER_KEYS = ("success_rate", "avg_time_s", "avg_length_m", "avg_speed_mps")
LABELS = {"success_rate": "success rate", "avg_time_s": "average time [s]",
          "avg_length_m": "average length [m]", "avg_speed_mps": "average speed [m/s]"}


def configurations(tables: Sequence[str] | None = None) -> list[tuple[str, int]]:
    """The (world, pedestrians) pairs of Tables II-IV (or of ``tables``), each once."""
    return paper_configurations(tables)


def available_planner_names() -> list[str]:
    """Every registered planner that can be constructed with its default parameters."""
    from navkit.eval.task import load_builtin_planners
    from navkit.planners.base import available_planners, get_planner

    load_builtin_planners()
    names = []
    for info in available_planners():
        try:
            get_planner(info["name"])().close()
        except Exception:  # noqa: BLE001 - needs weights, solvers, ...: not available
            continue
        names.append(info["name"])
    return names


def _cell(row: dict[str, Any] | None, key: str) -> str:
    if row is None or row.get(key) is None:
        return "-"
    v = float(row[key])
    base = key[:-5] if key.endswith("_rate") else key
    lo, hi = row.get(f"{base}_ci_low"), row.get(f"{base}_ci_high")
    if lo is None or hi is None:
        return f"{v:.2f}"
    return f"{v:.2f} [{float(lo):.2f}, {float(hi):.2f}]"


def comparison_table(ours: Sequence[dict[str, Any]], table: str) -> str:
    """Markdown: rows (world, peds, metric); our planners, then the paper's methods."""
    _, cfgs = TABLES[table]
    planners: list[str] = []
    for r in ours:
        if r["planner"] not in planners:
            planners.append(r["planner"])
    by = {(r["planner"], r["world"], r["peds"]): r for r in ours}
    paper = [p for p in paper_rows() if p["table"] == table]
    methods: list[str] = []
    for p in paper:
        if p["method"] not in methods:
            methods.append(p["method"])
    pby = {(p["method"], p["world"], p["peds"]): p for p in paper}
    head = ([f"{p} (navkit)" for p in planners] + [f"{m} (paper)" for m in methods])
    lines = ["| world | peds | metric | " + " | ".join(head) + " |",
             "|---|---:|---|" + "---:|" * len(head)]
    for world, n in cfgs:
        for i, key in enumerate(PAPER_KEYS):
            cells = [_cell(by.get((p, world, n)), key) for p in planners]
            for m in methods:
                v = pby.get((m, world, n), {}).get(key)
                cells.append("-" if v is None else f"{v:.2f}")
            w, pn = (world, str(n)) if i == 0 else ("", "")
            lines.append(f"| {w} | {pn} | {LABELS[key]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_report(store: Any, run_ids: Sequence[str], out: Path, quick: bool = False,
                 wall_s: float | None = None, tables: Sequence[str] | None = None
                 ) -> list[str]:
    """Write the report folder (every table, or ``tables``); returns the file names
    written."""
    from navkit.eval.runner import summarize
    from navkit.eval.store import navkit_version
    from navkit.report.histograms import histogram_series, save_histograms
    from navkit.report.trajectories import save_trajectories

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [summarize(store, r) for r in run_ids]
    rows = [r for r in rows if r["legs"]]
    files = []
    fig_runs = [r["run_id"] for r in rows if (r["world"], r["peds"]) == FIGURE6]
    if fig_runs:
        save_histograms(histogram_series(store, fig_runs), out / "fig6_histograms.png",
                        title="Fig. 6: commands per velocity bin, lobby, 35 pedestrians")
        files.append("fig6_histograms.png")
        for r in rows:
            if r["run_id"] in fig_runs:
                name = f"trajectories_{r['planner'].replace(':', '_').replace('/', '_')}.png"
                save_trajectories(store, r["run_id"], 0, out / name)
                files.append(name)
    cfg = store.config(rows[0]["run_id"]) if rows else None
    lines = [
        "# DRL-VO paper reproduction (navkit)", "",
        f"Generated {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')} by navkit "
        f"{navkit_version()}{' with --quick' if quick else ''}"
        + (f" in {wall_s:.0f} s." if wall_s is not None else "."), "",
        f"Per configuration: {rows[0]['trials'] if rows else 0} trial(s) x "
        f"{cfg.goals if cfg else 0} legs; perception {cfg.perception if cfg else '-'}; "
        "numbers in brackets are 95% intervals (Wilson for rates, bootstrap for means). "
        "Averages are over successful legs, as in the paper. The paper's columns are its "
        "published values (4 trials x 25 goals in Gazebo); '-' where it reports none.", "",
        "Paper method names and the navkit planners that implement them: "
        + ", ".join(f"{k} = `{v}`" for k, v in METHOD_NAMES.items()) + ".", "",
    ]
    for table, (title, _) in TABLES.items():
        if not tables or table in tables:
            lines += [f"## {title}", "", comparison_table(rows, table)]
    if "fig6_histograms.png" in files:
        lines += ["## Fig. 6: velocity histograms (lobby, 35 pedestrians)", "",
                  "![histograms](fig6_histograms.png)", ""]
        for f in files:
            if f.startswith("trajectories_"):
                lines += [f"![{f}]({f})", ""]
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
    files.insert(0, "README.md")
    return files


__all__ = ["available_planner_names", "comparison_table", "configurations", "write_report"]
