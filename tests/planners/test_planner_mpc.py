"""MPC: constraint satisfaction on a crossing, static half-planes, fallbacks, lazy imports,
and the pruning of obstacles out of reach."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2, Unicycle
from navkit.planners import MPCPlanner
from navkit.planners.mpc import slot_ladder
from navkit.planners.mpc_solvers import MPCScene, ipopt_backend, rollout
from navkit.testing import synthetic_observation

SOLVERS = ["ipopt", "osqp"]


def _run(solver: str, ped: list[float], steps: int):
    """Closed loop: the robot heads for (6, 0); one pedestrian walks at constant velocity."""
    planner = MPCPlanner(solver=solver, time_budget_ms=None)
    planner.reset(TURTLEBOT2, np.array([6.0, 0.0]), seed=0)
    robot = Unicycle(TURTLEBOT2, (0.0, 0.0, 0.0))
    peds = np.array([ped], dtype=float)
    log = []
    for _ in range(steps):
        obs = synthetic_observation(robot.pose, (6.0, 0.0), pedestrians=peds,
                                    twist=robot.twist, dt=0.1)
        cmd = planner.act(obs)
        log.append((obs, cmd, robot.pose.copy(), peds[0, :2].copy()))
        robot.apply(cmd.v, cmd.w, 0.1)
        peds[:, :2] += 0.1 * peds[:, 2:]
    return planner, log


def _crossing(solver: str, steps: int = 30):
    """A pedestrian crosses 2 m ahead from the right at 0.6 m/s."""
    return _run(solver, [2.0, -2.0, 0.0, 0.6], steps)


@pytest.mark.parametrize("solver", SOLVERS)
def test_crossing_keeps_the_predicted_clearance(solver: str) -> None:
    planner, log = _crossing(solver)
    p = planner.params
    clearance = TURTLEBOT2.radius + p.pedestrian_radius + p.safety_margin
    tol = 0.02 if solver == "ipopt" else 0.06  # the QP sees linearised dynamics
    h = p.step
    for obs, cmd, _, _ in log:
        assert cmd.debug is not None and cmd.debug.fallback is None
        traj = cmd.debug.trajectory
        t = h * np.arange(1, len(traj) + 1)
        pred = obs.tracks.positions[0] + t[:, None] * obs.tracks.velocities[0]
        gap = np.hypot(*(traj - pred).T)
        # the pedestrian's radius is grown by 2 sigma of its 5 cm position noise
        assert gap.min() >= clearance + 2 * 0.05 - tol
    # in the closed loop the robot never touches the pedestrian
    dist = [np.hypot(*(pose[:2] - ped)) for _, _, pose, ped in log]
    assert min(dist) > TURTLEBOT2.radius + p.pedestrian_radius


@pytest.mark.parametrize("solver", SOLVERS)
def test_head_on_pedestrian_is_passed(solver: str) -> None:
    planner, log = _run(solver, [4.0, 0.15, -0.5, 0.0], 50)
    dist = [np.hypot(*(pose[:2] - ped)) for _, _, pose, ped in log]
    assert min(dist) > TURTLEBOT2.radius + planner.params.pedestrian_radius
    pose, ped = log[-1][2], log[-1][3]
    assert pose[0] > ped[0] + 0.5  # the robot got past the pedestrian


@pytest.mark.parametrize("solver", SOLVERS)
def test_commands_respect_limits_and_acceleration(solver: str) -> None:
    _, log = _crossing(solver, steps=15)
    prev = np.zeros(2)
    for _, cmd, _, _ in log:
        assert TURTLEBOT2.v_min <= cmd.v <= TURTLEBOT2.v_max
        assert abs(cmd.w) <= TURTLEBOT2.w_max
        # within the solvers' real-time tolerance of about 1e-2
        assert abs(cmd.v - prev[0]) <= TURTLEBOT2.acc_v * 0.1 + 1e-2
        assert abs(cmd.w - prev[1]) <= TURTLEBOT2.acc_w * 0.1 + 1e-2
        prev = np.array([cmd.v, cmd.w])


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_wall_ahead_bounds_the_plan(solver: str) -> None:
    planner = MPCPlanner(solver=solver, time_budget_ms=None)
    planner.reset(TURTLEBOT2, np.array([4.0, 0.0]), seed=0)
    wall = np.array([[1.2, -3.0, 1.2, 3.0]])
    robot = Unicycle(TURTLEBOT2, (0.0, 0.0, 0.0))
    for _ in range(25):
        obs = synthetic_observation(robot.pose, (4.0, 0.0), segments=wall, twist=robot.twist)
        cmd = planner.act(obs)
        robot.apply(cmd.v, cmd.w, 0.1)
    limit = 1.2 - TURTLEBOT2.radius - planner.params.safety_margin
    assert robot.pose[0] <= limit + 0.03
    assert robot.pose[0] > limit - 0.5  # it did approach


def test_solver_failure_gives_the_braking_fallback() -> None:
    planner = MPCPlanner(max_iterations=1, time_budget_ms=None)
    planner.reset(TURTLEBOT2, np.array([4.0, 0.0]), seed=0)
    obs = synthetic_observation((0.0, 0.0, 0.0), (4.0, 0.0), twist=(0.4, 0.3),
                                pedestrians=np.array([[1.0, 0.0, -1.0, 0.0]]))
    cmd = planner.act(obs)
    assert cmd.debug is not None and cmd.debug.fallback.startswith("ipopt: ")
    assert cmd.v == pytest.approx(0.4 - TURTLEBOT2.acc_v * 0.1) and cmd.w == 0.0


def test_osqp_failure_gives_the_braking_fallback() -> None:
    planner = MPCPlanner(solver="osqp", max_iterations=1, time_budget_ms=None)
    planner.reset(TURTLEBOT2, np.array([4.0, 0.0]), seed=0)
    obs = synthetic_observation((0.0, 0.0, 0.0), (4.0, 0.0), twist=(0.05, 0.0),
                                pedestrians=np.array([[1.0, 0.0, -1.0, 0.0]]))
    cmd = planner.act(obs)
    assert cmd.debug is not None and cmd.debug.fallback.startswith("osqp: ")
    assert (cmd.v, cmd.w) == (0.0, 0.0)


@pytest.mark.parametrize("solver", SOLVERS)
def test_time_budget_exceeded_gives_the_fallback(solver: str) -> None:
    planner = MPCPlanner(solver=solver, time_budget_ms=1e-3)
    planner.reset(TURTLEBOT2, np.array([4.0, 0.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (4.0, 0.0), twist=(0.3, 0.0)))
    assert cmd.debug is not None and cmd.debug.fallback is not None
    assert cmd.v == pytest.approx(0.2)


def test_no_obstacle_slots() -> None:
    planner = MPCPlanner(max_pedestrians=0, max_static=0, time_budget_ms=None)
    planner.reset(TURTLEBOT2, np.array([4.0, 0.0]), seed=0)
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (4.0, 0.0), twist=(0.3, 0.0)))
    assert cmd.debug.fallback is None and cmd.v == pytest.approx(0.4, abs=1e-2)


def test_rollout_is_the_midpoint_unicycle() -> None:
    u = np.tile([0.5, 1.0], (20, 1))
    x = rollout(u, 0.1)
    steps = np.diff(np.vstack([[0.0, 0.0], x[:, :2]]), axis=0)
    np.testing.assert_allclose(np.hypot(*steps.T), 0.05)  # each step moves v h
    # ... along the chord of the exact arc (heading at mid-step)
    np.testing.assert_allclose(np.arctan2(steps[:, 1], steps[:, 0]),
                               0.1 * np.arange(20) + 0.05)
    assert x[-1, 2] == pytest.approx(2.0)


def test_casadi_and_osqp_are_imported_lazily() -> None:
    code = ("import sys, navkit.planners; "
            "assert 'casadi' not in sys.modules and 'osqp' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def _scene(peds: list[list[float]], offsets: list[float]) -> MPCScene:
    """Two pedestrian slots and two static slots (unused: radius 0, offset inf)."""
    ped = np.zeros((2, 4))
    ped[:len(peds)] = np.reshape(peds, (-1, 4))
    radii = np.array([0.7 if i < len(peds) else 0.0 for i in range(2)])
    off = np.array(offsets + [np.inf] * (2 - len(offsets)))
    normals = np.array([[1.0, 0.0], [0.0, 1.0]])
    return MPCScene(np.array([3.0, 0.0]), ped[:, :2], ped[:, 2:], radii, normals, off,
                    np.array([0.3, 0.0]))


def test_in_reach_marks_the_constraints_that_can_bind() -> None:
    t = 0.1 * np.arange(1, 21)
    scene = _scene([[4.0, 0.0, 0.0, 0.0], [4.0, 0.0, -1.5, 0.0]], [0.5, 3.0])
    peds, statics = scene.in_reach(0.5, t)
    assert not peds[0].any()  # standing 4 m away: 3.3 m from contact, reach 1.05 m
    # walking at 1.5 m/s towards the robot: within reach once 4 - 1.5 t - 0.7 <= 0.5 t + 0.05
    assert not peds[1, :15].any() and peds[1, 16:].all()
    assert statics[0, 9:].all() and not statics[0, :8].any()  # 0.5 m: reachable from 0.9 s
    assert not statics[1].any()
    unused = _scene([], [])
    assert not unused.in_reach(0.5, t)[0].any() and not unused.in_reach(0.5, t)[1].any()


def test_dropping_obstacles_out_of_reach_keeps_the_plan() -> None:
    """The pruned NLP (one near pedestrian) and the full one (plus a far pedestrian and a far
    wall) give the same plan, to the solver's real-time tolerance (the plan's tail) and much
    closer for the command that is applied."""
    p = MPCPlanner.Params(max_pedestrians=2, max_static=2, precompile=False)
    full = _scene([[1.2, 0.3, 0.0, 0.0], [5.0, 2.0, 0.0, 0.0]], [4.0])
    peds, statics = full.in_reach(TURTLEBOT2.v_max, 0.1 * np.arange(1, 21))
    near_p = np.flatnonzero(peds.any(axis=1))
    near_s = np.flatnonzero(statics.any(axis=1))
    assert list(near_p) == [0] and len(near_s) == 0
    guess = np.tile([0.3, 0.0], (20, 1))
    u_full = ipopt_backend(p, TURTLEBOT2, 20, 2, 2).solve(full, guess, None)[0]
    u_pruned = ipopt_backend(p, TURTLEBOT2, 20, 1, 0).solve(
        full.subset(near_p, near_s, 1, 0), guess, None)[0]
    assert np.abs(u_full[0] - u_pruned[0]).max() < 2e-3
    assert np.abs(u_full - u_pruned).max() < 0.05
    # the plan does go around the near pedestrian (it is not a trivial straight line)
    assert np.abs(u_full[:, 1]).max() > 0.1


def test_slot_ladder() -> None:
    assert slot_ladder(0) == (0,)
    assert slot_ladder(5) == (0, 1, 2, 4, 5)
    assert slot_ladder(6) == (0, 1, 2, 4, 6)
    assert slot_ladder(8) == (0, 1, 2, 4, 8)


def test_a_crowd_out_of_reach_is_ignored_and_a_near_one_is_not() -> None:
    planner = MPCPlanner(time_budget_ms=None, precompile=False)
    planner.reset(TURTLEBOT2, np.array([6.0, 0.0]), seed=0)
    far = np.array([[5.0, y, 0.0, 0.0] for y in (-2.0, -1.0, 1.0, 2.0)])
    cmd = planner.act(synthetic_observation((0.0, 0.0, 0.0), (6.0, 0.0), pedestrians=far,
                                            twist=(0.3, 0.0)))
    assert cmd.debug.fallback is None
    assert planner.backend_ is ipopt_backend(planner.params, TURTLEBOT2, 20, 0, 0)
    near = np.vstack([far, [[1.0, 0.1, 0.0, 0.0]]])
    planner.act(synthetic_observation((0.0, 0.0, 0.0), (6.0, 0.0), pedestrians=near,
                                      twist=(0.3, 0.0)))
    assert planner.backend_ is ipopt_backend(planner.params, TURTLEBOT2, 20, 1, 0)


def test_without_pruning_every_slot_is_in_the_nlp() -> None:
    planner = MPCPlanner(time_budget_ms=None, prune_unreachable=False)
    planner.reset(TURTLEBOT2, np.array([6.0, 0.0]), seed=0)
    planner.act(synthetic_observation((0.0, 0.0, 0.0), (6.0, 0.0), twist=(0.3, 0.0)))
    p = planner.params
    assert planner.backend_ is ipopt_backend(p, TURTLEBOT2, 20, p.max_pedestrians,
                                             p.max_static)
