"""Animating one leg of a stored run: map, pedestrians with velocity arrows, tracks, lidar,
global path, sub-goal and the planner's debug payload (its predicted trajectory).

The store keeps the robot's path but not every pedestrian of every step, so a leg is
animated by simulating its trial again from the stored configuration and world up to that
leg. The
protocol is deterministic, so the replay is the stored leg; the replayed outcome is checked
against the stored one and a difference (possible only for ``--realtime`` runs) is reported.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: progress of a render, called as ``(stage, done, total)``: stage ``"legs"`` while the trial
#: is replayed up to the rendered leg (legs simulated of the leg's number + 1), then
#: ``"frames"`` while the animation is drawn (frames drawn of the frames of the leg)
Progress = Callable[[str, int, int], None]


@dataclass
class Frame:
    time: float
    robot: np.ndarray          # (3,) true pose
    peds: np.ndarray           # (N, 2)
    ped_vel: np.ndarray        # (N, 2)
    scan_xy: np.ndarray        # (M, 2) world frame
    tracks: np.ndarray         # (T, 4) x, y, vx, vy world frame
    path: np.ndarray           # (K, 2)
    subgoal: np.ndarray        # (2,)
    goal: np.ndarray           # (2,)
    predicted: np.ndarray      # (P, 2) the planner's predicted trajectory, world frame
    v: float
    w: float
    contact: bool
    info: str


def _odom_to_world(pts: np.ndarray, odom: np.ndarray, true: np.ndarray) -> np.ndarray:
    if pts.size == 0 or np.array_equal(odom, true):
        return pts
    # odometry frame -> robot frame (odom pose) -> world (true pose)
    c, s = math.cos(odom[2]), math.sin(odom[2])
    d = pts - odom[:2]
    rx, ry = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    c2, s2 = math.cos(true[2]), math.sin(true[2])
    return np.stack([true[0] + c2 * rx - s2 * ry, true[1] + s2 * rx + c2 * ry], axis=1)


def _robot_to_world(pts: np.ndarray, pose: np.ndarray) -> np.ndarray:
    if pts is None or len(pts) == 0:
        return np.zeros((0, 2))
    p = np.asarray(pts, dtype=float).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.stack([pose[0] + c * p[:, 0] - s * p[:, 1], pose[1] + s * p[:, 0] + c * p[:, 1]],
                    axis=1)


def record_leg(config: Any, scenario_json: str, trial: int, leg: int,
               every: int = 1, progress: Progress | None = None) -> tuple[list[Frame], str]:
    """Simulate trial ``trial`` up to leg ``leg``; the frames of that leg and its outcome.

    ``progress`` is told of each leg simulated (stage ``"legs"``, of ``leg + 1``)."""
    from navkit.eval.protocol import StepView, run_trial
    from navkit.eval.task import TrialTask

    frames: list[Frame] = []
    count = [0]

    def observe(view: StepView) -> None:
        if view.leg != leg:
            return
        count[0] += 1
        if (count[0] - 1) % every and view.outcome is None:
            return
        s = view.snap
        true = s.robot_pose
        odom = s.odom_pose
        ang = true[2] + s.scan_angle_min + s.scan_angle_increment * np.arange(len(s.scan))
        ok = np.isfinite(s.scan)
        scan_xy = np.c_[true[0] + s.scan[ok] * np.cos(ang[ok]),
                        true[1] + s.scan[ok] * np.sin(ang[ok])]
        tr = view.tracks_odom
        if len(tr):
            tp = _odom_to_world(np.asarray(tr.positions), odom, true)
            dth = float(true[2] - odom[2])
            c, sn = math.cos(dth), math.sin(dth)
            tv = np.asarray(tr.velocities)
            tv = np.stack([c * tv[:, 0] - sn * tv[:, 1], sn * tv[:, 0] + c * tv[:, 1]], axis=1)
            tracks = np.c_[tp, tv]
        else:
            tracks = np.zeros((0, 4))
        cmd = view.command
        debug = getattr(cmd, "debug", None)
        traj = getattr(debug, "trajectory", None) if debug is not None else None
        predicted = _robot_to_world(traj, true) if traj is not None else np.zeros((0, 2))
        info_parts = []
        if debug is not None:
            if getattr(debug, "fallback", None):
                info_parts.append(f"fallback: {debug.fallback}")
            for k, val in list(getattr(debug, "info", {}).items())[:3]:
                try:
                    info_parts.append(f"{k}={float(val):.3g}")
                except (TypeError, ValueError):
                    pass
        frames.append(Frame(
            s.time, true.copy(), s.ped_positions.copy(), s.ped_velocities.copy(), scan_xy,
            tracks, _odom_to_world(np.asarray(view.path), odom, true),
            _odom_to_world(np.asarray(view.subgoal).reshape(1, 2), odom, true)[0],
            np.asarray(view.goal, dtype=float), predicted,
            float(getattr(cmd, "v", 0.0) or 0.0), float(getattr(cmd, "w", 0.0) or 0.0),
            bool(s.in_contact), "  ".join(info_parts)))

    on_leg = None if progress is None else (lambda lg: progress("legs", lg.leg + 1, leg + 1))
    res = run_trial(TrialTask(config, scenario_json, trial), on_leg=on_leg, observer=observe,
                    stop_after_leg=leg)
    outcome = next((lg.outcome for lg in res.legs if lg.leg == leg), "aborted")
    return frames, outcome


def _cropped_axes(plt: Any, view: tuple[float, float, float, float],
                  width_in: float = 6.0) -> tuple[Any, Any]:
    """A figure whose axes have the shape of ``view`` (x0, y0, x1, y1) [m] at equal scale,
    with margins for the labels, a two-line title and a legend on the right [inches]."""
    w, h = view[2] - view[0], view[3] - view[1]
    ax_w = width_in
    ax_h = ax_w * h / max(w, 1e-6)
    if ax_h > 8.0 or ax_h < 2.5:
        ax_h = min(max(ax_h, 2.5), 8.0)
        ax_w = ax_h * w / max(h, 1e-6)
    left, right, bottom, top = 0.6, 1.6, 0.5, 0.55
    fw, fh = left + ax_w + right, bottom + ax_h + top
    fig = plt.figure(figsize=(fw, fh))
    ax = fig.add_axes((left / fw, bottom / fh, ax_w / fw, ax_h / fh))
    return fig, ax


def save_leg_animation(static_map: Any, frames: list[Frame], robot_radius: float,
                       ped_radius: float, out: Path, fps: int = 10, title: str = "",
                       progress: Progress | None = None) -> None:
    """Write the frames as a GIF (Pillow) or MP4 (needs ffmpeg on PATH); radii [m], ``fps``
    [frames/s]. ``progress`` is told of each frame drawn (stage ``"frames"``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    from navkit.report.drawing import draw_map

    out = Path(out)
    if out.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError("writing .mp4 needs ffmpeg on PATH; install it or write a .gif")
    if not frames:
        raise ValueError("no frames to animate")
    x0, y0, x1, y1 = static_map.bounds
    goal = frames[0].goal
    margin = 4.0
    xs = np.concatenate([[f.robot[0] for f in frames], [goal[0]]])
    ys = np.concatenate([[f.robot[1] for f in frames], [goal[1]]])
    # the part of the world the leg covers, and a figure of its shape (no white margins),
    # with room on the right for the legend
    view = (max(x0 - 0.5, xs.min() - margin), max(y0 - 0.5, ys.min() - margin),
            min(x1 + 0.5, xs.max() + margin), min(y1 + 0.5, ys.max() + margin))
    fig, ax = _cropped_axes(plt, view)
    draw_map(ax, static_map)
    (path_line,) = ax.plot([], [], ":", color="tab:blue", lw=1.2, label="global path")
    (pred_line,) = ax.plot([], [], "-", color="tab:cyan", lw=1.5, label="planner prediction")
    scan_pts = ax.scatter([], [], s=1, color="tab:red", alpha=0.5, label="lidar")
    (sub_pt,) = ax.plot([], [], "D", color="tab:blue", ms=5, label="sub-goal")
    ax.plot([goal[0]], [goal[1]], "*", color="gold", mec="k", ms=14, zorder=5, label="goal")
    robot = Circle((0, 0), robot_radius, color="tab:blue", zorder=4)
    ax.add_patch(robot)
    (heading,) = ax.plot([], [], "w-", lw=1.5, zorder=5)
    peds = PatchCollection([], facecolor="tab:orange", alpha=0.75, zorder=3)
    ax.add_collection(peds)
    (trk_pts,) = ax.plot([], [], "s", mfc="none", mec="tab:green", ms=7, mew=1.2,
                         label="tracks")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=7)
    label = ax.set_title(title, fontsize=8)
    ax.set_xlim(view[0], view[2])
    ax.set_ylim(view[1], view[3])

    arrows: list[Any] = []

    def draw_arrows(xy: np.ndarray, uv: np.ndarray, color: str) -> None:
        # the number of arrows changes from frame to frame: a new quiver each time
        if len(xy):
            arrows.append(ax.quiver(xy[:, 0], xy[:, 1], uv[:, 0], uv[:, 1], angles="xy",
                                    scale_units="xy", scale=1, width=0.003, color=color))

    def update(k: int):
        f = frames[k]
        x, y, th = f.robot
        robot.center = (x, y)
        robot.set_color("tab:red" if f.contact else "tab:blue")
        heading.set_data([x, x + robot_radius * np.cos(th)], [y, y + robot_radius * np.sin(th)])
        scan_pts.set_offsets(f.scan_xy if len(f.scan_xy) else np.zeros((0, 2)))
        path_line.set_data(f.path[:, 0], f.path[:, 1])
        pred_line.set_data(f.predicted[:, 0], f.predicted[:, 1]) if len(f.predicted) else \
            pred_line.set_data([], [])
        sub_pt.set_data([f.subgoal[0]], [f.subgoal[1]])
        peds.set_paths([Circle(tuple(p), ped_radius) for p in f.peds])
        while arrows:
            arrows.pop().remove()
        draw_arrows(f.peds, f.ped_vel, "tab:brown")
        trk_pts.set_data(f.tracks[:, 0], f.tracks[:, 1])
        draw_arrows(f.tracks[:, :2], f.tracks[:, 2:], "tab:green")
        text = f"{title}\nt = {f.time:5.1f} s  v = {f.v:.2f} m/s  w = {f.w:+.2f} rad/s"
        if f.contact:
            text += "  CONTACT"
        if f.info:
            text += f"  {f.info}"
        label.set_text(text)
        return [robot, heading, scan_pts, path_line, pred_line, sub_pt, peds, trk_pts, label,
                *arrows]

    anim = FuncAnimation(fig, update, frames=len(frames), blit=False)
    writer = FFMpegWriter(fps=fps) if out.suffix.lower() == ".mp4" else PillowWriter(fps=fps)
    drawn = None if progress is None else (lambda k, n: progress("frames", k + 1, n))
    anim.save(str(out), writer=writer, dpi=80, progress_callback=drawn)
    plt.close(fig)


def render_stored_leg(store: Any, run_id: str, trial: int, leg: int, out: Path,
                      every: int = 2, progress: Progress | None = None) -> dict[str, Any]:
    """Replay and animate one stored leg, drawing every ``every``-th step; returns frames,
    replayed and stored outcomes. ``progress`` follows the replay, then the drawing."""
    from navkit.eval.config import scenario_digest
    from navkit.scenario import Scenario
    from navkit.world.static_world import static_world

    cfg = store.config(run_id)
    if not 0 <= leg < cfg.goals:
        raise ValueError(f"--leg must lie in 0..{cfg.goals - 1} for run {run_id}")
    js = store.scenario_json(run_id)
    scenario: Scenario = Scenario.model_validate_json(js)
    if scenario_digest(scenario) != cfg.world_digest:
        raise ValueError(f"the world stored with run {run_id} does not match its "
                         "configuration; the store was modified")
    stored = next((lg for lg in store.legs(run_id, complete_only=False)
                   if lg["trial"] == trial and lg["leg"] == leg), None)
    frames, outcome = record_leg(cfg, js, trial, leg, every=every, progress=progress)
    sim_dt = scenario.sim.dt
    static_map = static_world(scenario)[0]
    title = (f"{cfg.planner} | {cfg.world} | {cfg.peds} peds | {cfg.perception} | "
             f"trial {trial} leg {leg}: {outcome}")
    save_leg_animation(static_map, frames, scenario.robot.radius, scenario.crowd.radius, out,
                       fps=max(1, round(1.0 / (sim_dt * every))), title=title,
                       progress=progress)
    return {"frames": len(frames), "outcome": outcome,
            "stored_outcome": stored["outcome"] if stored else None}


__all__ = ["Frame", "Progress", "record_leg", "render_stored_leg", "save_leg_animation"]
