"""Camera and lidar detectors: field of view, range, occlusion, clutter and noise statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import stats

from navkit.contract import LaserScan
from navkit.geometry import cast_scan
from navkit.sensors.detector import (
    CameraDetector,
    CameraDetectorConfig,
    Detections,
    LidarDetector,
    make_detector,
)

EMPTY_SEGMENTS = np.zeros((0, 4))
EMPTY_CIRCLES = np.zeros((0, 3))
NO_MAP = (EMPTY_SEGMENTS, EMPTY_CIRCLES)
POSE = np.array([0.0, 0.0, 0.0])
RADIUS = 0.35


def camera(**overrides) -> CameraDetector:
    """A camera without clutter that always detects what it sees (unless overridden)."""
    cfg = dict(clutter_rate=0.0, p_detect=1.0, p_detect_far=1.0)
    cfg.update(overrides)
    return CameraDetector(**cfg)


def detect_many(det, peds, static=NO_MAP, n=400, seed=0, pose=POSE, **kw) -> list[Detections]:
    rng = np.random.default_rng(seed)
    return [det.detect(pose, np.asarray(peds, dtype=float), RADIUS, static, rng, **kw)
            for _ in range(n)]


def rate(frames: list[Detections], ped: int) -> float:
    return float(np.mean([ped in f.truth_ids.tolist() for f in frames]))


@pytest.mark.parametrize("ped, seen", [
    ([5.0, 0.0], True),  # ahead
    ([-5.0, 0.0], False),  # behind
    ([5.0, 5.2], False),  # 46 deg left: outside the 90 deg field of view
    ([5.0, 4.8], True),  # 43.8 deg: inside
    ([0.2, 0.0], False),  # closer than 0.3 m
    ([21.0, 0.0], False),  # beyond 20 m
    ([19.5, 0.0], True),
])
def test_field_of_view_and_range(ped, seen):
    frames = detect_many(camera(), [ped], n=5)
    assert rate(frames, 0) == (1.0 if seen else 0.0)


def test_wall_blocks_the_view():
    wall = (np.array([[3.0, -2.0, 3.0, 2.0]]), EMPTY_CIRCLES)
    frames = detect_many(camera(), [[5.0, 0.0], [5.0, 4.0]], static=wall, n=20)
    assert rate(frames, 0) == 0.0  # behind the wall
    assert rate(frames, 1) == 1.0  # the wall ends at y = 2


def test_pedestrians_occlude_each_other():
    # Pedestrian 1 hides fully behind 0; pedestrian 2 is half hidden behind 0.
    peds = [[3.0, 0.0], [6.0, 0.0], [6.0, 0.7]]
    frames = detect_many(camera(), peds, n=600)
    assert rate(frames, 0) == 1.0
    assert rate(frames, 1) == 0.0
    assert 0.3 < rate(frames, 2) < 0.9  # partly visible: detected with p = visible share


def test_detection_probability_falls_with_range():
    det = camera(p_detect=0.9, p_detect_far=0.5, full_range=8.0)
    frames = detect_many(det, [[4.0, -3.0], [19.0, 3.0]], n=2000)
    assert rate(frames, 0) == pytest.approx(0.9, abs=0.035)
    expected_far = 0.9 + (0.5 - 0.9) * (math.hypot(19.0, 3.0) - 8.0) / 12.0
    assert rate(frames, 1) == pytest.approx(expected_far, abs=0.035)


def test_noise_statistics_and_reported_covariance():
    det = camera(range_std=0.05, range_std_per_m=0.02, bearing_std=0.01)
    frames = detect_many(det, [[10.0, 0.0]], n=1500)
    z = np.vstack([f.positions for f in frames])
    assert z[:, 0].mean() == pytest.approx(10.0, abs=0.02)
    assert z[:, 0].std() == pytest.approx(0.25, rel=0.1)  # range: 0.05 + 0.02 * 10
    assert z[:, 1].std() == pytest.approx(0.10, rel=0.1)  # tangential: 10 m * 0.01 rad
    cov = frames[0].covariances[0]
    assert math.sqrt(cov[0, 0]) == pytest.approx(0.25, rel=0.05)
    assert math.sqrt(cov[1, 1]) == pytest.approx(0.10, rel=0.05)


def test_clutter_is_poisson_and_uniform_over_the_field_of_view():
    det = CameraDetector(clutter_rate=3.0)
    frames = detect_many(det, np.zeros((0, 2)), n=1500)
    counts = np.array([len(f) for f in frames])
    assert counts.mean() == pytest.approx(3.0, rel=0.06)
    assert counts.var() == pytest.approx(3.0, rel=0.2)  # Poisson: variance = mean
    z = np.vstack([f.positions for f in frames])
    truth = np.concatenate([f.truth_ids for f in frames])
    assert (truth == -1).all()
    assert frames[0].covers(z).mean() > 0.97  # inside the footprint (up to the noise)
    r = np.hypot(z[:, 0], z[:, 1])
    b = np.arctan2(z[:, 1], z[:, 0])
    half = math.radians(45.0)
    # uniform in bearing, and uniform in area: r^2 uniform on [0.3^2, 20^2]
    assert stats.kstest(b, stats.uniform(-half, 2 * half).cdf).pvalue > 1e-3
    assert stats.kstest(r[r < 19] ** 2, stats.uniform(0.09, 19 ** 2 - 0.09).cdf).pvalue > 1e-3
    assert det.clutter_density() == pytest.approx(3.0 / (0.25 * math.pi * (400 - 0.09)))


def test_latency_hands_out_old_frames():
    det = camera(latency_frames=2)
    rng = np.random.default_rng(0)
    out = [det.detect(POSE, np.array([[5.0, 0.0]]), RADIUS, NO_MAP, rng, time=0.1 * k)
           for k in range(5)]
    assert [len(d) for d in out] == [0, 0, 1, 1, 1]
    assert [d.time for d in out[2:]] == pytest.approx([0.0, 0.1, 0.2])
    det.reset()
    assert len(det.detect(POSE, np.array([[5.0, 0.0]]), RADIUS, NO_MAP, rng)) == 0


def test_detections_in_the_odometry_frame():
    """Measured from the true pose, expressed through the odometry pose."""
    det = camera(range_std=0.0, range_std_per_m=0.0, bearing_std=0.0)
    rng = np.random.default_rng(0)
    pose = np.array([2.0, 1.0, math.pi / 2])
    odom = np.array([0.0, 0.0, 0.0])
    out = det.detect(pose, np.array([[2.0, 4.0]]), RADIUS, NO_MAP, rng, odom_pose=odom,
                     ped_ids=np.array([42]))
    np.testing.assert_allclose(out.positions, [[3.0, 0.0]], atol=1e-12)  # 3 m straight ahead
    assert out.truth_ids.tolist() == [42]
    np.testing.assert_allclose(out.sensor_pose, odom)


def test_config_is_strict_and_documented():
    with pytest.raises(ValidationError):
        CameraDetectorConfig(fov=90)
    for name, field in CameraDetectorConfig.model_fields.items():
        assert field.description, name
    with pytest.raises(ValueError, match="unknown detector"):
        make_detector("radar")


def lidar_scan(peds, segments=EMPTY_SEGMENTS, pose=POSE, beams=1080, noise=0.0, seed=0):
    peds = np.asarray(peds, dtype=float).reshape(-1, 2)
    circles = np.column_stack([peds, np.full(len(peds), RADIUS)]) if len(peds) else EMPTY_CIRCLES
    fov = math.radians(270.0)
    ranges = cast_scan(pose[0], pose[1], pose[2], fov, beams, 30.0, segments, circles)
    ranges = ranges + noise * np.random.default_rng(seed).standard_normal(beams)
    return LaserScan(ranges, -0.5 * fov, fov / (beams - 1), 0.1, 30.0)


def test_lidar_finds_people_and_ignores_the_map():
    walls = np.array([[-10.0, 4.0, 10.0, 4.0], [6.0, -10.0, 6.0, 10.0]])
    peds = [[3.0, 1.0], [2.0, -2.0], [4.0, 3.0]]  # the last one touches the wall y = 4
    scan = lidar_scan(peds, walls, noise=0.01)
    det = LidarDetector()
    out = det.detect(POSE, np.array(peds), RADIUS, (walls, EMPTY_CIRCLES), None, scan)
    assert sorted(out.truth_ids.tolist()) == [0, 1, 2]
    for p, i in zip(out.positions, out.truth_ids, strict=True):
        assert np.hypot(*(p - np.array(peds[i]))) < 0.1  # centre from centroid + offset
    assert out.fov == pytest.approx(math.radians(270.0))


def test_lidar_rejects_wide_and_tiny_objects():
    # A 1.5 m wide box and a 4 cm pole are not people.
    box = np.array([[4.0, -0.75, 4.0, 0.75], [4.0, 0.75, 4.5, 0.75], [4.0, -0.75, 4.5, -0.75]])
    scan_box = lidar_scan([], box)
    det = LidarDetector(static_clearance=0.0)
    assert len(det.detect(POSE, np.zeros((0, 2)), RADIUS, NO_MAP, None, scan_box)) == 0
    pole = lidar_scan(np.zeros((0, 2)))
    ranges = pole.ranges.copy()
    ranges[540:542] = 3.0  # two beams: 4 cm at 3 m
    thin = LaserScan(ranges, pole.angle_min, pole.angle_increment, 0.1, 30.0)
    assert len(det.detect(POSE, np.zeros((0, 2)), RADIUS, NO_MAP, None, thin)) == 0


def test_lidar_splits_people_at_range_jumps():
    # One person in front of another, partly overlapping in bearing.
    peds = [[2.0, 0.0], [4.0, 0.5]]
    out = LidarDetector().detect(POSE, np.array(peds), RADIUS, NO_MAP, None, lidar_scan(peds))
    assert sorted(out.truth_ids.tolist()) == [0, 1]


def test_lidar_needs_a_scan():
    with pytest.raises(ValueError, match="needs a scan"):
        LidarDetector().detect(POSE, np.zeros((0, 2)), RADIUS, NO_MAP, None)
