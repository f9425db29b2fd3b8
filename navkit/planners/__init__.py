"""Local planners: the Planner interface, the registry and the built-in planners.

Importing this package registers the built-ins: ``pure-pursuit``, ``dwa``, ``vo``, ``rvo``,
``orca``, ``mpc``, ``sfm``, ``rpp``, ``mppi`` and ``teb``. See ``docs/planners.md``.
"""

# The contract's planner-facing types are re-exported here: user planners written against the
# documentation import them from navkit.planners (see navkit/contract.py).
from navkit.contract import Command, CommandDebug, LaserScan, Observation
from navkit.planners.base import (
    ENTRY_POINT_GROUP,
    Planner,
    PlannerNotFoundError,
    PlannerParams,
    PlannerParamsError,
    available_planners,
    get_planner,
    parse_params,
    validate_params,
)
from navkit.planners.dwa import DWAPlanner
from navkit.planners.mpc import MPCPlanner
from navkit.planners.mppi import MPPIPlanner
from navkit.planners.orca import ORCAPlanner
from navkit.planners.pure_pursuit import PurePursuitPlanner
from navkit.planners.rpp import RPPPlanner
from navkit.planners.rvo import RVOPlanner
from navkit.planners.sfm import SocialForcePlanner
from navkit.planners.teb import TEBPlanner
from navkit.planners.vo import VOPlanner

__all__ = [
    "ENTRY_POINT_GROUP", "Command", "CommandDebug", "DWAPlanner", "LaserScan", "MPCPlanner",
    "MPPIPlanner", "ORCAPlanner", "Observation", "Planner", "PlannerNotFoundError",
    "PlannerParams", "PlannerParamsError", "PurePursuitPlanner", "RPPPlanner", "RVOPlanner",
    "SocialForcePlanner", "TEBPlanner", "VOPlanner", "available_planners", "get_planner",
    "parse_params", "validate_params",
]
