"""DWA: dynamic window, costmap, wavefronts, local plan and trajectory scoring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2
from navkit.planners import DWAPlanner
from navkit.planners.dwa import (
    INSCRIBED,
    LETHAL,
    _axis_samples,
    _window,
    build_costmap,
    local_plan,
    score_samples,
    wavefront,
)
from navkit.testing import synthetic_observation

RES = 0.05
N = 80


def test_dynamic_window() -> None:
    assert _window(0.2, 1.0, 0.2, 0.0, 0.5) == pytest.approx((0.0, 0.4))
    assert _window(0.45, 1.0, 0.2, 0.0, 0.5) == pytest.approx((0.25, 0.5))
    assert _window(0.0, 2.0, 0.2, -2.0, 2.0) == pytest.approx((-0.4, 0.4))
    assert _window(3.0, 1.0, 0.1, 0.0, 0.5) == (0.5, 0.5)  # outside the limits: nearest


def test_axis_samples_include_zero_when_spanned() -> None:
    ws = _axis_samples(-0.4, 0.4, 20)
    assert len(ws) == 21 and 0.0 in ws and ws.min() == -0.4 and ws.max() == 0.4
    vs = _axis_samples(0.0, 0.4, 6)
    np.testing.assert_allclose(vs, np.linspace(0.0, 0.4, 6))
    np.testing.assert_allclose(_axis_samples(0.5, 0.5, 6), [0.5])


def test_costmap_values_follow_costmap_2d_inflation() -> None:
    cost = build_costmap(np.array([[1.0125, 0.0125]]), N, RES, 0.3, 0.5, 10.0)
    i0, j0 = N // 2, N // 2 + 20  # the cell of (1.0125, 0.0125)
    assert cost[i0, j0] == LETHAL
    assert cost[i0, j0 - 6] == INSCRIBED  # 0.30 m away
    assert cost[i0, j0 - 8] == int(252 * math.exp(-10.0 * (0.4 - 0.3)))  # 0.40 m
    assert cost[i0, j0 - 11] == 0  # 0.55 m, beyond the inflation radius
    assert cost[N // 2, N // 2] == 0


def test_wavefront_is_manhattan_and_blocked_by_obstacles() -> None:
    free = np.zeros((N, N), dtype=np.uint8)
    d = wavefront(free, np.array([[10, 10]]))
    ii, jj = np.indices((N, N))
    np.testing.assert_array_equal(d, np.abs(ii - 10) + np.abs(jj - 10))
    wall = free.copy()
    wall[:, 20] = LETHAL
    wall[70:, 20] = 0  # a gap at the top
    d = wavefront(wall, np.array([[10, 10]]))
    assert d[10, 20] == -1
    assert d[10, 30] == (70 - 10) + (30 - 10) + (70 - 10)  # up to the gap, across, back down


def test_local_plan_starts_at_the_nearest_point_and_stops_at_the_window() -> None:
    path = np.array([[-3.0, 0.5], [3.0, 0.5]])
    plan = local_plan(path, 2.0, 0.025)
    np.testing.assert_allclose(plan[0], [0.0, 0.5])
    assert plan[-1, 0] < 2.0 and plan[-1, 0] > 1.97
    assert np.allclose(np.diff(plan[:, 0]), 0.025)
    assert local_plan(np.array([[5.0, 5.0], [6.0, 5.0]]), 2.0, 0.025).shape == (0, 2)


def _maps(points, path):
    cost = build_costmap(np.asarray(points, dtype=float).reshape(-1, 2), N, RES, 0.3, 0.5, 10)
    plan = local_plan(np.asarray(path, dtype=float), 2.0, RES / 2)
    cells = np.floor((plan[:, ::-1] + 2.0) / RES).astype(np.int64)
    return cost, wavefront(cost, cells), wavefront(cost, cells[-1:])


def test_scoring_prefers_following_the_path() -> None:
    cost, d_path, d_goal = _maps(np.zeros((0, 2)), [[0.0, 0.0], [1.9, 0.0]])
    samples = np.array([[0.5, 0.0], [0.5, 1.0], [0.2, 0.0], [0.5, -1.0]])
    totals, valid = score_samples(samples, 1.0, 0.025, 0.1, cost, d_path, d_goal, d_goal,
                                  RES, 0.5, 64.0, 24.0, 0.5, True)
    assert valid.all()
    assert int(np.argmin(totals)) == 0
    assert min(totals[1], totals[3]) > totals[2] > totals[0]


def test_scoring_rejects_trajectories_through_obstacles() -> None:
    wall = [[0.45, y] for y in np.arange(-1.0, 1.0, 0.02)]
    cost, d_path, d_goal = _maps(wall, [[0.0, 0.0], [1.9, 0.0]])
    samples = np.array([[0.5, 0.0], [0.05, 0.0], [0.0, 1.0]])
    _, valid = score_samples(samples, 1.0, 0.025, 0.1, cost, d_path, d_goal, d_goal,
                             RES, 0.5, 64.0, 24.0, 0.5, True)
    assert list(valid) == [False, True, True]


def test_dwa_turns_towards_a_goal_on_the_left_and_stops_when_boxed_in() -> None:
    planner = DWAPlanner()
    planner.reset(TURTLEBOT2, np.array([0.0, 3.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (0.0, 3.0)))
    assert cmd.w > 0.0
    assert cmd.debug is not None and cmd.debug.info["valid"] > 0
    # walls all around at 0.32 m: every trajectory is in inscribed cells
    ring = np.array([[0.32 * math.cos(a), 0.32 * math.sin(a), 0.32 * math.cos(a + 0.1),
                      0.32 * math.sin(a + 0.1)] for a in np.arange(0, 2 * math.pi, 0.1)])
    obs = synthetic_observation((0.0, 0.0, 0.0), (3.0, 0.0), segments=ring)
    cmd = planner.act(obs)
    assert (cmd.v, cmd.w) == (0.0, 0.0)
    assert cmd.debug is not None and cmd.debug.fallback == "no valid trajectory"


def test_dwa_respects_the_dynamic_window() -> None:
    planner = DWAPlanner(controller_period=0.2)
    planner.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (5.0, 0.0), twist=(0.1, 0.0)))
    assert 0.0 <= cmd.v <= 0.1 + TURTLEBOT2.acc_v * 0.2 + 1e-9
    assert abs(cmd.w) <= TURTLEBOT2.acc_w * 0.2 + 1e-9
    assert cmd.v == pytest.approx(0.3)  # the fastest sample on a clear straight path


@pytest.mark.parametrize("dt", [0.05, 0.1, 0.2])
def test_dwa_starts_from_rest_at_any_control_rate(dt: float) -> None:
    """At 20 Hz the window from rest reaches 0.05 m/s and 0.1 rad/s, below the ROS minimum
    speeds (0.1 m/s, 0.4 rad/s): the minimum is capped at the window, not every sample lost."""
    planner = DWAPlanner()
    planner.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (5.0, 0.0), twist=(0.0, 0.0),
                                            dt=dt))
    assert cmd.debug is not None and cmd.debug.fallback is None
    assert cmd.v == pytest.approx(min(TURTLEBOT2.acc_v * dt, TURTLEBOT2.v_max))
