"""Learning curves of a training run (``navkit plot training DIR``), read from its logs only.

The x axis is environment steps, counted across the stages in the order they ran: the
teacher's demonstrations, the DAgger rounds' collections (the CNN is fitted on the
demonstrations, so its epochs sit at the demonstrations' count) and the PPO iterations of
each kind; the A1 stages (``a1-rd``, ``a1-rc``), trained from scratch, count from 0. Four
panels:

- success: the selection trials (lobby, 35 pedestrians, MHT; markers) of every stage, and the
  legs driven while training (lines: the teacher's demonstrations, the learner's legs in
  DAgger rounds, PPO's rollout legs);
- collision: the selection trials' pedestrian and static collision rates, PPO's rollouts;
- return per leg: PPO's rollouts (the imitation stages have no reward);
- speed [m/s]: the selection trials' mean speed and PPO's mean commanded speed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def _lines(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _summary(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.exists() else {}


def training_curves(out: Path) -> dict[str, dict[str, list[tuple[float, float]]]]:
    """Per series name, per panel, the (environment steps, value) points of a run in ``out``.
    Raises ValueError when ``out`` holds no stage of a run."""
    out = Path(out)
    curves: dict[str, dict[str, list[tuple[float, float]]]] = {}

    def add(series: str, panel: str, x: float, y: Any) -> None:
        if y is not None:
            curves.setdefault(series, {}).setdefault(panel, []).append((float(x), float(y)))

    demos = _summary(out / "demos" / "summary.json")
    if not demos and not any((out / s).exists() for s in ("cnn", "a1-rd", "a1-rc")):
        raise ValueError(f"{out} holds no training stage (no demos/summary.json, no a1-rd or "
                         "a1-rc folder): pass the --out folder of navkit train")
    steps = float(demos.get("samples", 0))
    add("teacher (rvo) legs", "success", steps, demos.get("teacher_success"))
    for rec in _lines(out / "cnn" / "log.jsonl"):
        if rec.get("event") == "select":
            add("cnn selection", "success", steps, rec["success"])
            add("cnn selection", "collision pedestrian", steps, rec["collision_pedestrian"])
            add("cnn selection", "collision static", steps, rec["collision_static"])
            add("cnn selection", "speed", steps, rec.get("speed_mps"))
    for rec in _lines(out / "dagger" / "log.jsonl"):
        if rec.get("event") != "round":
            continue
        steps = float(rec["samples_total"])
        s = rec["score"]
        add("dagger selection", "success", steps, s["success"])
        add("dagger selection", "collision pedestrian", steps, s["collision_pedestrian"])
        add("dagger selection", "collision static", steps, s["collision_static"])
        add("dagger selection", "speed", steps, s.get("speed_mps"))
        add("dagger learner legs", "success", steps, rec.get("learner_success_collecting"))
    for kind, base in (("drlvo", steps), ("drl", steps), ("a1-rd", 0.0), ("a1-rc", 0.0)):
        for rec in _lines(out / kind / "log.jsonl"):
            x = base + float(rec.get("steps", 0))
            if rec.get("event") == "iteration":
                add(f"{kind} rollouts", "success", x, rec.get("success"))
                add(f"{kind} rollouts", "collision", x, rec.get("collision"))
                add(f"{kind} rollouts", "return", x, rec.get("return_per_leg"))
                add(f"{kind} rollouts", "speed", x, rec.get("speed_mps"))
            elif rec.get("event") == "select" and "collision_pedestrian" in rec:
                add(f"{kind} selection", "success", x, rec["success"])
                add(f"{kind} selection", "collision pedestrian", x,
                    rec["collision_pedestrian"])
                add(f"{kind} selection", "collision static", x, rec["collision_static"])
                add(f"{kind} selection", "speed", x, rec.get("speed_mps"))
    return curves


def plot_training(out: Path, path: Path) -> Path:
    """Draw the curves of :func:`training_curves` into ``path`` (PNG, PDF or SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = training_curves(out)
    panels = [("success", ["success"], "success rate"),
              ("collision", ["collision", "collision pedestrian", "collision static"],
               "collision rate"),
              ("return", ["return"], "return per leg"),
              ("speed", ["speed"], "speed [m/s]")]
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True)
    styles = {"collision pedestrian": "-", "collision static": ":"}
    colours = plt.get_cmap("tab10")
    names = sorted(curves)
    for ax, (title, keys, ylabel) in zip(axes.ravel(), panels, strict=True):
        for i, name in enumerate(names):
            for key in keys:
                pts = sorted(curves[name].get(key, []))
                if not pts:
                    continue
                xs, ys = zip(*pts, strict=True)
                marker = "o" if "selection" in name or len(set(xs)) == 1 else None
                line = "none" if len(set(xs)) == 1 else styles.get(key, "-")
                label = name if key == keys[0] or len(keys) == 1 else f"{name} ({key[10:]})"
                ax.plot(xs, ys, linestyle=line, marker=marker, markersize=4,
                        color=colours(i % 10), label=label, linewidth=1.2)
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("environment steps")
    handles, labels = [], []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(f"training run {Path(out).name}: selection trials at lobby 35 (MHT), "
                 "training legs")
    fig.tight_layout(rect=(0, 0.16, 1, 0.96))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["plot_training", "training_curves"]
