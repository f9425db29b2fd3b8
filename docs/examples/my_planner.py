"""A planner of your own, registered with navkit and put through ``check_planner``.

Run it: ``python docs/examples/my_planner.py``. The planner drives towards the sub-goal like
pure pursuit, but slows down as the nearest scan return in front of it gets close and stops
before touching it.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from navkit.contract import RobotSpec
from navkit.planners import Command, CommandDebug, Observation, Planner, PlannerParams
from navkit.testing import check_planner


class CautiousPlanner(Planner, name="cautious", paper="navkit documentation example"):
    """Heads for the sub-goal, slowing down for whatever the scan sees ahead."""

    class Params(PlannerParams):
        stop_distance: float = Field(0.5, gt=0, description="gap to the nearest return ahead "
                                     "at which the robot stops [m]")
        slow_distance: float = Field(2.0, gt=0, description="gap below which the robot starts "
                                     "to slow down [m]")
        cone: float = Field(math.radians(30), gt=0, description="half-width of the watched "
                            "cone ahead [rad]")
        turn_gain: float = Field(1.5, gt=0, description="turn rate per radian of heading "
                                 "error [1/s]")

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        self.closest_ = math.inf  # episode state: trailing underscore, created in reset

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        ahead = np.abs(obs.scan.angles) <= p.cone
        ranges = obs.scan.ranges[ahead]
        gap = float(ranges.min()) - robot.radius if ranges.size else math.inf
        self.closest_ = min(self.closest_, gap)
        scale = min(max((gap - p.stop_distance) / (p.slow_distance - p.stop_distance), 0.0), 1.0)
        bearing = math.atan2(float(obs.subgoal[1]), float(obs.subgoal[0]))
        v = robot.v_max * scale * max(math.cos(bearing), 0.0)
        v, w = robot.clip(v, p.turn_gain * bearing)
        return Command(v, w, CommandDebug(info={"gap": gap}))


if __name__ == "__main__":
    check_planner(CautiousPlanner)
    check_planner(CautiousPlanner, {"stop_distance": 0.8})
    print("CautiousPlanner passes check_planner")
