"""A teacher candidate: the median command of vo, rvo and orca (session 24, measured).

``navkit eval -p docs/experiments-s24/median_teacher.py:MedianTeacher --world lobby --peds 35
--seed 23000000 --trials 12 --workers 2``. Each decision asks the three velocity-obstacle
planners (each at its defaults, on the same Observation) and drives the median of their
forward speeds [m/s] and, separately, of their turn rates [rad/s]: where one of the three
errs, the other two outvote it.
"""

from __future__ import annotations

import numpy as np

from navkit.contract import Command
from navkit.planners.base import Planner
from navkit.planners.orca import ORCAPlanner
from navkit.planners.rvo import RVOPlanner
from navkit.planners.vo import VOPlanner


class MedianTeacher(Planner, name="median-vo3"):
    """The per-component median command of vo, rvo and orca."""

    def reset(self, robot, goal, *, seed=None):
        super().reset(robot, goal, seed=seed)
        self.members_ = [VOPlanner(), RVOPlanner(), ORCAPlanner()]
        for m in self.members_:
            m.reset(robot, goal, seed=seed)

    def act(self, obs):
        cmds = [m.act(obs) for m in self.members_]
        return Command(float(np.median([c.v for c in cmds])),
                       float(np.median([c.w for c in cmds])))
