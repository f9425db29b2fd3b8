"""Fixtures shared by the planner tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import TURTLEBOT2, Unicycle
from navkit.testing import synthetic_observation


def _crossing(planner, steps: int = 150) -> tuple[float, float]:
    """Closed loop to (4, 0) while a pedestrian crosses 2 m ahead from the right at 0.6 m/s:
    the final distance to the goal and the closest centre distance to the pedestrian [m].
    Asserts that no command was a fallback."""
    goal = (4.0, 0.0)
    planner.reset(TURTLEBOT2, np.array(goal), seed=0)
    robot = Unicycle(TURTLEBOT2, (0.0, 0.0, 0.0))
    peds = np.array([[2.0, -2.0, 0.0, 0.6]])
    closest = math.inf
    for k in range(steps):
        obs = synthetic_observation(robot.pose, goal, pedestrians=peds, twist=robot.twist,
                                    dt=0.1, step=k)
        cmd = planner.act(obs)
        assert cmd.debug.fallback is None
        robot.apply(cmd.v, cmd.w, 0.1)
        peds[:, :2] += 0.1 * peds[:, 2:]
        closest = min(closest, math.hypot(*(robot.pose[:2] - peds[0, :2])))
        if math.hypot(robot.pose[0] - goal[0], robot.pose[1] - goal[1]) < 0.3:
            break
    return math.hypot(robot.pose[0] - goal[0], robot.pose[1] - goal[1]), closest


@pytest.fixture
def run_crossing():
    """The crossing episode (:func:`_crossing`) for a planner."""
    return _crossing
