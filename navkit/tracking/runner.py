"""Perception runs in the simulator: detector plus trackers on one crowd, scored and timed.

The robot follows its global path with the autopilot (it ignores people, so every tracker
sees the same world and the same detections). Each step the detector turns the snapshot
into detections in the odometry frame, every tracker updates on them, and its tracks,
brought back to the world frame, are scored against the true pedestrians
(:class:`~navkit.tracking.metrics.TrackingMetrics`). Only the region the detector can see
is scored: its field of view up to ``eval_range`` metres; tracks and pedestrians outside
it are left out. ``frame_ms_*`` time the tracker's ``update`` alone (gating, hypothesis
management, filtering) after ``warmup`` frames, as CPU time of the calling thread: the cost
on one core, not inflated when other processes share the machine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from navkit.contract import LaserScan, Tracks
from navkit.scenario import Scenario
from navkit.sensors.detector import Detections, make_detector
from navkit.tracking.base import Tracker, make_tracker
from navkit.tracking.metrics import TrackingMetrics

#: Called after every step with (snapshot, detections in the world frame, tracks in the
#: world frame per tracker name); used to record animations.
FrameCallback = Callable[[Any, np.ndarray, dict[str, Tracks]], None]


def _odom_to_world(robot_pose: np.ndarray, odom_pose: np.ndarray) -> tuple[float, float,
                                                                            float, float]:
    """The rigid transform (c, s, tx, ty) taking odometry-frame points into the world frame."""
    dth = robot_pose[2] - odom_pose[2]
    c, s = math.cos(dth), math.sin(dth)
    tx = robot_pose[0] - (c * odom_pose[0] - s * odom_pose[1])
    ty = robot_pose[1] - (s * odom_pose[0] + c * odom_pose[1])
    return c, s, tx, ty


def _apply(tf: tuple[float, float, float, float], pts: np.ndarray,
           translate: bool = True) -> np.ndarray:
    c, s, tx, ty = tf
    out = np.stack([c * pts[:, 0] - s * pts[:, 1], s * pts[:, 0] + c * pts[:, 1]], axis=1)
    if translate:
        out += (tx, ty)
    return out


def _inverse(tf: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    c, s, tx, ty = tf
    return c, -s, -(c * tx + s * ty), s * tx - c * ty


def _in_view(points: np.ndarray, pose: np.ndarray, fov: float, range_min: float,
             range_max: float) -> np.ndarray:
    """Mask of world points (N, 2) inside the sensor footprint at world ``pose``."""
    probe = Detections.empty(sensor_pose=pose, fov=fov, range_min=range_min,
                             range_max=range_max)
    return probe.covers(points)


def run_trackers(scenario: Scenario, peds: int | None, tracker_names: Sequence[str],
                 detector: str = "camera", steps: int = 600, seed: int = 0, *,
                 clutter: float | None = None, eval_range: float = 10.0,
                 match_threshold: float = 1.0, ospa_cutoff: float = 1.0,
                 ospa_order: float = 1.0, warmup: int = 20,
                 tracker_overrides: dict[str, dict[str, Any]] | None = None,
                 on_frame: FrameCallback | None = None) -> list[dict[str, Any]]:
    """Run several trackers on one simulated crowd and one detection stream.

    ``detector`` is "camera" or "lidar"; ``clutter`` overrides the camera's false-alarm rate
    [per frame]. Returns one dict per tracker: tracker, detector, peds, steps, the metrics of
    :meth:`TrackingMetrics.summary`, frame_ms_median, frame_ms_p99, frame_ms_mean [ms of
    thread CPU time per update], and the input counters (rejected_detections,
    repaired_covariances).
    """
    from navkit.sim.autopilot import Autopilot
    from navkit.sim.engine import Simulation

    sim = Simulation(scenario, peds=peds, seed=seed)
    snap = sim.reset()
    pilot = Autopilot(sim)
    det_rng = sim.rng("detector")
    det_overrides = {} if clutter is None or detector != "camera" else {"clutter_rate": clutter}
    sensor = make_detector(detector, **det_overrides)
    lidar = sim.lidar.config
    fov = sensor.fov if detector == "camera" else math.radians(lidar.fov_deg)
    view_min = sensor.config.range_min if detector == "camera" else lidar.range_min
    view_max = min(eval_range, sensor.config.range_max)

    overrides = tracker_overrides or {}
    trackers: dict[str, Tracker] = {}
    for name in tracker_names:
        extra = dict(overrides.get(name, {}))
        if name in ("mht", "gnn") and sensor.clutter_density() > 0:
            extra.setdefault("clutter_density", sensor.clutter_density())
        trackers[name] = make_tracker(name, **extra)
    metrics = {name: TrackingMetrics(match_threshold, ospa_cutoff, ospa_order)
               for name in trackers}
    times: dict[str, list[float]] = {name: [] for name in trackers}

    for k in range(steps):
        snap = sim.step(*pilot.command(snap))
        scan = LaserScan(snap.scan, snap.scan_angle_min, snap.scan_angle_increment,
                         lidar.range_min, lidar.range_max)
        det = sensor.detect(snap.robot_pose, snap.ped_positions, snap.ped_radius,
                            sim.static_map, det_rng, scan, time=snap.time,
                            odom_pose=snap.odom_pose, ped_ids=snap.ped_ids)
        to_world = _odom_to_world(snap.robot_pose, snap.odom_pose)
        to_odom = _inverse(to_world)
        gt_view = _in_view(snap.ped_positions, snap.robot_pose, fov, view_min, view_max)
        gt_ids = snap.ped_ids[gt_view]
        gt_pos = snap.ped_positions[gt_view]
        gt_vel = snap.ped_velocities[gt_view]
        world_tracks: dict[str, Tracks] = {}
        for name, tracker in trackers.items():
            if tracker.needs_truth:
                tracker.set_truth(snap.ped_ids, _apply(to_odom, snap.ped_positions),
                                  _apply(to_odom, snap.ped_velocities, translate=False))
            t0 = time.thread_time()
            tracks = tracker.update(det, snap.time)
            elapsed = time.thread_time() - t0
            if k >= warmup:
                times[name].append(elapsed)
            pos = _apply(to_world, tracks.positions)
            vel = _apply(to_world, tracks.velocities, translate=False)
            world_tracks[name] = Tracks(tracks.ids, pos, vel, tracks.covariances, tracks.ages)
            view = _in_view(pos, snap.robot_pose, fov, view_min, view_max)
            metrics[name].update(gt_ids, gt_pos, gt_vel, tracks.ids[view], pos[view],
                                 vel[view])
        if on_frame is not None:
            on_frame(snap, _apply(to_world, det.positions), world_tracks)

    rows = []
    for name, tracker in trackers.items():
        ms = np.array(times[name]) * 1e3 if times[name] else np.zeros(1)
        rows.append({
            "tracker": name,
            "detector": detector,
            "peds": sim.n_peds,
            "steps": steps,
            **metrics[name].summary(),
            "frame_ms_median": float(np.median(ms)),
            "frame_ms_p99": float(np.percentile(ms, 99)),
            "frame_ms_mean": float(ms.mean()),
            "rejected_detections": tracker.stats.rejected_detections,
            "repaired_covariances": tracker.stats.repaired_covariances,
        })
    return rows


def run_tracking(scenario: Scenario, peds: int | None, tracker_name: str,
                 detector: str = "camera", steps: int = 600, seed: int = 0,
                 **kwargs: Any) -> dict[str, Any]:
    """One tracker on one run; see :func:`run_trackers` for the keywords and the result."""
    return run_trackers(scenario, peds, [tracker_name], detector, steps, seed, **kwargs)[0]


def bench_tracking(scenario: Scenario, peds: Sequence[int] = (35, 55),
                   trackers: Sequence[str] = ("mht", "gnn"), detector: str = "camera",
                   steps: int = 1200, seed: int = 0, **kwargs: Any) -> list[dict[str, Any]]:
    """Rows for ``navkit bench tracking``: every tracker at every crowd size (clutter on),
    with peds, tracker, mota, id_switches, fragmentations, ospa, frame_ms_median and
    frame_ms_p99."""
    keys = ("peds", "tracker", "detector", "mota", "motp", "id_switches", "fragmentations",
            "ospa", "velocity_rmse", "frame_ms_median", "frame_ms_p99")
    rows = []
    for n in peds:
        for row in run_trackers(scenario, n, list(trackers), detector, steps, seed, **kwargs):
            rows.append({key: row[key] for key in keys})
    return rows
