"""Shared planner helpers: the velocity-obstacle cone test, scan reduction, unicycle mapping."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from navkit.contract import TURTLEBOT2, LaserScan, Tracks
from navkit.planners.common import (
    holonomic_to_unicycle,
    in_velocity_obstacle,
    nearby_tracks,
    obstacle_points,
    pedestrian_radii,
    preferred_velocity,
    time_to_collision,
)

coord = st.floats(-5.0, 5.0, allow_nan=False)
# relative speeds of 0 or at least 1 um/s: below that the squared speed is subnormal and the
# checks' products (a speed of 1e-160 m/s times a time of 1e159 s) lose the precision the
# 1e-6 m tolerances ask for, though the time itself stays right to that relative precision
speed = st.floats(-3.0, 3.0, allow_nan=False).filter(lambda v: v == 0.0 or abs(v) >= 1e-6)
radius = st.floats(0.1, 1.5, allow_nan=False)


def _min_distance(px, py, vx, vy, t_max):
    """Closest approach of the ray v t (0 <= t <= t_max) to the point p."""
    vv = vx * vx + vy * vy
    t = 0.0 if vv == 0.0 else min(max((vx * px + vy * py) / vv, 0.0), t_max)
    return math.hypot(vx * t - px, vy * t - py)


@settings(max_examples=300, deadline=None)
@given(coord, coord, speed, speed, radius)
def test_time_to_collision_matches_the_ray(px, py, vx, vy, r):
    d = math.hypot(px, py)
    assume(abs(d - r) > 1e-3)
    tc = time_to_collision(px, py, vx, vy, r)
    if d < r:
        approaching = vx * px + vy * py > 0.0
        assert tc == (0.0 if approaching else math.inf)
        return
    if math.isinf(tc):
        assert _min_distance(px, py, vx, vy, 1e9) >= r - 1e-6
    else:
        assert tc >= 0.0
        assert abs(math.hypot(vx * tc - px, vy * tc - py) - r) < 1e-6
        # nothing earlier touches the disc
        assert _min_distance(px, py, vx, vy, tc * (1.0 - 1e-6)) >= r - 1e-6


@settings(max_examples=300, deadline=None)
@given(coord, coord, speed, speed, radius)
def test_untruncated_vo_is_the_collision_cone(px, py, vx, vy, r):
    d = math.hypot(px, py)
    assume(d > r + 1e-3 and math.hypot(vx, vy) > 1e-3)
    half = math.asin(r / d)
    angle = abs((math.atan2(vy, vx) - math.atan2(py, px) + math.pi) % (2 * math.pi) - math.pi)
    assume(abs(angle - half) > 1e-6)
    assert in_velocity_obstacle(px, py, vx, vy, r, math.inf) == (angle < half)


@settings(max_examples=300, deadline=None)
@given(coord, coord, speed, speed, radius, st.floats(0.1, 5.0))
def test_truncated_vo_is_a_collision_within_the_horizon(px, py, vx, vy, r, horizon):
    assume(math.hypot(px, py) > r + 1e-3)
    gap = _min_distance(px, py, vx, vy, horizon) - r
    assume(abs(gap) > 1e-6)
    assert in_velocity_obstacle(px, py, vx, vy, r, horizon) == (gap < 0.0)


def _scan(ranges: np.ndarray) -> LaserScan:
    n = len(ranges)
    fov = math.radians(270)
    return LaserScan(ranges, -fov / 2, fov / (n - 1), 0.1, 30.0)


def test_obstacle_points_keep_the_nearest_return_per_sector() -> None:
    rng = np.random.default_rng(3)
    ranges = rng.uniform(0.05, 6.0, 1080)
    ranges[rng.random(1080) < 0.2] = np.inf
    scan = _scan(ranges)
    exclude = np.array([[1.0, 0.5], [-0.5, 2.0]])
    pts = obstacle_points(scan, 4.0, 36, exclude=exclude, exclude_radius=0.6)
    # brute force
    a = scan.angles
    ok = np.isfinite(ranges) & (ranges <= 4.0) & (ranges >= 0.1)
    xy = np.stack([ranges * np.cos(a), ranges * np.sin(a)], axis=1)
    far = (np.hypot(*(xy[:, None, :] - exclude[None]).transpose(2, 0, 1)) > 0.6).all(axis=1)
    ok &= far
    sector = np.minimum(((a + np.pi) % (2 * np.pi) / (2 * np.pi) * 36).astype(int), 35)
    expected = []
    for s in range(36):
        idx = np.nonzero(ok & (sector == s))[0]
        if idx.size:
            expected.append(xy[idx[np.argmin(ranges[idx])]])
    np.testing.assert_allclose(pts, np.array(expected), atol=1e-12)


def test_obstacle_points_of_an_empty_scan() -> None:
    assert obstacle_points(_scan(np.full(1080, np.inf)), 3.0, 72).shape == (0, 2)


def test_holonomic_to_unicycle() -> None:
    r = TURTLEBOT2
    assert holonomic_to_unicycle(np.array([0.3, 0.0]), r, 0.5) == (0.3, 0.0)
    v, w = holonomic_to_unicycle(np.array([0.0, 0.4]), r, 0.5)
    assert abs(v) < 1e-12 and w == r.w_max
    v, w = holonomic_to_unicycle(np.array([-0.4, -0.01]), r, 0.5)
    assert v == 0.0 and w == -r.w_max
    v, w = holonomic_to_unicycle(np.array([0.4, 0.4]), r, 2.0)
    assert math.isclose(v, 0.4) and math.isclose(w, math.pi / 4 / 2.0)
    assert holonomic_to_unicycle(np.zeros(2), r, 0.5, fallback_heading=0.5) == (0.0, 1.0)
    assert holonomic_to_unicycle(np.array([5.0, 0.0]), r, 0.5) == (r.v_max, 0.0)


def test_preferred_velocity_slows_near_the_goal() -> None:
    np.testing.assert_allclose(preferred_velocity(np.array([2.0, 0.0]), np.array([5.0, 0.0]),
                                                  0.5, 1.0), [0.5, 0.0])
    np.testing.assert_allclose(preferred_velocity(np.array([0.0, 0.5]), np.array([0.0, 0.5]),
                                                  0.5, 1.0), [0.0, 0.25])
    np.testing.assert_allclose(preferred_velocity(np.zeros(2), np.zeros(2), 0.5, 1.0), [0, 0])


def _tracks(positions, covs) -> Tracks:
    n = len(positions)
    return Tracks(np.arange(n), np.array(positions, dtype=float), np.zeros((n, 2)),
                  np.array(covs, dtype=float), np.ones(n))


def test_pedestrian_radii_grow_with_the_largest_position_deviation() -> None:
    c1 = np.diag([0.04, 0.01, 1.0, 1.0])
    rot = np.eye(4)
    a = 0.7
    rot[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    c2 = rot @ c1 @ rot.T
    tr = _tracks([[1.0, 0.0], [2.0, 0.0]], [c1, c2])
    np.testing.assert_allclose(pedestrian_radii(tr, np.array([0, 1]), 0.3, 2.0), [0.7, 0.7])


def test_nearby_tracks_nearest_first() -> None:
    tr = _tracks([[3.0, 0.0], [1.0, 0.0], [9.0, 0.0], [2.0, 0.0]], np.zeros((4, 4, 4)))
    assert list(nearby_tracks(tr, 5.0)) == [1, 3, 0]
    assert list(nearby_tracks(tr, 5.0, limit=2)) == [1, 3]
    assert nearby_tracks(Tracks.empty(), 5.0).shape == (0,)
