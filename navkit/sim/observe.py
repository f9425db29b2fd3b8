"""Building the planner's :class:`~navkit.contract.Observation` from a step.

The evaluation loop owns the world; a planner only ever receives what this module hands it.
Everything is expressed in the robot frame through the robot's *odometry* pose (what the robot
believes), never its true pose: with odometry drift switched on, the global path and the tracks
are seen where the robot thinks they are, as on a real robot.

- scan and scan history: already in the sensor (robot) frame; the history holds the last
  ``SCAN_HISTORY`` range arrays, oldest first, newest last (:class:`ScanHistory`);
- tracks: the tracker's output in the odometry frame, rotated into the robot frame;
- global path, pure-pursuit sub-goal and goal: map-frame points rotated into the robot frame;
- ``pose`` (the odometry pose, map frame) and ``grid`` (the static occupancy grid) are passed
  as they are, for planners that use the map.

Every array of the observation is read-only, so a planner that tries to modify its input fails
loudly instead of corrupting the next step.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from navkit.contract import LaserScan, Observation, OccupancyGrid, RobotSpec, Tracks

#: Scans kept in the history: 10 scans at 20 Hz (0.5 s), DRL-VO's lidar history.
SCAN_HISTORY = 10


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class ScanHistory:
    """The last ``size`` scans' ranges, oldest first.

    After :meth:`restart` (the start of a trial, or the robot put down again after a failed
    leg) the history is filled with copies of that first scan, as if the robot had stood still
    for the length of the history, so it always holds exactly ``size`` arrays.
    """

    def __init__(self, size: int = SCAN_HISTORY):
        if size < 1:
            raise ValueError("the scan history needs at least one scan")
        self.size = size
        self._scans: deque[np.ndarray] = deque(maxlen=size)

    def restart(self, ranges: np.ndarray) -> None:
        first = _readonly(np.array(ranges, dtype=float))
        self._scans.clear()
        self._scans.extend([first] * self.size)

    def push(self, ranges: np.ndarray) -> None:
        """Append this step's ranges (marked read-only, not copied: pass a fresh array)."""
        if not self._scans:
            self.restart(ranges)
            return
        self._scans.append(_readonly(np.asarray(ranges, dtype=float)))

    @property
    def scans(self) -> tuple[np.ndarray, ...]:
        return tuple(self._scans)

    @property
    def newest(self) -> np.ndarray:
        return self._scans[-1]

    def __len__(self) -> int:
        return len(self._scans)


_EMPTY_TRACKS = Tracks.empty().readonly()


def _rotate(points: np.ndarray, x: float, y: float, c: float, s: float) -> np.ndarray:
    out = np.empty_like(points)
    dx = points[:, 0] - x
    dy = points[:, 1] - y
    out[:, 0] = c * dx + s * dy
    out[:, 1] = c * dy - s * dx
    return out


def tracks_in_robot_frame(tracks_odom: Tracks, odom_pose: np.ndarray) -> Tracks:
    """``tracks_odom`` (odometry frame) expressed in the robot frame at ``odom_pose``, with
    fresh read-only arrays (the tracker's own arrays are never shared with the planner)."""
    if len(tracks_odom) == 0:
        return _EMPTY_TRACKS
    x, y, th = (float(v) for v in odom_pose)
    c, s = math.cos(th), math.sin(th)
    pos = _rotate(np.asarray(tracks_odom.positions, dtype=float), x, y, c, s)
    vel = _rotate(np.asarray(tracks_odom.velocities, dtype=float), 0.0, 0.0, c, s)
    rot = np.array([[c, s], [-s, c]])
    cov = np.array(tracks_odom.covariances, dtype=float)
    # R P R^T for the position and velocity blocks with R = diag(rot, rot)
    r4 = np.zeros((4, 4))
    r4[:2, :2] = r4[2:, 2:] = rot
    cov = r4 @ cov @ r4.T
    return Tracks(np.array(tracks_odom.ids, dtype=np.int64), pos, vel, cov,
                  np.array(tracks_odom.ages, dtype=float)).readonly()


def points_in_robot_frame(points: np.ndarray, odom_pose: np.ndarray) -> np.ndarray:
    """Map-frame points (N, 2) [m] in the robot frame at ``odom_pose`` (read-only copy)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    x, y, th = (float(v) for v in odom_pose)
    return _readonly(_rotate(pts, x, y, math.cos(th), math.sin(th)))


def _point(p: np.ndarray, x: float, y: float, c: float, s: float) -> np.ndarray:
    dx, dy = float(p[0]) - x, float(p[1]) - y
    return _readonly(np.array([c * dx + s * dy, c * dy - s * dx]))


def build_observation(*, time: float, step: int, dt: float, robot: RobotSpec,
                      twist: np.ndarray, odom_pose: np.ndarray, history: ScanHistory,
                      angle_min: float, angle_increment: float, range_min: float,
                      range_max: float, tracks_odom: Tracks, path: np.ndarray,
                      subgoal: np.ndarray, goal: np.ndarray,
                      grid: OccupancyGrid) -> Observation:
    """The observation of one control step (all inputs in the map / odometry frame).

    ``history`` must already contain this step's scan as its newest entry; ``path`` (K, 2),
    ``subgoal`` (2,) and ``goal`` (2,) are map-frame points [m]; ``tracks_odom`` the tracker's
    output; ``twist`` the robot's (v [m/s], w [rad/s]); ``dt`` [s] the control period.
    """
    pose = _readonly(np.array(odom_pose, dtype=float))
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(th), math.sin(th)
    newest = history.newest
    scan = LaserScan(newest, float(angle_min), float(angle_increment), float(range_min),
                     float(range_max))
    return Observation(
        time=float(time), step=int(step), dt=float(dt), robot=robot,
        twist=_readonly(np.array(twist, dtype=float)),
        scan=scan, scan_history=history.scans,
        tracks=tracks_in_robot_frame(tracks_odom, pose),
        path=points_in_robot_frame(path, pose),
        subgoal=_point(subgoal, x, y, c, s),
        goal=_point(goal, x, y, c, s),
        pose=pose, grid=grid)


def observe_snapshot(snap, history: ScanHistory, tracks_odom: Tracks, path: np.ndarray,
                     subgoal: np.ndarray, goal: np.ndarray, robot: RobotSpec,
                     grid: OccupancyGrid, dt: float, range_min: float,
                     range_max: float) -> Observation:
    """:func:`build_observation` from a :class:`~navkit.sim.engine.Snapshot`.

    Pushes nothing: the caller keeps ``history`` up to date (push each step's scan).
    """
    return build_observation(
        time=snap.time, step=snap.step, dt=dt, robot=robot, twist=snap.robot_twist,
        odom_pose=snap.odom_pose, history=history, angle_min=snap.scan_angle_min,
        angle_increment=snap.scan_angle_increment, range_min=range_min, range_max=range_max,
        tracks_odom=tracks_odom, path=path, subgoal=subgoal, goal=goal, grid=grid)


__all__ = ["SCAN_HISTORY", "ScanHistory", "build_observation", "observe_snapshot",
           "points_in_robot_frame", "tracks_in_robot_frame"]
