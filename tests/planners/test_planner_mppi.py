"""MPPI: distance field, rollouts under the limits, critics, softmax update, warm start,
fallback and a short episode past a crossing pedestrian."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2
from navkit.planners import MPPIPlanner
from navkit.planners.mppi import (
    CRITICS,
    distance_field,
    score_rollouts,
    shift_sequence,
    softmax_weights,
)
from navkit.testing import synthetic_observation

H = 0.1
LIMITS = np.array([0.0, 0.5, 2.0, 1.0 * H, 2.0 * H])
NONE = np.zeros((0, 2))


def _weights(**over: float) -> np.ndarray:
    p = MPPIPlanner.Params(**over)
    return np.array([getattr(p, k) for k in CRITICS], dtype=float)


def _score(u, noise, field=None, peds=(NONE, NONE, np.zeros(0)), subgoal=(2.0, 0.0),
           path=None, **over):
    field = np.full((40, 40), np.inf) if field is None else field
    path = np.array([[0.1 * k, 0.0] for k in range(20)]) if path is None else path
    return score_rollouts(np.asarray(u, float), np.asarray(noise, float), np.zeros(2), LIMITS,
                          H, field, 1.0, 0.05, 0.3, *peds, np.array(subgoal, float),
                          np.array([5.0, 0.0]), False, path, 2, False, _weights(**over),
                          0.0, np.ones(2))


def test_distance_field_is_the_euclidean_distance_to_the_points() -> None:
    field = distance_field(np.array([[0.5125, 0.0125]]), 1.0, 0.05)
    assert field.shape == (40, 40)
    i, j = 20, 30  # the point's cell
    assert field[i, j] == 0.0
    assert field[i, j - 6] == pytest.approx(0.3)
    assert field[i + 3, j - 4] == pytest.approx(0.25)
    assert np.isinf(distance_field(NONE, 1.0, 0.05)).all()
    assert np.isinf(distance_field(np.array([[3.0, 0.0]]), 1.0, 0.05)).all()


def test_rollouts_respect_velocity_and_acceleration_limits() -> None:
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, 1.0, (50, 20, 2))
    controls, costs, hit = _score(np.zeros((20, 2)), noise)
    assert not hit.any() and np.isfinite(costs).all()
    assert controls[..., 0].min() >= 0.0 and controls[..., 0].max() <= 0.5
    assert np.abs(controls[..., 1]).max() <= 2.0
    steps = np.diff(np.concatenate([np.zeros((50, 1, 2)), controls], axis=1), axis=1)
    assert np.abs(steps[..., 0]).max() <= 0.1 + 1e-12
    assert np.abs(steps[..., 1]).max() <= 0.2 + 1e-12


def test_critics_prefer_the_path_and_punish_obstacles_and_pedestrians() -> None:
    fwd = np.tile([0.5, 0.0], (20, 1))
    turn = np.tile([0.5, 1.0], (20, 1))
    zero = np.zeros((2, 20, 2))
    _, costs, _ = _score(fwd, zero)
    _, costs_turn, _ = _score(turn, zero)
    assert costs[0] < costs_turn[0]
    # a wall 0.9 m ahead: the straight rollout (0.75 m to go) collides, the turn does not
    wall = np.array([[0.9, y] for y in np.linspace(-1.0, 1.0, 81)])
    field = distance_field(wall, 1.0, 0.05)
    _, c_wall, hit = _score(fwd, zero, field=field)
    _, c_turn_wall, hit_turn = _score(turn, zero, field=field)
    assert hit.all() and not hit_turn.any()
    assert c_wall[0] >= MPPIPlanner.Params().collision_cost > c_turn_wall[0]
    # a pedestrian walking into the straight rollout raises its cost, softly
    ped = (np.array([[1.0, -0.5]]), np.array([[0.0, 0.5]]), np.array([0.75]))
    _, c_ped, hit_ped = _score(fwd, zero, peds=ped)
    assert not hit_ped.any() and c_ped[0] > costs[0] + 1.0
    _, c_ped_off, _ = _score(fwd, zero, peds=ped, pedestrian_weight=0.0,
                             pedestrian_repulsion_weight=0.0)
    assert c_ped_off[0] == pytest.approx(costs[0])


def test_softmax_and_shift() -> None:
    w = softmax_weights(np.array([1.0, 1.0 + 0.3 * math.log(2.0), 50.0]), 0.3)
    np.testing.assert_allclose(w, [2 / 3, 1 / 3, 0.0], atol=1e-12)
    u = np.column_stack([np.arange(5.0), -np.arange(5.0)])
    np.testing.assert_allclose(shift_sequence(u, 0.05, 0.1)[:, 0], [0.5, 1.5, 2.5, 3.5, 4.0])
    np.testing.assert_allclose(shift_sequence(u, 0.1, 0.1)[:, 1], [-1, -2, -3, -4, -4])


def test_boxed_in_falls_back_to_braking() -> None:
    ring = np.array([[0.32 * math.cos(a), 0.32 * math.sin(a), 0.32 * math.cos(a + 0.1),
                      0.32 * math.sin(a + 0.1)] for a in np.arange(0, 2 * math.pi, 0.1)])
    planner = MPPIPlanner(batch_size=64)
    planner.reset(TURTLEBOT2, np.array([3.0, 0.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (3.0, 0.0), segments=ring,
                                            twist=(0.3, 0.5)))
    assert cmd.debug.fallback == "no collision-free rollout"
    assert cmd.v == pytest.approx(0.3 - TURTLEBOT2.acc_v * 0.1) and cmd.w == 0.0


def test_episode_passes_a_crossing_pedestrian_and_reaches_the_goal(run_crossing) -> None:
    to_goal, closest = run_crossing(MPPIPlanner(batch_size=300))
    assert to_goal < 0.3
    assert closest > TURTLEBOT2.radius + 0.35
