"""Pedestrian detectors: what the perception front end hands to a tracker each frame.

Two detectors share one call signature,
``detect(robot_pose, ped_positions, ped_radius, static_map, rng, scan=None) -> Detections``:

* :class:`CameraDetector` models the ZED stereo camera with person detection that DRL-VO
  uses (Xie & Dames, "DRL-VO: Learning to navigate through crowded dynamic scenes using
  velocity obstacles", T-RO 2023): a 90 deg field of view, 0.3-20 m of depth range,
  occlusion by walls, obstacles and other people, a detection probability that falls with
  range and with the occluded share of the body, Gaussian range and bearing noise, Poisson
  false alarms spread uniformly over the field of view, and an optional latency.
* :class:`LidarDetector` finds people as clusters in a planar scan, in the manner of the
  classic leg and body detectors (Arras, Martinez Mozos & Burgard, "Using boosted features
  for the detection of people in 2D range data", ICRA 2007): consecutive beams are split
  where the range jumps, returns near the static map are removed, clusters of person size
  are kept, and the body centre is the cluster centroid pushed back by the radius offset.

Geometry: ``robot_pose`` is the true pose (x, y, theta) in the world frame and is used to
simulate the measurement; the detections are expressed in the odometry frame through
``odom_pose`` (the world frame when it is not given), at the time ``time`` they were taken.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from navkit.geometry import distances_to_static, rotate_into_frame, segment_blocked

if TYPE_CHECKING:
    from navkit.contract import LaserScan


@dataclass(frozen=True)
class Detections:
    """Pedestrian detections of one frame, in the odometry frame.

    - ``positions`` (M, 2) [m]; ``covariances`` (M, 2, 2) [m^2] of each position;
    - ``truth_ids`` (M,) int: the true pedestrian id behind each detection, -1 for a false
      alarm (for evaluation only; trackers must not read it);
    - ``time`` [s]: when the measurement was taken (earlier than "now" under latency);
    - the sensor footprint, so that a tracker knows where a target could have been seen:
      ``sensor_pose`` (3,) (x, y, heading) of the sensor in the odometry frame, ``fov`` [rad]
      the full opening angle centred on the heading, ``range_min``/``range_max`` [m].
    """

    positions: np.ndarray
    covariances: np.ndarray
    truth_ids: np.ndarray
    time: float
    sensor_pose: np.ndarray
    fov: float
    range_min: float
    range_max: float

    @classmethod
    def empty(cls, time: float = 0.0, sensor_pose: np.ndarray | None = None,
              fov: float = 2.0 * math.pi, range_min: float = 0.0,
              range_max: float = math.inf) -> Detections:
        pose = np.zeros(3) if sensor_pose is None else np.asarray(sensor_pose, dtype=float)
        return cls(np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros(0, dtype=np.int64),
                   float(time), pose, float(fov), float(range_min), float(range_max))

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    def covers(self, points: np.ndarray) -> np.ndarray:
        """True for each point (N, 2) [m, odometry frame] inside the sensor footprint."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        d = pts - self.sensor_pose[:2]
        r = np.hypot(d[:, 0], d[:, 1])
        ok = (r >= self.range_min) & (r <= self.range_max)
        if self.fov < 2.0 * math.pi:
            bearing = np.arctan2(d[:, 1], d[:, 0]) - self.sensor_pose[2]
            bearing = (bearing + math.pi) % (2.0 * math.pi) - math.pi
            ok &= np.abs(bearing) <= 0.5 * self.fov
        return ok

    def footprint_area(self) -> float:
        """Area [m^2] of the footprint (an annular sector)."""
        return 0.5 * min(self.fov, 2.0 * math.pi) * (self.range_max ** 2 - self.range_min ** 2)


class CameraDetectorConfig(BaseModel):
    """Parameters of :class:`CameraDetector`; defaults model DRL-VO's ZED camera."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    fov_deg: float = Field(90.0, gt=0, le=360, description="horizontal field of view [deg]")
    range_min: float = Field(0.3, ge=0, description="closest detectable range [m]")
    range_max: float = Field(20.0, gt=0, description="farthest detectable range [m]")
    p_detect: float = Field(0.95, gt=0, le=1,
                            description="detection probability of a fully visible person "
                                        "up to full_range")
    full_range: float = Field(8.0, ge=0, description="range up to which p_detect holds [m]")
    p_detect_far: float = Field(0.6, ge=0, le=1,
                                description="detection probability at range_max; linear "
                                            "between full_range and range_max")
    min_visible: float = Field(0.3, ge=0, le=1,
                               description="visible share of the body below which a person "
                                           "is never detected")
    occlusion_rays: int = Field(7, ge=1, le=64,
                                description="sight lines sampled across the body to measure "
                                            "the visible share")
    range_std: float = Field(0.05, ge=0, description="range noise at zero range [m]")
    range_std_per_m: float = Field(0.02, ge=0,
                                   description="growth of the range noise with range [m/m]")
    bearing_std: float = Field(0.01, ge=0, description="bearing noise [rad]")
    clutter_rate: float = Field(0.5, ge=0,
                                description="mean number of false alarms per frame (Poisson), "
                                            "uniform over the field of view")
    latency_frames: int = Field(0, ge=0, le=100,
                                description="detections are handed out this many frames late")


class LidarDetectorConfig(BaseModel):
    """Parameters of :class:`LidarDetector`."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    jump_distance: float = Field(0.2, gt=0,
                                 description="range jump between neighbouring beams that "
                                             "starts a new cluster [m]")
    min_width: float = Field(0.1, ge=0, description="narrowest cluster kept (one leg) [m]")
    max_width: float = Field(0.8, gt=0, description="widest cluster kept (a body) [m]")
    min_points: int = Field(3, ge=1, description="fewest returns in a kept cluster")
    static_clearance: float = Field(0.15, ge=0,
                                    description="returns closer than this to the static map "
                                                "are dropped as map points [m]")
    range_max: float = Field(20.0, gt=0, description="farthest cluster reported [m]")
    center_offset: float | None = Field(
        None, ge=0, description="distance from the cluster centroid back to the body centre "
                                "along the beam [m]; default pi/4 x the pedestrian radius "
                                "(the mean depth of evenly spaced returns on a circle's near "
                                "half)")
    position_std: float = Field(0.1, gt=0, description="reported position noise [m]")
    truth_distance: float = Field(0.6, gt=0,
                                  description="a cluster within this distance of a true "
                                              "pedestrian is labelled as that pedestrian "
                                              "(evaluation only) [m]")
    latency_frames: int = Field(0, ge=0, le=100,
                                description="detections are handed out this many frames late")


def _map_arrays(static_map: Any) -> tuple[np.ndarray, np.ndarray]:
    """(segments (S, 4), circles (C, 3)) from a StaticMap-like object or a pair of arrays."""
    if hasattr(static_map, "segments"):
        segs, circs = static_map.segments, static_map.circles
    else:
        segs, circs = static_map
    return (np.ascontiguousarray(segs, dtype=float).reshape(-1, 4),
            np.ascontiguousarray(circs, dtype=float).reshape(-1, 3))


def _to_odom(points_robot: np.ndarray, odom_pose: np.ndarray) -> np.ndarray:
    """Robot-frame points (N, 2) into the odometry frame given the odometry pose."""
    c, s = math.cos(odom_pose[2]), math.sin(odom_pose[2])
    x, y = points_robot[:, 0], points_robot[:, 1]
    return np.stack([odom_pose[0] + c * x - s * y, odom_pose[1] + s * x + c * y], axis=1)


def _polar_covariances(ranges: np.ndarray, angles: np.ndarray, range_std: np.ndarray,
                       bearing_std: float) -> np.ndarray:
    """Cartesian covariances (N, 2, 2) of range/bearing measurements at absolute angles."""
    c, s = np.cos(angles), np.sin(angles)
    var_r = range_std ** 2
    var_t = (ranges * bearing_std) ** 2
    cov = np.empty((ranges.shape[0], 2, 2))
    cov[:, 0, 0] = c * c * var_r + s * s * var_t
    cov[:, 1, 1] = s * s * var_r + c * c * var_t
    cov[:, 0, 1] = cov[:, 1, 0] = c * s * (var_r - var_t)
    return cov


@njit(cache=True)
def visible_fractions(sx: float, sy: float, targets: np.ndarray, radius: float,
                      candidates: np.ndarray, segments: np.ndarray, circles: np.ndarray,
                      n_static_circles: int, n_rays: int) -> np.ndarray:
    """Share of ``n_rays`` sight lines from the sensor (sx, sy) that reach each candidate.

    The sight lines end on the candidate's chord across its body, perpendicular to the line
    of sight, at offsets spread over +-0.9 ``radius`` [m]. ``circles`` holds the static circles
    first, then one circle per target (so target i is circle ``n_static_circles + i``, skipped
    for its own sight lines). Returns (len(candidates),) values in [0, 1].
    """
    out = np.zeros(candidates.shape[0])
    for c in range(candidates.shape[0]):
        i = candidates[c]
        tx = targets[i, 0]
        ty = targets[i, 1]
        dx = tx - sx
        dy = ty - sy
        d = math.hypot(dx, dy)
        if d == 0.0:
            continue
        nx = -dy / d
        ny = dx / d
        seen = 0
        for k in range(n_rays):
            off = 0.0 if n_rays == 1 else 0.9 * radius * (2.0 * k / (n_rays - 1) - 1.0)
            if not segment_blocked(sx, sy, tx + off * nx, ty + off * ny, segments, circles,
                                   n_static_circles + i):
                seen += 1
        out[c] = seen / n_rays
    return out


class _Latency:
    """A fixed delay of ``frames`` calls (0: pass-through)."""

    def __init__(self, frames: int):
        self.frames = frames
        self.queue: deque[Detections] = deque()

    def reset(self) -> None:
        self.queue.clear()

    def push(self, det: Detections) -> Detections:
        if self.frames == 0:
            return det
        self.queue.append(det)
        if len(self.queue) > self.frames:
            return self.queue.popleft()
        return Detections.empty(det.time, det.sensor_pose, det.fov, det.range_min,
                                det.range_max)


class CameraDetector:
    """Person detector of a stereo camera (DRL-VO's ZED), see :class:`CameraDetectorConfig`.

    A pedestrian is a detection candidate when its centre lies in the field of view and range.
    Its visible share ``f`` is the fraction of sight lines across its body that no wall,
    obstacle or other pedestrian blocks (:func:`visible_fractions`); it is detected with
    probability ``p(r) * f`` when ``f >= min_visible``, where ``p(r)`` is ``p_detect`` up to
    ``full_range`` and falls linearly to ``p_detect_far`` at ``range_max``. The measured range
    and bearing carry Gaussian noise (``range_std + range_std_per_m * r``, ``bearing_std``) and
    each detection reports the matching Cartesian covariance. False alarms arrive as a
    Poisson number per frame, uniform in area over the field of view.
    """

    name = "camera"

    def __init__(self, config: CameraDetectorConfig | None = None, **overrides: Any):
        base = config or CameraDetectorConfig()
        self.config = (CameraDetectorConfig(**{**base.model_dump(), **overrides})
                       if overrides else base)
        self._latency = _Latency(self.config.latency_frames)

    def reset(self) -> None:
        """Forget the frames held back by the latency."""
        self._latency.reset()

    @property
    def fov(self) -> float:
        """Full opening angle [rad]."""
        return math.radians(self.config.fov_deg)

    def clutter_density(self) -> float:
        """Mean false-alarm density [1/m^2 per frame] over the field of view."""
        c = self.config
        area = 0.5 * self.fov * (c.range_max ** 2 - c.range_min ** 2)
        return c.clutter_rate / area if area > 0 else 0.0

    def detection_probability(self, ranges: np.ndarray, visible: np.ndarray) -> np.ndarray:
        """Detection probability for ranges [m] and visible shares in [0, 1]."""
        c = self.config
        span = max(c.range_max - c.full_range, 1e-9)
        fall = np.clip((ranges - c.full_range) / span, 0.0, 1.0)
        p = c.p_detect + (c.p_detect_far - c.p_detect) * fall
        return np.where(visible >= c.min_visible, p * visible, 0.0)

    def detect(self, robot_pose: np.ndarray, ped_positions: np.ndarray, ped_radius: float,
               static_map: Any, rng: np.random.Generator, scan: LaserScan | None = None, *,
               time: float = 0.0, odom_pose: np.ndarray | None = None,
               ped_ids: np.ndarray | None = None) -> Detections:
        """Detections of one frame (``scan`` is unused by the camera).

        ``robot_pose`` (3,) true world pose; ``ped_positions`` (N, 2) world [m];
        ``ped_radius`` [m]; ``static_map`` a StaticMap or (segments, circles); ``time`` [s];
        ``odom_pose`` (3,) the robot's odometry pose (default: ``robot_pose``); ``ped_ids``
        (N,) true ids (default 0..N-1).
        """
        c = self.config
        pose = np.asarray(robot_pose, dtype=float)
        odom = pose if odom_pose is None else np.asarray(odom_pose, dtype=float)
        peds = np.asarray(ped_positions, dtype=float).reshape(-1, 2)
        ids = np.arange(len(peds)) if ped_ids is None else np.asarray(ped_ids)
        segments, circles = _map_arrays(static_map)
        half = 0.5 * self.fov

        rel = rotate_into_frame(peds, pose[0], pose[1], pose[2])
        r = np.hypot(rel[:, 0], rel[:, 1])
        b = np.arctan2(rel[:, 1], rel[:, 0])
        cand = np.flatnonzero((np.abs(b) <= half) & (r >= c.range_min) & (r <= c.range_max))
        if cand.size:
            all_circles = np.vstack([circles, np.column_stack(
                [peds, np.full(len(peds), float(ped_radius))])])
            vis = visible_fractions(pose[0], pose[1], np.ascontiguousarray(peds),
                                    float(ped_radius), cand.astype(np.int64), segments,
                                    all_circles, circles.shape[0], c.occlusion_rays)
        else:
            vis = np.zeros(0)
        p = self.detection_probability(r[cand], vis)
        hit = cand[rng.random(cand.size) < p]

        n_fa = int(rng.poisson(c.clutter_rate)) if c.clutter_rate > 0 else 0
        u = rng.random(n_fa)
        fa_r = np.sqrt(c.range_min ** 2 + u * (c.range_max ** 2 - c.range_min ** 2))
        fa_b = rng.uniform(-half, half, n_fa)

        true_r = np.concatenate([r[hit], fa_r])
        true_b = np.concatenate([b[hit], fa_b])
        r_std = c.range_std + c.range_std_per_m * true_r
        meas_r = np.maximum(true_r + r_std * rng.standard_normal(true_r.size), 0.0)
        meas_b = true_b + c.bearing_std * rng.standard_normal(true_b.size)
        truth = np.concatenate([ids[hit], np.full(n_fa, -1)]).astype(np.int64)

        order = rng.permutation(meas_r.size)
        meas_r, meas_b, truth = meas_r[order], meas_b[order], truth[order]
        pts = np.stack([meas_r * np.cos(meas_b), meas_r * np.sin(meas_b)], axis=1)
        cov = _polar_covariances(meas_r, meas_b + odom[2],
                                 c.range_std + c.range_std_per_m * meas_r, c.bearing_std)
        det = Detections(_to_odom(pts, odom), cov, truth, float(time), odom.copy(), self.fov,
                         c.range_min, c.range_max)
        return self._latency.push(det)


class LidarDetector:
    """People as clusters in a planar lidar scan, see :class:`LidarDetectorConfig`.

    Beams are grouped into runs of finite returns whose neighbouring ranges differ by less
    than ``jump_distance``; returns within ``static_clearance`` of the static map break runs
    and are dropped. A run is a person when it has at least ``min_points`` returns and its
    end points lie ``min_width`` to ``max_width`` apart. The reported centre is the run's
    centroid moved ``center_offset`` further along the beam through it. False alarms are
    whatever else passes these tests (furniture edges, merged groups).
    """

    name = "lidar"

    def __init__(self, config: LidarDetectorConfig | None = None, **overrides: Any):
        base = config or LidarDetectorConfig()
        self.config = (LidarDetectorConfig(**{**base.model_dump(), **overrides})
                       if overrides else base)
        self._latency = _Latency(self.config.latency_frames)

    def reset(self) -> None:
        """Forget the frames held back by the latency."""
        self._latency.reset()

    def clutter_density(self) -> float:
        """The lidar's false alarms are not modelled separately: 0 [1/m^2 per frame]."""
        return 0.0

    def clusters(self, scan: LaserScan, robot_pose: np.ndarray, static_map: Any,
                 ped_radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Person-sized clusters of ``scan``: (centres (K, 2) robot frame [m], widths (K,) [m])."""
        c = self.config
        ranges = np.asarray(scan.ranges, dtype=float)
        angles = scan.angles
        finite = np.isfinite(ranges) & (ranges >= scan.range_min)
        pts = np.zeros((ranges.size, 2))
        pts[finite, 0] = ranges[finite] * np.cos(angles[finite])
        pts[finite, 1] = ranges[finite] * np.sin(angles[finite])
        keep = finite.copy()
        if finite.any():
            segments, circles = _map_arrays(static_map)
            pose = np.asarray(robot_pose, dtype=float)
            cs, sn = math.cos(pose[2]), math.sin(pose[2])
            fp = pts[finite]
            world = np.stack([pose[0] + cs * fp[:, 0] - sn * fp[:, 1],
                              pose[1] + sn * fp[:, 0] + cs * fp[:, 1]], axis=1)
            near = distances_to_static(np.ascontiguousarray(world), segments, circles)
            keep[np.flatnonzero(finite)[near < c.static_clearance]] = False
        idx = np.flatnonzero(keep)
        if idx.size == 0:
            return np.zeros((0, 2)), np.zeros(0)
        # A new run starts at a gap in the kept beams or at a range jump.
        breaks = np.ones(idx.size, dtype=bool)
        breaks[1:] = (np.diff(idx) > 1) | (np.abs(np.diff(ranges[idx])) > c.jump_distance)
        label = np.cumsum(breaks) - 1
        first = np.flatnonzero(breaks)
        last = np.append(first[1:] - 1, idx.size - 1)
        count = last - first + 1
        p_first, p_last = pts[idx[first]], pts[idx[last]]
        width = np.hypot(*(p_last - p_first).T)
        n = first.size
        centroid = np.stack([np.bincount(label, pts[idx, 0], n),
                             np.bincount(label, pts[idx, 1], n)], axis=1) / count[:, None]
        ok = ((count >= c.min_points) & (width >= c.min_width) & (width <= c.max_width))
        centroid, width = centroid[ok], width[ok]
        dist = np.hypot(centroid[:, 0], centroid[:, 1])
        offset = (0.25 * math.pi * ped_radius if c.center_offset is None else c.center_offset)
        centre = centroid * ((dist + offset) / np.maximum(dist, 1e-9))[:, None]
        near_enough = np.hypot(centre[:, 0], centre[:, 1]) <= c.range_max
        return centre[near_enough], width[near_enough]

    def detect(self, robot_pose: np.ndarray, ped_positions: np.ndarray, ped_radius: float,
               static_map: Any, rng: np.random.Generator, scan: LaserScan | None = None, *,
               time: float = 0.0, odom_pose: np.ndarray | None = None,
               ped_ids: np.ndarray | None = None) -> Detections:
        """Detections of one frame from ``scan`` (required). ``rng`` is unused: the scan
        already carries the sensor noise. ``ped_positions``/``ped_ids`` only label the
        detections with the nearest true pedestrian for evaluation.
        """
        if scan is None:
            raise ValueError("the lidar detector needs a scan")
        c = self.config
        pose = np.asarray(robot_pose, dtype=float)
        odom = pose if odom_pose is None else np.asarray(odom_pose, dtype=float)
        centre, _ = self.clusters(scan, pose, static_map, ped_radius)
        peds = np.asarray(ped_positions, dtype=float).reshape(-1, 2)
        ids = np.arange(len(peds)) if ped_ids is None else np.asarray(ped_ids)
        truth = np.full(len(centre), -1, dtype=np.int64)
        if len(centre) and len(peds):
            rel = rotate_into_frame(peds, pose[0], pose[1], pose[2])
            d = np.hypot(*(centre[:, None, :] - rel[None, :, :]).transpose(2, 0, 1))
            nearest = np.argmin(d, axis=1)
            close = d[np.arange(len(centre)), nearest] < c.truth_distance
            truth[close] = ids[nearest[close]]
        cov = np.zeros((len(centre), 2, 2))
        cov[:, 0, 0] = cov[:, 1, 1] = c.position_std ** 2
        fov = min(abs(scan.angle_increment) * max(scan.ranges.shape[0] - 1, 0), 2.0 * math.pi)
        heading = scan.angle_min + 0.5 * scan.angle_increment * (scan.ranges.shape[0] - 1)
        sensor = np.array([odom[0], odom[1], odom[2] + heading])
        det = Detections(_to_odom(centre, odom), cov, truth, float(time), sensor, fov,
                         scan.range_min, min(c.range_max, scan.range_max))
        return self._latency.push(det)


#: Detectors by name.
DETECTORS: dict[str, type[CameraDetector] | type[LidarDetector]] = {
    "camera": CameraDetector,
    "lidar": LidarDetector,
}


def make_detector(name: str, **overrides: Any) -> CameraDetector | LidarDetector:
    """A detector by name ("camera" or "lidar"), its configuration fields overridden."""
    if name not in DETECTORS:
        raise ValueError(f"unknown detector '{name}'; known: {', '.join(sorted(DETECTORS))}")
    return DETECTORS[name](**overrides)
