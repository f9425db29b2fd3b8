"""Synthetic pedestrians for imitation: more of the decisions that end legs.

The learned planners lose most of their legs at a few decisions: a pedestrian about to cross
the robot's path, where the rvo teacher stops or turns hard and the learner, which has seen
few such states, drives on (docs/learning.md, "Where the learned planners' collisions come
from"). Those states are rare in recorded trials (about 5 % of the samples), and weighting
them more did not help. This module makes more of them without simulating more: at a
recorded decision it adds one pedestrian on a collision course with the robot, seen as the
robot would see it, and the teacher (a function of the Observation, 0.2 ms a decision)
labels the new state. The robot still drives on the recorded Observation; the synthetic
sample is one more labelled state (a relabelled state augmentation, as the DAgger labels
are: Ross, Gordon & Bagnell, AISTATS 2011; perturbed states labelled by an expert, as in
Laskey et al., "DART: Noise Injection for Robust Imitation Learning", CoRL 2017).

The pedestrian (:func:`crossing_pedestrian`) meets the robot's path: a meeting time tau
uniform in ``meet_s``, the meeting point where the robot's current twist takes it in tau
(plus a lateral offset of standard deviation ``offset_sd``), a speed uniform in ``speed``
and a heading uniform over the circle; it starts ``tau`` seconds before the meeting point,
within ``bearing_deg`` of the robot's heading (where the camera and the lidar both see),
``min_range``-``max_range`` from the robot and in front of the static returns along its
bearing (not behind a wall). :func:`with_pedestrian` shows it to the robot:

- tracks: one more track with its true position and velocity (robot frame), a small
  covariance and an age of 2 s;
- lidar: its body (a disc of ``radius``) in every scan of the history, where it was when
  that scan was taken (constant velocity back in time, seen from where the robot then was
  under its current twist), each beam the nearer of the recorded return and the disc.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from navkit.contract import Observation, Tracks
from navkit.geometry import cast_scan
from navkit.scenario import CrowdConfig

#: pedestrian body radius [m]: the crowd's default (navkit.scenario.CrowdConfig)
PED_RADIUS = float(CrowdConfig.model_fields["radius"].default)
_NO_SEGMENTS = np.zeros((0, 4))


@dataclass(frozen=True)
class CrossingConfig:
    """Where the synthetic pedestrian is drawn (see the module docstring)."""

    meet_s: tuple[float, float] = (0.5, 3.0)
    """time until it reaches the robot's path [s]"""
    offset_sd: float = 0.3
    """lateral spread of the meeting point about the robot's path [m]"""
    speed: tuple[float, float] = (0.4, 1.4)
    """its walking speed [m/s]"""
    bearing_deg: float = 60.0
    """largest bearing of its start from the robot's heading [deg]"""
    min_range: float = 1.0
    """nearest start from the robot's centre [m] (robot and pedestrian discs apart)"""
    max_range: float = 5.0
    """farthest start [m]"""
    radius: float = PED_RADIUS
    tries: int = 8
    """draws before giving up on a decision (returns None)"""


def _robot_motion(twist: np.ndarray, t: float) -> tuple[np.ndarray, float]:
    """(position [m], heading [rad]) after ``t`` [s] at constant twist (v, w), from the
    origin facing +x."""
    v, w = float(twist[0]), float(twist[1])
    if abs(w) < 1e-6:
        return np.array([v * t, 0.0]), 0.0
    th = w * t
    return np.array([v / w * math.sin(th), v / w * (1.0 - math.cos(th))]), th


def with_pedestrian(obs: Observation, position: np.ndarray, velocity: np.ndarray,
                    radius: float = PED_RADIUS) -> Observation:
    """``obs`` with one more pedestrian at ``position`` [m] moving at ``velocity`` [m/s]
    (robot frame, now): a track and its body in each scan of the history."""
    p, vel = np.asarray(position, dtype=float), np.asarray(velocity, dtype=float)
    scan = obs.scan
    n = scan.ranges.shape[0]
    fov = scan.angle_increment * (n - 1)
    centre = scan.angle_min + 0.5 * fov
    history = obs.scan_history if len(obs.scan_history) else (scan.ranges,)
    scans = []
    for age_steps, ranges in enumerate(reversed(history)):
        t = age_steps * obs.dt
        # where the robot was t ago under its current twist, and the pedestrian then
        back, th = _robot_motion(obs.twist, -t)
        q = p - vel * t - back
        c, s = math.cos(-th), math.sin(-th)
        rel = np.array([c * q[0] - s * q[1], s * q[0] + c * q[1]])
        disc = cast_scan(0.0, 0.0, centre, fov, n, scan.range_max, _NO_SEGMENTS,
                         np.array([[rel[0], rel[1], radius]]))
        scans.append(np.minimum(ranges, disc))
    scans.reverse()
    t = obs.tracks
    new_id = int(t.ids.max()) + 1 if len(t) else 1
    cov = np.diag([0.05 ** 2, 0.05 ** 2, 0.1 ** 2, 0.1 ** 2])[None]
    tracks = Tracks(np.append(t.ids, new_id), np.vstack([t.positions, p[None]]),
                    np.vstack([t.velocities, vel[None]]), np.concatenate([t.covariances, cov]),
                    np.append(t.ages, 2.0))
    return dataclasses.replace(obs, scan=dataclasses.replace(scan, ranges=scans[-1]),
                               scan_history=tuple(scans), tracks=tracks)


def crossing_pedestrian(obs: Observation, rng: np.random.Generator,
                        cfg: CrossingConfig | None = None
                        ) -> tuple[np.ndarray, np.ndarray] | None:
    """(position, velocity) (robot frame) of a pedestrian on a collision course with the
    robot at ``obs`` (see the module docstring), or None when ``cfg.tries`` draws found no
    free start."""
    cfg = cfg or CrossingConfig()
    scan = obs.scan
    for _ in range(cfg.tries):
        tau = rng.uniform(*cfg.meet_s)
        meet, th = _robot_motion(obs.twist, tau)
        meet = meet + rng.normal(0.0, cfg.offset_sd) * np.array([-math.sin(th), math.cos(th)])
        heading = rng.uniform(-math.pi, math.pi)
        vel = rng.uniform(*cfg.speed) * np.array([math.cos(heading), math.sin(heading)])
        start = meet - vel * tau
        r = float(np.hypot(*start))
        bearing = math.atan2(start[1], start[0])
        if not cfg.min_range <= r <= cfg.max_range:
            continue
        if abs(bearing) > math.radians(cfg.bearing_deg):
            continue
        k = int(round((bearing - scan.angle_min) / scan.angle_increment))
        if not 0 <= k < scan.ranges.shape[0]:
            continue
        lo, hi = max(0, k - 4), min(scan.ranges.shape[0], k + 5)
        if float(np.min(scan.ranges[lo:hi])) < r + cfg.radius:  # behind a return: a wall
            continue
        return start, vel
    return None


def augmented(obs: Observation, truth: Any, rng: np.random.Generator,
              cfg: CrossingConfig | None = None) -> tuple[Observation, Any] | None:
    """(``obs`` with a crossing pedestrian, the ground-truth Observation ``truth`` with the
    same pedestrian, or None without one), or None when no pedestrian could be placed."""
    cfg = cfg or CrossingConfig()
    drawn = crossing_pedestrian(obs, rng, cfg)
    if drawn is None:
        return None
    p, v = drawn
    return (with_pedestrian(obs, p, v, cfg.radius),
            None if truth is None else with_pedestrian(truth, p, v, cfg.radius))


__all__ = ["CrossingConfig", "PED_RADIUS", "augmented", "crossing_pedestrian",
           "with_pedestrian"]
