"""Synthetic observations: what a robot at a given pose would see, without the simulator.

The scan is ray cast (:func:`navkit.geometry.cast_scan`) against the given static segments and
circles and the pedestrians' discs; the pedestrians come back as perfect tracks with a set
uncertainty; the path is the straight line to the goal unless given. The planners' tests, the
conformance check (:func:`navkit.testing.check_planner`) and the decision-time benchmark
(:mod:`navkit.planners.bench`) run planners on them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from navkit.contract import TURTLEBOT2, LaserScan, Observation, OccupancyGrid, RobotSpec, Tracks
from navkit.geometry import cast_scan, rotate_into_frame
from navkit.world.pure_pursuit import PurePursuit
from navkit.world.static_map import StaticMap

#: Hokuyo UTM-30LX as DRL-VO uses it: 1080 beams over 270 deg, 30 m.
LIDAR_BEAMS = 1080
LIDAR_FOV = math.radians(270.0)
LIDAR_RANGE = 30.0
PEDESTRIAN_RADIUS = 0.35


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def static_grid(segments: np.ndarray, circles: np.ndarray,
                bounds: tuple[float, float, float, float], resolution: float = 0.2
                ) -> OccupancyGrid:
    """The occupancy grid of open segments (S, 4) and circles (C, 3) within ``bounds`` [m]."""
    smap = StaticMap(bounds, np.ascontiguousarray(segments, dtype=float),
                     np.ascontiguousarray(circles, dtype=float),
                     np.full(len(segments), -1, dtype=np.int64))
    grid = smap.occupancy_grid(resolution)
    grid.clearance.setflags(write=False)
    return grid


def synthetic_observation(
    pose: Sequence[float],
    goal: Sequence[float],
    *,
    robot: RobotSpec = TURTLEBOT2,
    segments: np.ndarray | None = None,
    circles: np.ndarray | None = None,
    pedestrians: np.ndarray | None = None,
    twist: Sequence[float] = (0.0, 0.0),
    dt: float = 0.1,
    time: float = 0.0,
    step: int = 0,
    path: np.ndarray | None = None,
    lookahead: float = 2.0,
    grid: OccupancyGrid | None = None,
    scan_history: Sequence[np.ndarray] = (),
    position_std: float = 0.05,
    velocity_std: float = 0.1,
    n_beams: int = LIDAR_BEAMS,
    fov: float = LIDAR_FOV,
    max_range: float = LIDAR_RANGE,
) -> Observation:
    """An observation of a robot at ``pose`` (x, y, theta) [m, rad] in the map frame.

    ``segments`` (S, 4) and ``circles`` (C, 3) are the static geometry, ``pedestrians`` (N, 4)
    rows (x, y, vx, vy) [m, m/s] in the map frame, discs of radius 0.35 m seen by the lidar and
    reported as tracks (ids 0..N-1, diagonal covariance from ``position_std`` [m] and
    ``velocity_std`` [m/s]). ``path`` (K, 2) in the map frame defaults to the straight line to
    ``goal``; the sub-goal is its pure-pursuit point at ``lookahead`` [m]. ``scan_history``: the
    earlier scans' ranges, oldest first (the new scan is appended). ``grid`` defaults to the
    static geometry's grid around the robot and goal. Every array is read-only.
    """
    x, y, th = (float(v) for v in pose)
    segs = np.zeros((0, 4)) if segments is None else np.asarray(segments, dtype=float)
    circ = np.zeros((0, 3)) if circles is None else np.asarray(circles, dtype=float)
    peds = np.zeros((0, 4)) if pedestrians is None else np.asarray(pedestrians, dtype=float)
    goal_m = np.asarray(goal, dtype=float)
    ped_circles = np.column_stack([peds[:, :2], np.full(len(peds), PEDESTRIAN_RADIUS)])
    ranges = cast_scan(x, y, th, fov, n_beams, max_range, np.ascontiguousarray(segs),
                       np.ascontiguousarray(np.vstack([circ, ped_circles])))
    scan = LaserScan(_readonly(ranges), -0.5 * fov, fov / (n_beams - 1), 0.1, max_range)
    n = len(peds)
    cov = np.zeros((n, 4, 4))
    cov[:, 0, 0] = cov[:, 1, 1] = position_std ** 2
    cov[:, 2, 2] = cov[:, 3, 3] = velocity_std ** 2
    tracks = Tracks(np.arange(n, dtype=np.int64), peds[:, :2].copy(), peds[:, 2:].copy(), cov,
                    np.ones(n)).in_frame(x, y, th)
    tracks = Tracks(*(np.array(a) for a in (tracks.ids, tracks.positions, tracks.velocities,
                                            tracks.covariances, tracks.ages))).readonly()
    if path is None:
        length = math.hypot(goal_m[0] - x, goal_m[1] - y)
        k = max(2, int(math.ceil(length / 0.1)) + 1)
        path = np.linspace((x, y), goal_m, k)
    path = np.asarray(path, dtype=float)
    subgoal = PurePursuit(path, lookahead).subgoal(x, y)
    if grid is None:
        lo = np.minimum([x, y], goal_m) - 3.0
        hi = np.maximum([x, y], goal_m) + 3.0
        grid = static_grid(segs, circ, (lo[0], lo[1], hi[0], hi[1]))
    history = tuple(_readonly(r) for r in scan_history) + (scan.ranges,)
    return Observation(
        time=float(time), step=int(step), dt=float(dt), robot=robot, twist=_readonly(twist),
        scan=scan, scan_history=history, tracks=tracks,
        path=_readonly(rotate_into_frame(path, x, y, th)),
        subgoal=_readonly(rotate_into_frame(subgoal[None, :], x, y, th)[0]),
        goal=_readonly(rotate_into_frame(goal_m[None, :], x, y, th)[0]),
        pose=_readonly((x, y, th)), grid=grid)
