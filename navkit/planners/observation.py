"""What a planner sees each step: :class:`Observation` and :class:`LaserScan`, now defined in
:mod:`navkit.contract` with the other types that pass between navkit's layers.

Re-exported here because user planners written against the documentation import them from
``navkit.planners.observation`` (and ``navkit.planners``); navkit's own modules import
:mod:`navkit.contract`.
"""

from navkit.contract import LaserScan, Observation

__all__ = ["LaserScan", "Observation"]
