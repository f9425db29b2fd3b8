"""Every built-in planner passes the public conformance check, and the check catches faults."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2
from navkit.planners import (
    Command,
    DWAPlanner,
    MPCPlanner,
    MPPIPlanner,
    ORCAPlanner,
    Planner,
    PurePursuitPlanner,
    RPPPlanner,
    RVOPlanner,
    SocialForcePlanner,
    TEBPlanner,
    VOPlanner,
)
from navkit.testing import check_planner, synthetic_observation

BUILT_INS = [
    (PurePursuitPlanner, None),
    (DWAPlanner, None),
    (VOPlanner, None),
    (RVOPlanner, None),
    (ORCAPlanner, None),
    (SocialForcePlanner, None),
    (MPCPlanner, None),
    (MPCPlanner, {"solver": "osqp"}),
    (RPPPlanner, None),
    (MPPIPlanner, None),
    (TEBPlanner, {"precompile": False}),
]


#: built-ins whose check takes more than a few seconds (TEB builds its NLPs)
SLOW_CHECKS = {"teb"}


@pytest.mark.parametrize(("cls", "params"), [
    pytest.param(c, p, marks=[pytest.mark.slow] if c.name in SLOW_CHECKS else [])
    for c, p in BUILT_INS], ids=[f"{c.name}-{(p or {}).get('solver', '')}" for c, p in BUILT_INS])
def test_builtin_passes_check_planner(cls: type[Planner], params: dict | None) -> None:
    check_planner(cls, params)


class _Straight(Planner):
    """Drives at half speed towards the sub-goal; a base for the faulty planners below."""

    def act(self, obs):
        bearing = math.atan2(float(obs.subgoal[1]), float(obs.subgoal[0]))
        return Command(*obs.robot.clip(0.5 * obs.robot.v_max, bearing))


class _TooFast(_Straight):
    def act(self, obs):
        return Command(obs.robot.v_max + 1.0, 0.0)


class _NaN(_Straight):
    def act(self, obs):
        return Command(math.nan, 0.0)


class _Unseeded(_Straight):
    def act(self, obs):
        return Command(0.0, float(np.random.default_rng().uniform(-1.0, 1.0)))


class _Sticky(_Straight):
    """Keeps state across resets (a step counter created in __init__, not in reset)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls = 0

    def act(self, obs):
        self.calls += 1
        return Command(0.0, min(self.calls * 0.01, obs.robot.w_max))


class _Mutator(_Straight):
    def act(self, obs):
        ranges = obs.scan.ranges
        ranges.setflags(write=True)
        ranges[0] = 0.0
        return super().act(obs)


class _EmptyScanCrash(_Straight):
    def act(self, obs):
        return Command(*obs.robot.clip(float(np.nanmin(obs.scan.ranges[np.isfinite(
            obs.scan.ranges)])), 0.0))


class _BadDebug(_Straight):
    def act(self, obs):
        return Command(0.0, 0.0, debug={"not": "a CommandDebug"})


@pytest.mark.parametrize(("cls", "check"), [
    (_TooFast, "commands"), (_NaN, "commands"), (_Unseeded, "determinism"),
    (_Sticky, "reset"), (_Mutator, "observation"), (_EmptyScanCrash, "survives"),
    (_BadDebug, "commands"),
])
def test_check_planner_names_the_failed_check(cls: type[Planner], check: str) -> None:
    with pytest.raises(AssertionError, match=rf"check_planner\({cls.__qualname__}\) failed "
                                             rf"\[{check}\]"):
        check_planner(cls, robots=(TURTLEBOT2,), steps=3)


def test_check_planner_accepts_a_correct_planner() -> None:
    check_planner(_Straight, robots=(TURTLEBOT2,), steps=3)


def test_check_planner_rejects_non_planners() -> None:
    with pytest.raises(AssertionError, match=re.escape("failed [class]")):
        check_planner(dict)  # type: ignore[arg-type]


def test_synthetic_observation_is_read_only_and_in_the_robot_frame() -> None:
    obs = synthetic_observation((1.0, 2.0, math.pi / 2), (1.0, 6.0),
                                pedestrians=np.array([[1.0, 4.0, 1.0, 0.0]]))
    np.testing.assert_allclose(obs.goal, [4.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(obs.tracks.positions, [[2.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(obs.tracks.velocities, [[0.0, -1.0]], atol=1e-12)
    np.testing.assert_allclose(obs.subgoal, [2.0, 0.0], atol=1e-9)
    # the pedestrian straight ahead is seen by the middle beam at 2 m - 0.35 m
    mid = len(obs.scan.ranges) // 2
    assert abs(obs.scan.ranges[mid] - 1.65) < 0.01
    for a in (obs.twist, obs.scan.ranges, obs.path, obs.subgoal, obs.goal, obs.pose,
              obs.tracks.positions, obs.grid.clearance):
        assert not a.flags.writeable
