"""The robot's profiles and motion model, now defined in :mod:`navkit.contract`.

Re-exported here because planners and scripts written against the earlier documentation
import them from ``navkit.robot`` (``from navkit.robot import RobotSpec``); navkit's own
modules import :mod:`navkit.contract`.
"""

from navkit.contract import (
    JACKAL,
    PROFILES,
    TURTLEBOT2,
    RobotSpec,
    Unicycle,
    integrate_unicycle,
    robot_spec,
)

__all__ = ["JACKAL", "PROFILES", "TURTLEBOT2", "RobotSpec", "Unicycle", "integrate_unicycle",
           "robot_spec"]
