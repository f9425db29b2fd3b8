"""The observation builder: robot-frame conversions through the odometry pose, read-only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2, OccupancyGrid, Tracks
from navkit.sim.observe import (
    SCAN_HISTORY,
    ScanHistory,
    build_observation,
    points_in_robot_frame,
    tracks_in_robot_frame,
)


def _tracks():
    cov = np.zeros((1, 4, 4))
    cov[0] = np.diag([0.01, 0.04, 0.1, 0.2])
    return Tracks(np.array([7]), np.array([[1.0, 5.0]]), np.array([[1.0, 0.0]]), cov,
                  np.array([2.0]))


def _obs(pose=(1.0, 2.0, math.pi / 2)):
    hist = ScanHistory()
    hist.restart(np.full(8, 5.0))
    hist.push(np.full(8, 4.0))
    grid = OccupancyGrid(np.ones((3, 3)), (0.0, 0.0), 1.0)
    return build_observation(
        time=1.5, step=30, dt=0.05, robot=TURTLEBOT2, twist=np.array([0.3, 0.1]),
        odom_pose=np.array(pose), history=hist, angle_min=-1.0, angle_increment=0.25,
        range_min=0.1, range_max=30.0, tracks_odom=_tracks(),
        path=np.array([[1.0, 2.0], [1.0, 3.0], [0.0, 3.0]]), subgoal=np.array([1.0, 4.0]),
        goal=np.array([-1.0, 2.0]), grid=grid), hist


def test_points_rotate_into_the_robot_frame():
    # robot at (1, 2) facing +y: a point 1 m further along +y is 1 m ahead
    p = points_in_robot_frame(np.array([[1.0, 3.0], [0.0, 2.0]]), np.array([1, 2, math.pi / 2]))
    np.testing.assert_allclose(p, [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)


def test_observation_in_robot_frame():
    obs, _ = _obs()
    np.testing.assert_allclose(obs.path, [[0, 0], [1, 0], [1, 1]], atol=1e-12)
    np.testing.assert_allclose(obs.subgoal, [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(obs.goal, [0.0, 2.0], atol=1e-12)     # to the left
    # a pedestrian at (1, 5) walking +x is 3 m ahead, moving to the robot's right
    np.testing.assert_allclose(obs.tracks.positions, [[3.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(obs.tracks.velocities, [[0.0, -1.0]], atol=1e-12)
    # x and y variances swap under a quarter turn
    np.testing.assert_allclose(np.diag(obs.tracks.covariances[0]), [0.04, 0.01, 0.2, 0.1],
                               atol=1e-12)
    assert obs.tracks.ids.tolist() == [7]
    np.testing.assert_allclose(obs.pose, [1.0, 2.0, math.pi / 2])
    assert obs.time == 1.5 and obs.step == 30 and obs.dt == 0.05


def test_scan_history_is_full_and_newest_last():
    obs, hist = _obs()
    assert len(obs.scan_history) == SCAN_HISTORY
    assert all((s == 5.0).all() for s in obs.scan_history[:-1])
    assert (obs.scan_history[-1] == 4.0).all()
    assert obs.scan.ranges is obs.scan_history[-1]
    assert obs.scan.angle_min == -1.0 and obs.scan.range_max == 30.0


def test_every_array_is_read_only():
    obs, _ = _obs()
    arrays = [obs.twist, obs.scan.ranges, *obs.scan_history, obs.path, obs.subgoal, obs.goal,
              obs.pose, obs.tracks.positions, obs.tracks.velocities, obs.tracks.covariances,
              obs.tracks.ids, obs.tracks.ages]
    for a in arrays:
        with pytest.raises(ValueError, match="read-only"):
            a[...] = 0


def test_tracker_arrays_are_not_shared():
    t = _tracks()
    r = tracks_in_robot_frame(t, np.array([0.0, 0.0, 0.0]))
    assert not np.shares_memory(r.positions, t.positions)
    assert not np.shares_memory(r.ids, t.ids)
    t.positions[0, 0] = 99.0                           # the tracker may go on writing
    assert r.positions[0, 0] == 1.0
    assert len(tracks_in_robot_frame(Tracks.empty(), np.zeros(3))) == 0


def test_history_needs_a_size():
    with pytest.raises(ValueError):
        ScanHistory(0)
