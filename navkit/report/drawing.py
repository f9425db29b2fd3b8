"""Drawing the world with matplotlib: the static map, goals, routes, and animated episodes.

matplotlib is imported lazily inside each function so that importing navkit stays fast.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from navkit.scenario import Scenario
from navkit.world.static_map import StaticMap

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from navkit.sim.engine import Snapshot


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_map(ax: Axes, static_map: StaticMap) -> None:
    """Walls and obstacle edges as black lines, round obstacles as grey discs."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle

    segs = static_map.segments.reshape(-1, 2, 2)
    ax.add_collection(LineCollection(segs, colors="k", linewidths=1.2))
    for cx, cy, r in static_map.circles:
        ax.add_patch(Circle((cx, cy), r, color="0.5"))
    x0, y0, x1, y1 = static_map.bounds
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_scenario(ax: Axes, scenario: Scenario, static_map: StaticMap) -> None:
    """The map with the goal sequence (numbered), the robot start and pedestrian routes."""
    draw_map(ax, static_map)
    colors = ["tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]
    for gi, group in enumerate(scenario.crowd.groups):
        c = colors[gi % len(colors)]
        for ri, route in enumerate(group.routes):
            r = np.asarray(route + route[:1] if group.walk == "loop" else route)
            ax.plot(r[:, 0], r[:, 1], "--", color=c, lw=0.8, alpha=0.8,
                    label=f"routes: {group.name}" if ri == 0 else None)
        if group.flow is not None:
            _draw_flow(ax, group, c)
    goals = np.asarray(scenario.goals)
    ax.plot(goals[:, 0], goals[:, 1], "-", color="tab:blue", lw=0.6, alpha=0.5)
    ax.scatter(goals[:, 0], goals[:, 1], s=40, color="tab:blue", zorder=3, label="goals")
    place_goal_labels(ax, goals)
    sx, sy, _ = scenario.robot.start
    ax.scatter([sx], [sy], marker="*", s=120, color="tab:red", zorder=4, label="robot start")
    # outside the map, so that it covers no route
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7)


def _draw_flow(ax: Axes, group, color: str) -> None:
    """A one-way group's direction (an arrow on each route's first leg), its source (a
    shaded area, or a triangle at each first waypoint) and its sink (a hatched area, or a
    cross at each last waypoint)."""
    from matplotlib.patches import Rectangle

    flow = group.flow
    for route in group.routes:
        (ax0, ay0), (bx, by) = route[0], route[1]
        ax.annotate("", xy=(ax0 + 0.6 * (bx - ax0), ay0 + 0.6 * (by - ay0)),
                    xytext=(ax0 + 0.4 * (bx - ax0), ay0 + 0.4 * (by - ay0)),
                    arrowprops={"arrowstyle": "->", "color": color, "lw": 1.2})
    for area, kind in ((flow.source, "source"), (flow.sink, "sink")):
        if area is not None:
            x0, y0, x1, y1 = area.rect
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=kind == "source",
                                   alpha=0.25 if kind == "source" else 0.8, color=color,
                                   hatch=None if kind == "source" else "xx", lw=0.8,
                                   label=f"{kind}: {group.name}"))
        else:
            pts = np.asarray([r[0] if kind == "source" else r[-1] for r in group.routes])
            ax.scatter(pts[:, 0], pts[:, 1], marker="^" if kind == "source" else "x",
                       s=50, color=color, zorder=3, label=f"{kind}: {group.name}")


#: label offsets [points] tried around a goal, in order of preference
_OFFSETS = [(4, 4), (4, -11), (-4, 4), (-4, -11), (0, 8), (0, -15), (8, -3), (-8, -3),
            (10, 10), (-10, 10), (10, -17), (-10, -17)]


def place_goal_labels(ax: Axes, goals: np.ndarray, fontsize: float = 7.0) -> list:
    """Number the goals without overlapping labels: goals at the same place share one label
    (``6, 18``); each label takes the first offset around its goal whose box overlaps no
    label placed before and no other goal marker (else the one that overlaps least)."""
    groups: dict[tuple[float, float], list[int]] = {}
    for k, (gx, gy) in enumerate(goals):
        groups.setdefault((round(float(gx) / 0.05), round(float(gy) / 0.05)), []).append(k)
    fig = ax.figure
    to_pt = 72.0 / fig.dpi
    marks = ax.transData.transform(goals) * to_pt  # goal markers in points
    char_w, h = 0.6 * fontsize, fontsize
    placed: list[tuple[float, float, float, float]] = []
    texts = []

    def overlap(a: tuple[float, float, float, float], b: tuple[float, float, float, float]
                ) -> float:
        w = min(a[2], b[2]) - max(a[0], b[0])
        hh = min(a[3], b[3]) - max(a[1], b[1])
        return max(w, 0.0) * max(hh, 0.0)

    for ks in groups.values():
        text = ", ".join(str(k) for k in ks)
        px, py = marks[ks[0]]
        width = char_w * len(text)
        best, best_cost = _OFFSETS[0], float("inf")
        for dx, dy in _OFFSETS:
            x0 = px + dx if dx >= 0 else px + dx - width
            box = (x0, py + dy, x0 + width, py + dy + h)
            cost = sum(overlap(box, b) for b in placed)
            cost += sum(overlap(box, (mx - 3.5, my - 3.5, mx + 3.5, my + 3.5))
                        for j, (mx, my) in enumerate(marks) if j not in ks)
            if cost < best_cost:
                best, best_cost, best_box = (dx, dy), cost, box
            if cost == 0:
                break
        placed.append(best_box)
        texts.append(ax.annotate(text, tuple(goals[ks[0]]), textcoords="offset points",
                                 xytext=best, fontsize=fontsize,
                                 ha="left" if best[0] >= 0 else "right"))
    return texts


def save_scenario_figure(scenario: Scenario, static_map: StaticMap, out: Path) -> None:
    """Write the map with goals and routes to ``out`` (any matplotlib format)."""
    plt = _pyplot()
    x0, y0, x1, y1 = static_map.bounds
    aspect = (y1 - y0) / max(x1 - x0, 1e-6)
    fig, ax = plt.subplots(figsize=(9, max(3.0, min(12.0, 9 * aspect + 1))))
    ax.set_title(f"{scenario.name}: {scenario.description}", fontsize=9)
    draw_map(ax, static_map)
    fig.tight_layout(rect=(0.0, 0.0, 0.8, 1.0))  # room for the legend; labels placed after
    draw_scenario(ax, scenario, static_map)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


def save_animation(static_map: StaticMap, frames: Sequence[Snapshot], robot_radius: float,
                   out: Path, fps: int = 10, path: np.ndarray | None = None,
                   title: str = "",
                   progress: Callable[[str, int, int], None] | None = None) -> None:
    """Animate snapshots (robot, pedestrians with velocity arrows, lidar) into a GIF or MP4.
    ``progress`` is told of each frame drawn, as ``("frames", done, total)``."""
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    plt = _pyplot()
    x0, y0, x1, y1 = static_map.bounds
    aspect = (y1 - y0) / max(x1 - x0, 1e-6)
    fig, ax = plt.subplots(figsize=(8, max(3.0, min(10.0, 8 * aspect + 0.8))))
    draw_map(ax, static_map)
    if path is not None:
        ax.plot(path[:, 0], path[:, 1], ":", color="tab:blue", lw=1)
    scan_pts = ax.scatter([], [], s=1, color="tab:red", alpha=0.6)
    robot = Circle((0, 0), robot_radius, color="tab:blue", zorder=4)
    ax.add_patch(robot)
    (heading,) = ax.plot([], [], "w-", lw=1.5, zorder=5)
    first = frames[0]
    # one disc per pedestrian of the fullest frame: with flows the count changes, and the
    # discs and arrows a frame does not use are hidden
    peds = [Circle((0, 0), first.ped_radius, color="tab:orange", alpha=0.8) for _ in
            range(max(len(f.ped_positions) for f in frames))]
    for p in peds:
        ax.add_patch(p)
    arrows = ax.quiver(np.zeros(len(peds)), np.zeros(len(peds)), np.zeros(len(peds)),
                       np.zeros(len(peds)), angles="xy", scale_units="xy", scale=1, width=0.003,
                       color="tab:brown")
    label = ax.set_title(title, fontsize=9)

    def update(k: int):
        s = frames[k]
        x, y, th = s.robot_pose
        robot.center = (x, y)
        heading.set_data([x, x + robot_radius * np.cos(th)], [y, y + robot_radius * np.sin(th)])
        angles = th + s.scan_angle_min + s.scan_angle_increment * np.arange(len(s.scan))
        ok = np.isfinite(s.scan)
        scan_pts.set_offsets(np.c_[x + s.scan[ok] * np.cos(angles[ok]),
                                   y + s.scan[ok] * np.sin(angles[ok])])
        n = len(s.ped_positions)
        for k, p in enumerate(peds):
            p.set_visible(k < n)
            if k < n:
                p.center = tuple(s.ped_positions[k])
        if len(peds):
            xy = np.full((len(peds), 2), np.nan)  # an unused arrow is not drawn
            uv = np.zeros((len(peds), 2))
            xy[:n] = s.ped_positions
            uv[:n] = s.ped_velocities
            arrows.set_offsets(xy)
            arrows.set_UVC(uv[:, 0], uv[:, 1])
        label.set_text(f"{title}  t = {s.time:5.1f} s" + ("  CONTACT" if s.in_contact else ""))
        return [robot, heading, scan_pts, arrows, label, *peds]

    anim = FuncAnimation(fig, update, frames=len(frames), blit=False)
    out = Path(out)
    writer = FFMpegWriter(fps=fps) if out.suffix.lower() == ".mp4" else PillowWriter(fps=fps)
    drawn = None if progress is None else (lambda k, n: progress("frames", k + 1, n))
    anim.save(str(out), writer=writer, dpi=80, progress_callback=drawn)
    plt.close(fig)
