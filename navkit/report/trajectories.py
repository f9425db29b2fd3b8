"""The robot's driven paths of one stored trial drawn on the map, coloured by leg outcome."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

OUTCOME_COLORS = {"success": "tab:green", "collision": "tab:red", "timeout": "tab:orange",
                  "error": "tab:purple", "aborted": "0.6"}


def save_trajectories(store: Any, run_id: str, trial: int, out: Path) -> int:
    """Draw trial ``trial`` of run ``run_id`` into ``out``; returns the number of legs drawn.

    Each leg's path is a line in its outcome's colour from its start to its end (a cross where
    a collision ended it), the goals are numbered in sequence.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from navkit.report.drawing import draw_map
    from navkit.scenario import Scenario
    from navkit.world.static_world import static_world

    cfg = store.config(run_id)
    legs = [lg for lg in store.legs(run_id, complete_only=False) if lg["trial"] == trial]
    if not legs:
        raise ValueError(f"run {run_id} has no stored legs in trial {trial}")
    scenario: Scenario = store.scenario(run_id)
    static_map = static_world(scenario)[0]
    x0, y0, x1, y1 = static_map.bounds
    aspect = (y1 - y0) / max(x1 - x0, 1e-6)
    fig, ax = plt.subplots(figsize=(9, max(3.0, min(12.0, 9 * aspect + 1))))
    draw_map(ax, static_map)
    counts: dict[str, int] = {}
    for lg in legs:
        outcome = lg["outcome"]
        counts[outcome] = counts.get(outcome, 0) + 1
        log = store.step_log(run_id, trial, lg["leg"])
        color = OUTCOME_COLORS.get(outcome, "k")
        if log is not None and len(log["x"]):
            ax.plot(log["x"], log["y"], "-", color=color, lw=1.2, alpha=0.9)
            if lg.get("restarted"):
                ax.plot(log["x"][0], log["y"][0], "o", ms=4, mfc="none", color=color)
            if outcome == "collision":
                ax.plot(log["x"][-1], log["y"][-1], "x", ms=8, mew=2, color="tab:red")
        gx, gy = lg["goal_x"], lg["goal_y"]
        ax.plot(gx, gy, "o", ms=6, color="tab:blue", zorder=4)
        ax.annotate(str(lg["leg"]), (gx, gy), textcoords="offset points", xytext=(3, 3),
                    fontsize=7)
    handles = [Line2D([], [], color=OUTCOME_COLORS[k], label=f"{k} ({v})")
               for k, v in counts.items() if k in OUTCOME_COLORS]
    handles.append(Line2D([], [], marker="o", ls="", color="tab:blue", label="goals"))
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_title(f"{cfg.planner} on {cfg.world}, {cfg.peds} pedestrians, {cfg.perception}, "
                 f"trial {trial} (run {run_id})", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return len(legs)


def trial_paths(store: Any, run_id: str, trial: int) -> list[np.ndarray]:
    """The (K, 2) driven path of each stored leg of a trial, in leg order."""
    out = []
    for lg in store.legs(run_id, complete_only=False):
        if lg["trial"] != trial:
            continue
        log = store.step_log(run_id, trial, lg["leg"])
        out.append(np.zeros((0, 2)) if log is None else np.c_[log["x"], log["y"]])
    return out


__all__ = ["OUTCOME_COLORS", "save_trajectories", "trial_paths"]
