"""Sampling VO / RVO, the social force and pure pursuit planners."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import JACKAL, TURTLEBOT2
from navkit.planners import PurePursuitPlanner, RVOPlanner, SocialForcePlanner, VOPlanner
from navkit.planners.common import time_to_collision
from navkit.planners.sfm import obstacle_force, pedestrian_force
from navkit.planners.vo import select_velocity, velocity_samples
from navkit.testing import synthetic_observation


def test_velocity_samples() -> None:
    s = velocity_samples(0.5, 5, 36)
    assert s.shape == (181, 2)
    np.testing.assert_allclose(s[0], [0.0, 0.0])
    assert np.hypot(*s.T).max() == pytest.approx(0.5)


def test_select_velocity_prefers_the_free_sample_nearest_the_preference() -> None:
    samples = np.array([[0.5, 0.0], [0.45, 0.2], [0.45, -0.2], [0.0, 0.0]])
    pos = np.array([[2.0, 0.0]])
    vel = np.zeros((1, 2))
    args = (pos, vel, np.array([0.7]), np.array([5.0]), np.array([False]), np.zeros(2), 1.0)
    k, free, _ = select_velocity(samples, samples[0], *args)
    assert free and k in (1, 2)  # straight ahead collides within 5 s, both sides pass
    # with a short horizon straight ahead is free again
    k, free, _ = select_velocity(samples, samples[0], pos, vel, np.array([0.7]),
                                 np.array([1.0]), np.array([False]), np.zeros(2), 1.0)
    assert free and k == 0


def test_select_velocity_penalises_early_collisions_when_nothing_is_free() -> None:
    samples = np.array([[0.5, 0.0], [0.2, 0.0]])
    k, free, tc = select_velocity(samples, samples[0], np.array([[1.5, 0.0]]), np.zeros((1, 2)),
                                  np.array([0.7]), np.array([10.0]), np.array([False]),
                                  np.zeros(2), 1.0)
    assert not free and k == 1  # the slower one collides later
    assert tc == pytest.approx(time_to_collision(1.5, 0.0, 0.2, 0.0, 0.7))


def test_rvo_tests_candidates_against_the_shifted_cone() -> None:
    # robot at 0.5 m/s towards a pedestrian 4 m ahead walking at -0.5 m/s, radius 0.7: a
    # candidate v is tested as 2 v - v_A, so a sidestep of 0.15 m/s counts double for RVO
    current = np.array([0.5, 0.0])
    samples = np.array([[0.5, 0.0], [0.5, 0.15], [0.0, 0.0]])
    args = (np.array([[4.0, 0.0]]), np.array([[-0.5, 0.0]]), np.array([0.7]), np.array([5.0]))
    k_vo, free_vo, _ = select_velocity(samples, samples[0], *args, np.array([False]), current,
                                       1.0)
    k_rvo, free_rvo, _ = select_velocity(samples, samples[0], *args, np.array([True]), current,
                                         1.0)
    assert free_vo and k_vo == 2  # only standing still avoids the VO within 5 s
    assert free_rvo and k_rvo == 1


@pytest.mark.parametrize("cls", [VOPlanner, RVOPlanner])
def test_vo_planners_avoid_a_head_on_pedestrian(cls) -> None:
    planner = cls()
    planner.reset(TURTLEBOT2, np.array([8.0, 0.0]), seed=0)
    obs = synthetic_observation((0.0, 0.0, 0.0), (8.0, 0.0), twist=(0.4, 0.0),
                                pedestrians=np.array([[2.5, 0.0, -0.5, 0.0]]))
    cmd = planner.act(obs)
    assert cmd.debug.info["free"] == 1.0
    assert abs(cmd.debug.sample[1]) > 0.05 and cmd.w != 0.0
    # the command's own velocity (v along the heading) does not hit the pedestrian soon
    rel = np.array([cmd.v, 0.0]) - obs.tracks.velocities[0]
    r = TURTLEBOT2.radius + planner.params.pedestrian_radius + planner.params.safety_margin
    tc = time_to_collision(*obs.tracks.positions[0], *rel, r)
    assert tc >= planner.params.time_horizon or cmd.v == 0.0


def test_vo_goes_straight_when_nothing_is_in_the_way() -> None:
    planner = VOPlanner()
    planner.reset(JACKAL, np.array([8.0, 0.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (8.0, 0.0), robot=JACKAL))
    assert cmd.v == pytest.approx(JACKAL.v_max) and cmd.w == pytest.approx(0.0)


def test_pure_pursuit() -> None:
    planner = PurePursuitPlanner()
    planner.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (5.0, 0.0)))
    assert (cmd.v, cmd.w) == (pytest.approx(0.5), pytest.approx(0.0))
    # sub-goal 2 m ahead, 1 m left: kappa = 2 y / L^2 = 0.4
    obs = synthetic_observation((0.0, 0.0, 0.0), (4.0, 2.0), path=np.array([[0, 0], [4, 2.0]]))
    cmd = planner.act(obs)
    y, d2 = float(obs.subgoal[1]), float(obs.subgoal @ obs.subgoal)
    assert cmd.w == pytest.approx(2 * y / d2 * cmd.v)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (-3.0, -0.5)))
    assert cmd.v == 0.0 and cmd.w == -TURTLEBOT2.w_max
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (0.25, 0.0)))
    assert cmd.v == pytest.approx(0.5 * 0.25)


def test_social_forces_point_away_from_their_sources() -> None:
    ahead = pedestrian_force(np.array([[1.0, 0.0]]), np.zeros((1, 2)), np.array([1.0, 0.0]),
                             2.1, 0.3, 2.0, math.cos(math.radians(100)), 0.5)
    assert ahead[0] < 0 and abs(ahead[1]) < 1e-12
    behind = pedestrian_force(np.array([[-1.0, 0.0]]), np.zeros((1, 2)), np.array([1.0, 0.0]),
                              2.1, 0.3, 2.0, math.cos(math.radians(100)), 0.5)
    assert behind[0] == pytest.approx(-0.5 * ahead[0])  # outside the view: weight c
    # a pedestrian walking towards the robot pushes harder than one walking away
    towards = pedestrian_force(np.array([[2.0, 0.0]]), np.array([[-1.0, 0.0]]),
                               np.array([1.0, 0.0]), 2.1, 0.3, 2.0, -0.17, 0.5)
    away = pedestrian_force(np.array([[2.0, 0.0]]), np.array([[1.0, 0.0]]),
                            np.array([1.0, 0.0]), 2.1, 0.3, 2.0, -0.17, 0.5)
    assert towards[0] < away[0] < 0
    wall = obstacle_force(np.array([[0.0, 0.6]]), 10.0, 0.2)
    assert wall[1] == pytest.approx(-10.0 / 0.2 * math.exp(-0.6 / 0.2)) and wall[0] == 0.0


def test_social_force_planner_steers_around_a_pedestrian() -> None:
    planner = SocialForcePlanner()
    planner.reset(TURTLEBOT2, np.array([6.0, 0.0]), seed=0)
    obs = synthetic_observation((0.0, 0.0, 0.0), (6.0, 0.0), twist=(0.5, 0.0),
                                pedestrians=np.array([[1.0, 0.1, 0.0, 0.0]]))
    cmd = planner.act(obs)
    assert cmd.w < 0.0  # pushed to the right, away from the pedestrian on the left


def test_border_points_give_one_point_per_wall() -> None:
    from navkit.planners.common import border_points

    # two walls: y = 1 (left) and a pillar ahead; the scan covers the full circle
    obs = synthetic_observation((0.0, 0.0, 0.0), (6.0, 0.0),
                                segments=np.array([[-2.0, 1.0, 2.0, 1.0]]),
                                circles=np.array([[2.0, -0.5, 0.2]]))
    pts = border_points(obs.scan, 3.0, 0.3)
    assert len(pts) == 2
    wall = pts[np.argmax(pts[:, 1])]
    assert wall == pytest.approx([0.0, 1.0], abs=0.02)  # the wall's nearest point
    pillar = pts[np.argmin(pts[:, 1])]
    assert np.hypot(pillar[0] - 2.0, pillar[1] + 0.5) == pytest.approx(0.2, abs=0.03)
    # a track's returns are not a border
    assert len(border_points(obs.scan, 3.0, 0.3, exclude=np.array([[2.0, -0.5]]),
                             exclude_radius=0.5)) == 1
