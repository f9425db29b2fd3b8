"""Regulated pure pursuit: carrot, speed regulation, arc collision check and a short episode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2, Unicycle
from navkit.planners import RPPPlanner
from navkit.planners.rpp import arc_collision, carrot, regulated_speed
from navkit.testing import synthetic_observation

NONE = np.zeros((0, 2))


def test_carrot_is_the_first_path_point_beyond_the_lookahead() -> None:
    path = np.array([[-1.0, 0.5], [3.0, 0.5]])
    c = carrot(path, np.array([9.0, 9.0]), 0.6)
    assert math.hypot(*c) == pytest.approx(0.6, abs=0.03)
    assert c[1] == pytest.approx(0.5) and c[0] > 0.0
    # the path ends within the lookahead: its last point
    np.testing.assert_allclose(carrot(np.array([[0.0, 0.0], [0.2, 0.1]]), np.zeros(2), 0.6),
                               [0.2, 0.1], atol=1e-9)
    # no path: the sub-goal
    np.testing.assert_allclose(carrot(NONE, np.array([1.0, 2.0]), 0.6), [1.0, 2.0])


def test_regulation_by_curvature_proximity_and_approach() -> None:
    p = RPPPlanner.Params()
    assert regulated_speed(0.5, 0.0, math.inf, 10.0, p) == pytest.approx(0.5)
    # radius 0.45 m, half of the 0.9 m minimum radius: half speed
    assert regulated_speed(0.5, 1 / 0.45, math.inf, 10.0, p) == pytest.approx(0.25)
    # radius 0.6 m: 2/3 speed; 0.15 m clearance, half the scaling distance: half speed wins
    assert regulated_speed(0.5, 1 / 0.6, math.inf, 10.0, p) == pytest.approx(0.5 / 0.9 * 0.6)
    assert regulated_speed(0.5, 0.0, 0.15, 10.0, p) == pytest.approx(0.25)
    # never below the minimum regulated speed, except near the goal
    assert regulated_speed(0.5, 10.0, 0.01, 10.0, p) == pytest.approx(0.25)
    assert regulated_speed(0.5, 0.0, math.inf, 0.3, p) == pytest.approx(0.25)
    assert regulated_speed(0.5, 0.0, math.inf, 0.0, p) == pytest.approx(0.05)
    off = RPPPlanner.Params(use_regulated_linear_velocity_scaling=False,
                            use_cost_regulated_linear_velocity_scaling=False)
    assert regulated_speed(0.5, 10.0, 0.01, 10.0, off) == pytest.approx(0.5)


def test_arc_collision_finds_the_first_contact() -> None:
    wall = np.array([[1.0, y] for y in np.linspace(-1.0, 1.0, 41)])
    t = arc_collision(0.5, 0.0, 3.0, 0.05, 10.0, wall, 0.3, NONE, NONE, np.zeros(0))
    assert t == pytest.approx(1.45, abs=0.051)  # the disc touches x = 1 at x = 0.7
    # shorter projection, or capped by the carrot distance: no contact
    assert arc_collision(0.5, 0.0, 1.0, 0.05, 10.0, wall, 0.3, NONE, NONE,
                         np.zeros(0)) == math.inf
    assert arc_collision(0.5, 0.0, 3.0, 0.05, 0.5, wall, 0.3, NONE, NONE,
                         np.zeros(0)) == math.inf
    # a pedestrian crossing the path at constant velocity is met where it will be
    ped_p, ped_v = np.array([[1.0, -1.0]]), np.array([[0.0, 0.5]])
    t = arc_collision(0.5, 0.0, 3.0, 0.05, 10.0, NONE, 0.3, ped_p, ped_v, np.array([0.35]))
    assert 1.0 < t < 2.0
    assert arc_collision(0.5, 0.0, 3.0, 0.05, 10.0, NONE, 0.3, ped_p, -ped_v,
                         np.array([0.35])) == math.inf


def test_rotates_to_a_carrot_behind_and_stops_before_a_wall() -> None:
    planner = RPPPlanner()
    planner.reset(TURTLEBOT2, np.array([-3.0, 0.2]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (-3.0, 0.2)))
    assert cmd.v == 0.0 and cmd.w > 0.0 and cmd.debug.info["rotating"] == 1.0
    planner.reset(TURTLEBOT2, np.array([3.0, 0.0]), seed=0)
    wall = np.array([[0.6, -2.0, 0.6, 2.0]])
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (3.0, 0.0), segments=wall))
    assert (cmd.v, cmd.w) == (0.0, 0.0) and cmd.debug.fallback == "collision imminent"
    free = planner.act(synthetic_observation((0.0, 0.0, 0.0), (3.0, 0.0)))
    assert free.v == pytest.approx(TURTLEBOT2.v_max) and free.debug.fallback is None


def test_episode_follows_an_l_shaped_path_to_the_goal() -> None:
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    planner = RPPPlanner()
    planner.reset(TURTLEBOT2, path[-1], seed=0)
    robot = Unicycle(TURTLEBOT2, (0.0, 0.0, 0.0))
    worst = 0.0
    for k in range(200):
        obs = synthetic_observation(robot.pose, path[-1], path=path, twist=robot.twist,
                                    dt=0.1, step=k)
        cmd = planner.act(obs)
        robot.apply(cmd.v, cmd.w, 0.1)
        x, y = robot.pose[:2]
        # distance to the L: the robot tracks the path, cutting the corner a little
        worst = max(worst, min(abs(y) if x <= 2.0 else math.hypot(x - 2.0, y),
                               abs(x - 2.0) if y >= 0.0 else math.hypot(x - 2.0, y)))
        if math.hypot(x - 2.0, y - 2.0) < 0.1:
            break
    assert math.hypot(robot.pose[0] - 2.0, robot.pose[1] - 2.0) < 0.1
    assert worst < 0.25
