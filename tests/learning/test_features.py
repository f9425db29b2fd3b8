"""The DRL-VO observation against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.learning.features import (
    FLAT_SIZE,
    FeatureConfig,
    beam_window,
    drlvo_features,
    flat_from_parts,
    lidar_rows,
    pedestrian_grids,
    pool_sectors,
    subgoal_feature,
    tile_lidar,
)


def test_front_window_is_720_beams_of_the_utm30lx(scan_1080):
    amin, inc = scan_1080
    w = beam_window(1080, amin, inc, "front")
    assert (w.start, w.stop) == (180, 900)
    angles = amin + inc * np.arange(1080)[w]
    assert np.all(np.abs(angles) <= math.pi / 2)
    assert beam_window(1080, amin, inc, "full") == slice(0, 1080)
    # the exact 0.25 deg convention (beam k at -135 + k/4 deg) gives 720 beams too
    w2 = beam_window(1080, amin, math.radians(0.25), "front")
    assert w2.stop - w2.start == 720


def test_pool_sectors_min_and_mean_of_nine_beams():
    r = np.arange(720, dtype=float)
    lo, mean = pool_sectors(r, 80)
    assert lo.shape == mean.shape == (80,)
    assert lo[0] == 0 and lo[1] == 9 and lo[79] == 711
    assert mean[0] == pytest.approx(4.0) and mean[79] == pytest.approx(715.0)


def test_lidar_rows_by_hand(scan_1080):
    amin, inc = scan_1080
    # scan k (oldest first) reads k + 1 metres everywhere; the front beam 180 of the newest
    # scan reads 0.3 m, so its first sector has min 0.3 and mean (0.3 + 8 * 10) / 9
    history = [np.full(1080, k + 1.0) for k in range(10)]
    history[-1] = history[-1].copy()
    history[-1][180] = 0.3
    rows = lidar_rows(history, amin, inc, 30.0)
    assert rows.shape == (20, 80) and rows.dtype == np.float32
    for k in range(9):
        assert np.allclose(rows[2 * k], (k + 1) / 15 - 1, atol=1e-6)
        assert np.allclose(rows[2 * k + 1], (k + 1) / 15 - 1, atol=1e-6)
    assert rows[18, 0] == pytest.approx(0.3 / 15 - 1, abs=1e-6)
    assert rows[19, 0] == pytest.approx((0.3 + 80.0) / 9 / 15 - 1, abs=1e-6)
    assert rows[18, 1] == pytest.approx(10 / 15 - 1, abs=1e-6)


def test_invalid_returns_documented_choice(scan_1080):
    amin, inc = scan_1080
    scan = np.full(1080, np.inf)
    scan[180:189] = [np.nan, 3.0, np.inf, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0]
    free = lidar_rows([scan], amin, inc, 30.0)  # default: no return = free to range_max
    assert free[0, 0] == pytest.approx(3.0 / 15 - 1, abs=1e-6)
    assert free[1, 0] == pytest.approx((7 * 3.0 + 2 * 30.0) / 9 / 15 - 1, abs=1e-6)
    assert np.allclose(free[:, 1:], 1.0)
    zero = lidar_rows([scan], amin, inc, 30.0, FeatureConfig(invalid="zero"))  # the original
    assert zero[0, 0] == pytest.approx(-1.0)
    assert np.allclose(zero[:, 1:], -1.0)
    # a short range maximum (Jackal's 10 m lidar) scales to 10 / 15 - 1
    assert lidar_rows([np.full(1080, np.inf)], amin, inc, 10.0)[0, 0] == pytest.approx(
        10 / 15 - 1, abs=1e-6)


def test_short_history_is_padded_with_the_oldest_scan(scan_1080):
    amin, inc = scan_1080
    rows = lidar_rows([np.full(1080, 6.0), np.full(1080, 12.0)], amin, inc, 30.0)
    assert np.allclose(rows[:18], 6.0 / 15 - 1)
    assert np.allclose(rows[18:], 12.0 / 15 - 1)


def test_ranges_beyond_the_scale_are_clipped(scan_1080):
    amin, inc = scan_1080
    assert np.allclose(lidar_rows([np.full(1080, 45.0)], amin, inc, 60.0), 1.0)


def test_tiling_repeats_the_twenty_rows():
    rows = np.arange(20 * 80, dtype=np.float32).reshape(20, 80)
    img = tile_lidar(rows)
    assert img.shape == (80, 80)
    for k in range(80):
        assert np.array_equal(img[k], rows[k % 20])
    # the original's repmat of the flattened 1600 values, reshaped to 80 x 80
    assert np.array_equal(img, np.tile(rows.ravel(), 4).reshape(80, 80))


def test_pedestrian_grid_cells_by_hand():
    pos = np.array([[0.3, 0.1], [20.0, -10.0], [-0.1, 0.0], [5.0, 10.5], [7.6, -2.4]])
    vel = np.array([[1.0, -0.5], [0.2, 0.4], [1.0, 1.0], [1.0, 1.0], [3.0, -4.0]])
    g = pedestrian_grids(pos, vel)
    assert g.shape == (2, 80, 80) and g.dtype == np.float32
    # (0.3, 0.1): row floor(0.3 / 0.25) = 1, col floor((10 - 0.1) / 0.25) = 39
    assert g[0, 1, 39] == pytest.approx(0.5) and g[1, 1, 39] == pytest.approx(-0.25)
    # the far corner (20, -10) falls in the last row and column
    assert g[0, 79, 79] == pytest.approx(0.1) and g[1, 79, 79] == pytest.approx(0.2)
    # (7.6, -2.4): row 30, col floor(12.4 / 0.25) = 49; velocity / 2 clipped to [-1, 1]
    assert g[0, 30, 49] == pytest.approx(1.0) and g[1, 30, 49] == pytest.approx(-1.0)
    # behind the robot and beyond |y| = 10: not in the grid
    assert np.count_nonzero(g[0]) == 3


def test_two_pedestrians_in_one_cell():
    pos = np.array([[2.1, 0.05], [2.2, 0.2]])  # same cell (8, 39); the first is nearer
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    assert pedestrian_grids(pos, vel)[0, 8, 39] == pytest.approx(0.5)  # nearest kept
    last = pedestrian_grids(pos, vel, FeatureConfig(overlap="last"))  # the original
    assert last[0, 8, 39] == pytest.approx(-0.5)
    rev = pedestrian_grids(pos[::-1], vel[::-1])
    assert rev[0, 8, 39] == pytest.approx(0.5)


def test_subgoal_normalised_and_clipped():
    assert np.allclose(subgoal_feature(np.array([1.0, -3.0])), [0.5, -1.0])
    assert np.allclose(subgoal_feature(np.array([0.5, 0.5]), FeatureConfig(lookahead=1.0)),
                       [0.5, 0.5])


def test_features_of_an_observation(observation):
    peds = np.array([[3.0, 1.0, -0.8, 0.2]])
    obs = observation(pedestrians=peds, segments=np.array([[2.0, -3.0, 2.0, -1.0]]))
    f = drlvo_features(obs)
    assert f.lidar.shape == (20, 80) and f.peds.shape == (2, 80, 80) and f.goal.shape == (2,)
    flat = f.flat()
    assert flat.shape == (FLAT_SIZE,) == (19202,) and flat.dtype == np.float32
    assert flat.min() >= -1.0 and flat.max() <= 1.0
    img = flat[:-2].reshape(3, 80, 80)
    assert np.array_equal(img[0], tile_lidar(f.lidar))  # channel order: lidar, vx, vy
    # the pedestrian at (3, 1) in the robot frame: row 12, col 36
    assert img[1, 12, 36] == pytest.approx(-0.4) and img[2, 12, 36] == pytest.approx(0.1)
    assert np.allclose(flat[-2:], obs.subgoal / 2.0)
    # batch assembly from the parts gives the same vector
    again = flat_from_parts(f.lidar[None], f.peds[None], f.goal[None])[0]
    assert np.array_equal(again, flat)


def test_bad_config_values():
    with pytest.raises(ValueError, match="fov"):
        FeatureConfig(fov="back")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="positive"):
        FeatureConfig(n_scans=0)


def test_visible_subgoal_keeps_a_reachable_pursuit_point(observation):
    from navkit.learning.features import visible_subgoal

    obs = observation(pose=(0.0, 0.0, 0.0), goal=(5.0, 0.0))
    assert np.array_equal(visible_subgoal(obs), obs.subgoal)


def test_visible_subgoal_does_not_cut_the_corner_of_a_door_post(observation):
    """A wall ends at (1, 0.5); the path goes up past its end, then east. The 2 m pursuit
    point lies behind the post (the straight line to it passes 5 cm from the corner); the
    visible sub-goal is an earlier path point that the robot's disc reaches in a line."""
    from navkit.learning.features import DEFAULT, FeatureConfig, drlvo_features, visible_subgoal

    wall = np.array([[1.0, -5.0, 1.0, 0.5]])
    path = np.vstack([np.linspace((0.0, 0.0), (0.0, 1.0), 11),
                      np.linspace((0.1, 1.0), (3.0, 1.0), 30)])
    obs = observation(pose=(0.0, 0.0, 0.0), goal=(3.0, 1.0), segments=wall, path=path)
    sub = visible_subgoal(obs)
    assert np.hypot(*(obs.subgoal - (1.8, 1.0))) < 1e-9  # the pursuit point, behind the post
    assert not np.allclose(sub, obs.subgoal)
    assert np.min(np.hypot(*(path - sub).T)) < 1e-9  # a point of the path
    # the segment to it keeps the robot's radius from the wall (robot frame = map frame here)
    t = np.linspace(0.0, 1.0, 200)[:, None] * sub[None, :]
    corner_gap = np.hypot(t[:, 0] - 1.0, t[:, 1] - 0.5).min()
    assert corner_gap >= obs.robot.radius - 0.1  # the grid's 0.1 m cells
    assert np.hypot(*sub) > 0.5  # still ahead, not the robot's own position
    visible = FeatureConfig(subgoal="visible")
    got = drlvo_features(obs, visible).goal
    assert np.allclose(got, np.clip(sub / visible.lookahead, -1, 1), atol=1e-6)
    paper = drlvo_features(obs, DEFAULT).goal  # the default is the paper's pursuit point
    assert np.allclose(paper, np.clip(obs.subgoal / DEFAULT.lookahead, -1, 1), atol=1e-6)


def test_visible_subgoal_margin_keeps_the_segment_farther_from_a_corner(observation):
    """A wall ends at (1, 0.6) and the path passes its end 0.4 m away: the straight line to
    the pursuit point keeps the robot's radius (0.3 m) but not 0.3 m more, so a margin pulls
    the sub-goal back to a path point whose segment keeps radius + margin."""
    from navkit.learning.features import FeatureConfig, drlvo_features, visible_subgoal

    wall = np.array([[1.0, -5.0, 1.0, 0.6]])
    path = np.vstack([np.linspace((0.0, 0.0), (0.0, 1.0), 11),
                      np.linspace((0.1, 1.0), (3.0, 1.0), 30)])
    obs = observation(pose=(0.0, 1.0, 0.0), goal=(3.0, 1.0), segments=wall, path=path[10:])
    assert np.array_equal(visible_subgoal(obs), obs.subgoal)  # 0.4 m from the corner
    sub = visible_subgoal(obs, margin=0.3)
    assert not np.allclose(sub, obs.subgoal) and np.hypot(*sub) < np.hypot(*obs.subgoal)
    margin = FeatureConfig(subgoal="visible", subgoal_margin=0.3)
    assert np.allclose(drlvo_features(obs, margin).goal, sub / margin.lookahead, atol=1e-6)
    with pytest.raises(ValueError, match="subgoal_margin"):
        FeatureConfig(subgoal_margin=-0.1)


def test_feature_files_from_before_the_subgoal_key_read_as_pursuit():
    from navkit.learning.features import FeatureConfig

    old = FeatureConfig().to_dict()
    del old["subgoal"]
    assert FeatureConfig.from_dict(old).subgoal == "pursuit"
    assert FeatureConfig().subgoal == "pursuit"
    with pytest.raises(ValueError, match="subgoal"):
        FeatureConfig(subgoal="nearest")
