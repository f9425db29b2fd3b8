"""The robot's perception during a trial, and the scoring of its tracks against the truth.

:class:`Perception` is the camera detector and a tracker (``mht``, ``gnn``), or the
ground-truth tracker, fed the simulation's snapshots; detections and tracks are in the odometry
frame. :func:`score_tracking` compares the tracks with the true pedestrians near the robot
(tracking quality per leg).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from navkit.contract import Tracks


def world_to_odom(points: np.ndarray, vectors: np.ndarray, true_pose: np.ndarray,
                   odom_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points and vectors in the odometry frame (the frame in which the robot stands at
    ``odom_pose`` while truly at ``true_pose``)."""
    if np.array_equal(true_pose, odom_pose):
        return points, vectors
    dth = float(odom_pose[2] - true_pose[2])
    c, s = math.cos(dth), math.sin(dth)
    rel = points - true_pose[:2]
    pts = np.stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]], axis=1)
    pts += odom_pose[:2]
    vec = np.stack([c * vectors[:, 0] - s * vectors[:, 1],
                    s * vectors[:, 0] + c * vectors[:, 1]], axis=1)
    return pts, vec


class Perception:
    """Camera detector + tracker (``mht``, ``gnn``), or the ground-truth tracker; odometry
    frame in and out. Between updates :meth:`tracks_at` predicts at constant velocity."""

    def __init__(self, mode: str, static_map: Any, rng: np.random.Generator):
        from navkit.tracking.base import make_tracker

        self.mode = mode
        self.tracker = make_tracker(mode)
        self.truth = bool(getattr(self.tracker, "needs_truth", False))
        self.detector = None
        if not self.truth:
            from navkit.sensors.detector import CameraDetector

            self.detector = CameraDetector()
        self.static_map = static_map
        self.rng = rng
        self.tracks = Tracks.empty()
        self.time = 0.0

    def reset(self) -> None:
        self.tracker.reset()
        if self.detector is not None:
            self.detector.reset()
        self.tracks = Tracks.empty()

    def update(self, snap) -> Tracks:
        from navkit.sensors.detector import Detections

        odom = snap.odom_pose
        if self.truth:
            pos, vel = world_to_odom(snap.ped_positions, snap.ped_velocities,
                                     snap.robot_pose, odom)
            self.tracker.set_truth(snap.ped_ids, pos, vel)
            det = Detections.empty(snap.time, sensor_pose=odom)
        else:
            det = self.detector.detect(snap.robot_pose, snap.ped_positions, snap.ped_radius,
                                       self.static_map, self.rng, time=snap.time,
                                       odom_pose=odom, ped_ids=snap.ped_ids)
        self.tracks = self.tracker.update(det, snap.time)
        self.time = snap.time
        return self.tracks

    def tracks_at(self, t: float) -> Tracks:
        dt = t - self.time
        tr = self.tracks
        if dt <= 0.0 or len(tr) == 0:
            return tr
        return Tracks(tr.ids, tr.positions + tr.velocities * dt, tr.velocities,
                      tr.covariances, tr.ages + dt)


def score_tracking(tracking: Any, snap: Any, tracks: Tracks, range_m: float) -> None:
    """Score ``tracks`` (odometry frame) against the snapshot's true pedestrians within
    ``range_m`` [m] of the robot, into the :class:`~navkit.tracking.metrics.TrackingMetrics`
    ``tracking``."""
    pos, vel = world_to_odom(snap.ped_positions, snap.ped_velocities, snap.robot_pose,
                             snap.odom_pose)
    o = snap.odom_pose[:2]
    near = np.hypot(pos[:, 0] - o[0], pos[:, 1] - o[1]) <= range_m
    if len(tracks):
        tnear = np.hypot(tracks.positions[:, 0] - o[0], tracks.positions[:, 1] - o[1]) <= range_m
        tids, tpos, tvel = tracks.ids[tnear], tracks.positions[tnear], \
            tracks.velocities[tnear]
    else:
        tids, tpos, tvel = np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2))
    tracking.update(snap.ped_ids[near], pos[near], vel[near], tids, tpos, tvel)


__all__ = ["Perception", "score_tracking", "world_to_odom"]
