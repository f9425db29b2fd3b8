"""Pure pursuit towards the sub-goal, blind to everything else: the floor of any comparison.

R. C. Coulter, "Implementation of the pure pursuit path tracking algorithm", CMU-RI-TR-92-01,
1992.

The robot follows the circular arc through its position, tangent to its heading, that ends at
the sub-goal (robot frame (x, y) at distance L): curvature ``kappa = 2 y / L^2``. It drives at
the cruising speed, slowed linearly within ``slowdown_distance`` of the goal and further when
``|kappa v|`` would exceed the turn-rate limit. When the sub-goal lies more than
``rotate_angle`` off its heading it turns on the spot first. Scan and tracks are ignored.
"""

from __future__ import annotations

import math

from pydantic import Field

from navkit.contract import Command, CommandDebug, Observation
from navkit.planners.base import Planner, PlannerParams
from navkit.planners.common import unicycle_rollout


class PurePursuitPlanner(Planner, name="pure-pursuit",
                         paper="Coulter, Implementation of the pure pursuit path tracking "
                               "algorithm, CMU-RI-TR-92-01, 1992"):
    """Pure pursuit of the sub-goal; ignores pedestrians and obstacles (the floor)."""

    class Params(PlannerParams):
        max_speed: float | None = Field(None, gt=0, description="cruising speed [m/s]; None: "
                                        "the robot's v_max")
        slowdown_distance: float = Field(1.0, gt=0, description="the speed falls linearly to "
                                         "zero within this distance of the goal [m]")
        rotate_angle: float = Field(math.pi / 2, gt=0, le=math.pi, description="turn on the "
                                    "spot while the sub-goal is more than this off the "
                                    "heading [rad]")

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        x, y = float(obs.subgoal[0]), float(obs.subgoal[1])
        dist = math.hypot(x, y)
        if dist < 1e-9:
            return Command(0.0, 0.0, CommandDebug(fallback="at the sub-goal"))
        bearing = math.atan2(y, x)
        if abs(bearing) > p.rotate_angle:
            v, w = robot.clip(0.0, math.copysign(robot.w_max, bearing))
            return Command(v, w, CommandDebug(trajectory=unicycle_rollout(v, w, 0.1, 10)))
        speed = robot.v_max if p.max_speed is None else min(p.max_speed, robot.v_max)
        goal_dist = math.hypot(float(obs.goal[0]), float(obs.goal[1]))
        v = speed * min(1.0, goal_dist / p.slowdown_distance)
        kappa = 2.0 * y / (dist * dist)
        if abs(kappa) * v > robot.w_max:
            v = robot.w_max / abs(kappa)
        v, w = robot.clip(v, kappa * v)
        return Command(v, w, CommandDebug(trajectory=unicycle_rollout(v, w, 0.1, 10)))
