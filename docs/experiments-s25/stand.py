"""A robot that never moves: how often the crowd walks into it (session 25, measured).

``navkit eval -p docs/experiments-s25/stand.py:Stand --perception ground-truth --world lobby
--peds 35 --seed 20000000 --trials 12 --workers 2``. Every leg ends as a timeout or as a
collision; the collisions per second of standing are the crowd's strike hazard on a waiting
robot [1/s].
"""

from __future__ import annotations

from navkit.contract import Command
from navkit.planners.base import Planner


class Stand(Planner, name="stand"):
    """Commands v = 0 m/s, w = 0 rad/s at every decision."""

    def act(self, obs):
        return Command(0.0, 0.0)
