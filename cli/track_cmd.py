"""Perception commands: ``navkit track`` and ``navkit bench tracking``.

``register(app)`` adds ``track`` and joins ``bench_tracking_command`` to the ``bench`` group as
``navkit bench tracking``. Heavy imports stay inside the commands.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import typer

from navkit.cli.common import choose, fail, guarded, print_rows, world_name

#: Columns of the table output, in order: result key -> column heading (with its unit).
TABLE_COLUMNS = {"tracker": "tracker", "detector": "detector", "peds": "peds",
                 "mota": "mota", "motp": "motp_m", "id_switches": "id_switches",
                 "fragmentations": "fragmentations", "false_positives": "false_positives",
                 "misses": "misses", "ospa": "ospa_m", "velocity_rmse": "velocity_rmse_mps",
                 "frame_ms_median": "frame_ms_median", "frame_ms_p99": "frame_ms_p99"}


def register(app: typer.Typer) -> None:
    """Add ``track`` to ``app`` and ``tracking`` to the ``bench`` group."""
    from navkit.cli.sim_cmds import bench_app

    app.command("track")(track)
    bench_app.command("tracking")(bench_tracking_command)


def _names(values: list[str]) -> list[str]:
    """Tracker names from repeated and/or comma-separated options."""
    return [n.strip() for v in values for n in v.split(",") if n.strip()]


def _clean(row: dict[str, Any]) -> dict[str, Any]:
    """Round floats for display and turn NaN/inf into None (valid JSON)."""
    out = {}
    for key, value in row.items():
        if isinstance(value, float):
            value = round(value, 4) if math.isfinite(value) else None
        out[key] = value
    return out


def track(world: str = typer.Option("lobby", "--world", help="built-in world name or file"),
          peds: int | None = typer.Option(None, "--peds", min=0, help="crowd size"),
          tracker: str = typer.Option("mht", "--tracker", help="mht | gnn | ground-truth"),
          detector: str = typer.Option("camera", "--detector", help="camera | lidar"),
          compare: list[str] = typer.Option([], "--compare",
                                            help="more trackers on the same detections "
                                                 "(repeat or comma-separate)"),
          steps: int = typer.Option(600, "--steps", min=1, help="steps of dt seconds"),
          seed: int = typer.Option(0, "--seed", min=0),
          clutter: float | None = typer.Option(None, "--clutter", min=0.0,
                                               help="camera false alarms per frame"),
          fmt: str = typer.Option("table", "--format", help="table | json"),
          out: Path | None = typer.Option(None, "--out", help="animation to write (.gif)"),
          every: int = typer.Option(2, "--every", min=1, help="animate every n-th step"),
          ) -> None:
    """Track the crowd from the robot's detector and score the trackers (CLEAR MOT, OSPA)."""
    from navkit.tracking.base import tracker_class
    from navkit.world.catalog import load_world

    fmt = choose(fmt, ("table", "json"), "--format")
    detector = choose(detector, ("camera", "lidar"), "--detector")
    if out is not None and out.suffix.lower() != ".gif":
        fail([f"--out {out}: expected a .gif file"])
    names = list(dict.fromkeys(n.lower() for n in [tracker, *_names(compare)]))
    for name in names:
        guarded(lambda name=name: tracker_class(name))
    sc = guarded(lambda: load_world(world_name(world)))

    from navkit.tracking.runner import run_trackers

    frames: list[tuple] = []
    counter = [0]

    def record(snap, detections, tracks) -> None:
        counter[0] += 1
        if counter[0] % every == 0:
            frames.append((snap.time, snap.robot_pose.copy(), snap.ped_positions.copy(),
                           snap.ped_radius, detections, tracks[names[0]]))

    rows = guarded(lambda: run_trackers(sc, peds, names, detector, steps, seed,
                                        clutter=clutter,
                                        on_frame=record if out is not None else None))
    if fmt == "json":
        print_rows([_clean(r) for r in rows], "json")
    else:
        print_rows([{h: _clean(r)[k] for k, h in TABLE_COLUMNS.items()} for r in rows], "table")
    if out is not None:
        from navkit.sensors.detector import make_detector
        from navkit.world.static_world import static_world

        sensor = make_detector(detector)
        fov = (sensor.fov if detector == "camera"
               else math.radians(sc.sensors.lidar.fov_deg))
        _save_tracking_gif(static_world(sc)[0], frames, fov, sensor.config.range_max, out,
                           title=f"{sc.name}: {names[0]} ({detector})",
                           fps=max(1, round(1.0 / (sc.sim.dt * every))))
        typer.echo(f"wrote {out} ({len(frames)} frames)", err=fmt == "json")


def _save_tracking_gif(static_map, frames: list[tuple], fov: float, view_range: float,
                       out: Path, title: str, fps: int) -> None:
    """Animate the sensor's view (``fov`` [rad], ``view_range`` [m]), true pedestrians (grey),
    detections (red x) and tracks (coloured, with ids)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Wedge

    from navkit.report.drawing import draw_map

    x0, y0, x1, y1 = static_map.bounds
    fig, ax = plt.subplots(figsize=(8, max(3.0, min(10.0, 8 * (y1 - y0) / (x1 - x0) + 0.8))))
    draw_map(ax, static_map)
    wedge = Wedge((0, 0), view_range, 0, 1, alpha=0.12, color="tab:blue")
    ax.add_patch(wedge)
    peds = ax.scatter([], [], s=60, color="0.6", zorder=3)
    dets = ax.scatter([], [], s=30, marker="x", color="tab:red", zorder=4)
    trks = ax.scatter([], [], s=25, zorder=5)
    (robot,) = ax.plot([], [], "b^", ms=8, zorder=6)
    label = ax.set_title(title, fontsize=9)
    texts: list = []
    cmap = plt.get_cmap("tab20")

    def update(k: int):
        t, pose, ped_pos, _, det_pos, tracks = frames[k]
        x, y, th = pose
        wedge.set_center((x, y))
        half = math.degrees(0.5 * fov)
        wedge.set_theta1(math.degrees(th) - half)
        wedge.set_theta2(math.degrees(th) + half)
        robot.set_data([x], [y])
        peds.set_offsets(ped_pos if len(ped_pos) else np.zeros((0, 2)))
        dets.set_offsets(det_pos if len(det_pos) else np.zeros((0, 2)))
        trks.set_offsets(tracks.positions if len(tracks) else np.zeros((0, 2)))
        trks.set_color([cmap(int(i) % 20) for i in tracks.ids])
        for txt in texts:
            txt.remove()
        texts.clear()
        for i, p in zip(tracks.ids, tracks.positions, strict=True):
            texts.append(ax.text(p[0] + 0.2, p[1] + 0.2, str(int(i)), fontsize=6))
        label.set_text(f"{title}  t = {t:5.1f} s  tracks: {len(tracks)}")
        return [wedge, peds, dets, trks, robot, label, *texts]

    anim = FuncAnimation(fig, update, frames=len(frames), blit=False)
    anim.save(str(out), writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)


def bench_tracking_command(
        world: str = typer.Option("lobby", "--world"),
        peds: str = typer.Option("35,55", "--peds", help="comma-separated crowd sizes"),
        trackers: str = typer.Option("mht,gnn", "--trackers", help="comma-separated"),
        detector: str = typer.Option("camera", "--detector", help="camera | lidar"),
        steps: int = typer.Option(1200, "--steps", min=10),
        seed: int = typer.Option(0, "--seed", min=0),
        clutter: float | None = typer.Option(None, "--clutter", min=0.0,
                                             help="camera false alarms per frame"),
        fmt: str = typer.Option("table", "--format", help="table | json | csv"),
) -> None:
    """Tracking accuracy and frame time per tracker and crowd size (one core, clutter on)."""
    from navkit.tracking.base import tracker_class
    from navkit.tracking.runner import bench_tracking
    from navkit.world.catalog import load_world

    fmt = choose(fmt, ("table", "json", "csv"), "--format")
    detector = choose(detector, ("camera", "lidar"), "--detector")
    names = [n.lower() for n in _names([trackers])]
    for name in names:
        guarded(lambda name=name: tracker_class(name))
    sc = guarded(lambda: load_world(world_name(world)))
    sizes = guarded(lambda: [int(p) for p in peds.split(",") if p.strip()])
    rows = guarded(lambda: bench_tracking(sc, sizes, names, detector, steps, seed,
                                          clutter=clutter))
    print_rows([_clean(r) for r in rows], fmt)
