"""Velocity histograms like the DRL-VO paper's Fig. 6.

Xie & Dames (T-RO 2023, Fig. 6) compare how the planners drive in the lobby with 35
pedestrians: the share of commands per linear velocity bin of 0.1 m/s, and per bin of 0.25 of
the normalised turn rate ``|w| / w_max``, each planner's bars side by side.

The commands are read from the stored step logs: at each decision step, the command the
planner gave (clipped to the robot's limits). Percentages are of all such commands of a run's
complete trials.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

V_BIN = 0.1
W_BIN = 0.25


def velocity_edges(v_max: float, v_min: float = 0.0, width: float = V_BIN) -> np.ndarray:
    """Bin edges [m/s] from ``v_min`` (rounded down to a bin) to ``v_max`` (rounded up)."""
    lo = math.floor(round(v_min / width, 9)) * width
    n = max(1, math.ceil(round((v_max - lo) / width, 9)))
    return np.round(lo + width * np.arange(n + 1), 10)


def turn_edges(width: float = W_BIN) -> np.ndarray:
    """Bin edges of ``|w| / w_max`` in [0, 1]."""
    n = max(1, math.ceil(round(1.0 / width, 9)))
    return np.round(width * np.arange(n + 1), 10)


def command_histograms(v: np.ndarray, w: np.ndarray, v_max: float, w_max: float,
                       v_min: float = 0.0) -> dict[str, np.ndarray]:
    """Percentages of commands per bin: ``v_edges``, ``v_percent``, ``w_edges``,
    ``w_percent``. The last bin of each includes its right edge (``v = v_max``,
    ``|w| = w_max``); values beyond the edges are clipped into the outer bins."""
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    ok = np.isfinite(v) & np.isfinite(w)
    v, w = v[ok], w[ok]
    ve = velocity_edges(v_max, v_min)
    we = turn_edges()
    vn = np.clip(v, ve[0], ve[-1])
    wn = np.clip(np.abs(w) / w_max, 0.0, 1.0) if w_max > 0 else np.zeros_like(w)
    # values a rounding error below an edge (0.3 stored as float32 0.29999998) count in the
    # bin that starts at that edge
    vh = np.histogram(np.minimum(vn + 1e-6, ve[-1]), ve)[0]
    wh = np.histogram(np.minimum(wn + 1e-6, we[-1]), we)[0]
    n = max(int(v.size), 1)
    return {"v_edges": ve, "v_percent": 100.0 * vh / n, "w_edges": we,
            "w_percent": 100.0 * wh / n, "count": np.array([v.size])}


def run_commands(store: Any, run_id: str) -> tuple[np.ndarray, np.ndarray]:
    """The (v, w) commands of every decision of a stored run's complete trials."""
    vs, ws = [], []
    for _, _, log in store.step_logs(run_id):
        if "decision_ms" not in log:
            continue
        d = np.isfinite(log["decision_ms"])
        vs.append(log["v_cmd"][d])
        ws.append(log["w_cmd"][d])
    if not vs:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(vs).astype(float), np.concatenate(ws).astype(float)


PERCEPTION_NAMES = {"mht": "MHT tracking", "gnn": "GNN tracking",
                    "ground-truth": "ground-truth tracks"}


def histogram_title(configs: Sequence[Any]) -> str:
    """What the histograms show: world, crowd size and perception of the runs (each value
    once; several are listed), e.g. ``lobby, 35 pedestrians, MHT tracking: commands per
    velocity bin``."""
    def values(key: str) -> list[Any]:
        return list(dict.fromkeys(getattr(c, key) for c in configs))

    worlds, peds, modes = values("world"), values("peds"), values("perception")
    n = "/".join(str(p) for p in peds)
    parts = [", ".join(str(w) for w in worlds) or "no runs",
             f"{n} pedestrian{'' if peds == [1] else 's'}",
             " / ".join(PERCEPTION_NAMES.get(m, m) for m in modes)]
    return ", ".join(parts) + ": commands per velocity bin"


def _edges(series: Mapping[str, Mapping[str, np.ndarray]], key: str) -> np.ndarray:
    return max((s[f"{key}_edges"] for s in series.values()), key=len) if series \
        else np.array([0.0, 1.0])


def _ticks(ax: Any, edges: np.ndarray, show: bool = True) -> None:
    nb = len(edges) - 1
    ax.set_xticks(np.arange(nb))
    ax.set_xticklabels([f"{edges[j]:g}-{edges[j + 1]:g}" for j in range(nb)] if show else [],
                       rotation=30 if nb > 6 else 0, fontsize=8)


AXES = (("v", "linear velocity v [m/s]"), ("w", "normalised turn rate |w| / w_max"))


def save_histograms(series: Mapping[str, Mapping[str, np.ndarray]], out: Path,
                    title: str = "", layout: str = "grouped") -> None:
    """Draw :func:`command_histograms` results into ``out``: ``grouped``, one chart per
    quantity with a bar per label in each bin; ``panels``, one row of panels per label (the
    paper's Fig. 6 layout), the same axes in every row."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if layout == "panels":
        _save_panels(plt, series, out, title)
        return
    if layout != "grouped":
        raise ValueError(f"unknown histogram layout {layout!r}; choose grouped or panels")
    labels = list(series)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    k = max(len(labels), 1)
    # distinct colours for up to 20 labels (the default cycle repeats after 10)
    palette = plt.get_cmap("tab10" if k <= 10 else "tab20")
    for ax, (key, xlabel) in zip(axes, AXES, strict=True):
        edges = _edges(series, key)
        x = np.arange(len(edges) - 1)
        width = 0.8 / k
        for i, lab in enumerate(labels):
            pct = series[lab][f"{key}_percent"]
            ax.bar(x[:len(pct)] - 0.4 + width * (i + 0.5), pct, width, label=lab,
                   color=palette(i % palette.N))
        _ticks(ax, edges)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("commands [%]")
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def _save_panels(plt: Any, series: Mapping[str, Mapping[str, np.ndarray]], out: Path,
                 title: str) -> None:
    labels = list(series) or ["(no runs)"]
    n = len(labels)
    fig, axes = plt.subplots(n, 2, figsize=(10, 0.4 + 1.55 * n), sharex="col", sharey=True,
                             squeeze=False)
    palette = plt.get_cmap("tab10" if n <= 10 else "tab20")
    for col, (key, xlabel) in enumerate(AXES):
        edges = _edges(series, key)
        for row, lab in enumerate(labels):
            ax = axes[row][col]
            if lab in series:
                pct = series[lab][f"{key}_percent"]
                ax.bar(np.arange(len(pct)), pct, 0.8, color=palette(row % palette.N))
            _ticks(ax, edges, show=row == n - 1)
            ax.grid(axis="y", alpha=0.3)
            if col == 0:
                ax.set_ylabel(f"{lab}\n[%]", fontsize=8)
            if row == n - 1:
                ax.set_xlabel(xlabel)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def histogram_series(store: Any, run_ids: Sequence[str]) -> dict[str, dict[str, np.ndarray]]:
    """One labelled histogram per run (label: the planner, with crowd size, world or
    perception added where the runs differ in them)."""
    from navkit.eval.runner import summarize
    from navkit.report.tables import column_labels

    rows = [summarize(store, r) for r in run_ids]
    labels = column_labels(rows)
    for key in ("peds", "world"):
        if len({r[key] for r in rows}) > 1:
            labels = [f"{lab} {key}={r[key]}" for lab, r in zip(labels, rows, strict=True)]
    out: dict[str, dict[str, np.ndarray]] = {}
    for lab, run_id in zip(labels, run_ids, strict=True):
        legs = store.legs(run_id)
        v_max = next((lg["robot_v_max"] for lg in legs if lg.get("robot_v_max")), 0.5)
        w_max = next((lg["robot_w_max"] for lg in legs if lg.get("robot_w_max")), 2.0)
        v_min = next((lg["robot_v_min"] for lg in legs if "robot_v_min" in lg), 0.0)
        v, w = run_commands(store, run_id)
        out[lab] = command_histograms(v, w, v_max, w_max, v_min or 0.0)
    return out


__all__ = ["command_histograms", "histogram_series", "histogram_title", "run_commands",
           "save_histograms", "turn_edges", "velocity_edges"]
