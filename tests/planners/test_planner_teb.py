"""TEB: the band's kinematics, obstacle costs, the warm start's change of frame, the fallback
and a short episode past a crossing pedestrian."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2
from navkit.planners import TEBPlanner
from navkit.planners.teb import _teb_nlp, band_in_frame, initial_band
from navkit.testing import synthetic_observation

PARAMS = TEBPlanner.Params(precompile=False)


def _solve(goal, ped=None, stat=None, twist=(0.0, 0.0)):
    ped = np.zeros((5, 0)) if ped is None else np.asarray(ped, float)
    stat = np.zeros((3, 0)) if stat is None else np.asarray(stat, float)
    nlp = _teb_nlp(PARAMS, TURTLEBOT2, ped.shape[1], stat.shape[1])
    band = initial_band(np.asarray(goal, float), PARAMS.n_poses, 0.25, PARAMS.dt_min)
    x, dts, _ = nlp.solver(np.asarray(goal, float), np.asarray(twist, float), ped, stat,
                           band[:, :3].T, band[:, 3], np.zeros(nlp.n_dual))
    poses = np.vstack([np.zeros((1, 3)), np.array(x).T])
    return poses, np.array(dts).ravel()


def test_initial_band_and_change_of_frame() -> None:
    band = initial_band(np.array([2.0, 0.0]), 5, 0.5, 0.05)
    np.testing.assert_allclose(band[:, 0], [0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(band[:, 3], 1.0)
    # the robot moved 0.5 m ahead and turned left by 90 degrees
    moved = band_in_frame(band, np.array([0.0, 0.0, 0.0]), np.array([0.5, 0.0, math.pi / 2]))
    np.testing.assert_allclose(moved[:, :2], [[0.0, 0.0], [0.0, -0.5], [0.0, -1.0],
                                              [0.0, -1.5]], atol=1e-12)
    np.testing.assert_allclose(moved[:, 2], -math.pi / 2)
    # headings are unwrapped from the new frame's 0, not wrapped to (-pi, pi]
    near_pi = band.copy()
    near_pi[:, 2] = [3.1, 3.2, 3.3, 3.4]
    out = band_in_frame(near_pi, np.zeros(3), np.zeros(3))
    assert np.all(np.diff(out[:, 2]) > 0)


def test_band_is_kinematic_within_limits_and_reaches_the_goal() -> None:
    poses, dts = _solve([2.0, 0.5])
    d = np.diff(poses, axis=0)
    th = poses[:, 2]
    nh = (np.cos(th[:-1]) + np.cos(th[1:])) * d[:, 1] \
        - (np.sin(th[:-1]) + np.sin(th[1:])) * d[:, 0]
    # IPOPT's real-time tolerances: the first iterate within about 1 cm of feasibility
    assert np.abs(nh).max() < 1e-2
    v = (d[:, 0] * np.cos(th[:-1]) + d[:, 1] * np.sin(th[:-1])) / dts
    w = d[:, 2] / dts
    assert v.min() >= -1e-2 and v.max() <= TURTLEBOT2.v_max + 1e-2
    assert np.abs(w).max() <= TURTLEBOT2.w_max + 1e-2
    assert np.hypot(*(poses[-1, :2] - [2.0, 0.5])) < 0.05
    # near time-optimal: not much slower than driving the distance at full speed
    assert dts.sum() < 1.5 * math.hypot(2.0, 0.5) / TURTLEBOT2.v_max + 1.0


def test_band_keeps_away_from_a_point_and_waits_for_a_pedestrian() -> None:
    r_s = TURTLEBOT2.radius + PARAMS.min_obstacle_dist
    poses, _ = _solve([2.5, 0.0], stat=[[1.2], [0.05], [r_s]])
    gap = np.hypot(poses[:, 0] - 1.2, poses[:, 1] - 0.05)
    assert gap.min() > r_s - 0.05
    # a pedestrian crossing the straight band: the band's poses stay clear of its prediction
    r_p = TURTLEBOT2.radius + PARAMS.pedestrian_radius + PARAMS.min_obstacle_dist
    ped = [[1.25], [-1.0], [0.0], [0.5], [r_p]]
    poses, dts = _solve([2.5, 0.0], ped=ped)
    t = np.concatenate([[0.0], np.cumsum(dts)])
    gap = np.hypot(poses[:, 0] - 1.25, poses[:, 1] - (-1.0 + 0.5 * t))
    assert gap[1:].min() > r_p - 0.1


def test_failure_falls_back_to_braking(monkeypatch: pytest.MonkeyPatch) -> None:
    planner = TEBPlanner(precompile=False)
    planner.reset(TURTLEBOT2, np.array([3.0, 0.0]), seed=0)
    obs = synthetic_observation((0.0, 0.0, 0.0), (3.0, 0.0), twist=(0.3, 0.2))
    assert planner.act(obs).debug.fallback is None
    nlp = _teb_nlp(planner.params, TURTLEBOT2, 0, 0)
    real = nlp.solver

    class Failing:
        def __call__(self, *args):
            return real(*args)

        def stats(self):
            return {"success": False, "return_status": "Infeasible_Problem_Detected"}

    monkeypatch.setattr(nlp, "solver", Failing())
    cmd = planner.act(obs)
    assert cmd.debug.fallback == "ipopt: Infeasible_Problem_Detected"
    assert cmd.v == pytest.approx(0.3 - TURTLEBOT2.acc_v * 0.1) and cmd.w == 0.0
    assert planner.band_ is None


def test_episode_passes_a_crossing_pedestrian_and_reaches_the_goal(run_crossing) -> None:
    to_goal, closest = run_crossing(TEBPlanner(precompile=False))
    assert to_goal < 0.3
    assert closest > TURTLEBOT2.radius + 0.35
