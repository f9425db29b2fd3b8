"""The data contract: every type that one of navkit's layers hands to another.

A planner sees an :class:`Observation` and answers a :class:`Command`; between the stages of
the data flow travel the robot's profile (:class:`RobotSpec`), the lidar scan
(:class:`LaserScan`), the tracked pedestrians (:class:`Tracks`) and the static map as a grid
(:class:`OccupancyGrid`). Each is made in one layer and read in others (the scan by the
simulation, the sensors and the planners; the tracks by the tracker, the evaluation and the
planners; the grid by the world, the simulation and the planners; the profile by the BARN
worlds, the simulation and the planners), so defined in any one of them it would make the
layers below import the layers above. This module therefore sits on the ground floor: it
imports only the numeric kernels (:mod:`navkit.geometry`, :mod:`navkit.grid_search`) and the
scenario schema (:mod:`navkit.scenario`, for the lidar profile's type), and every layer from
``world/`` up may import it. It is one module so that a planner author reads the whole
contract in one place.

Frames: the robot frame has its origin at the robot's centre, x forward, y to the left; the
map (odometry) frame is the one the world is given in. Units: metres, seconds, radians.

Contents:

- the robot: :class:`RobotSpec` (limits and size), the profiles :data:`TURTLEBOT2` and
  :data:`JACKAL` (with the Jackal's lidar, :data:`JACKAL_LIDAR`), :func:`robot_spec`, and what
  a command does to the robot: :class:`Unicycle` and :func:`integrate_unicycle`;
- what the robot perceives: :class:`LaserScan`, :class:`Tracks`;
- the map it navigates by: :class:`OccupancyGrid`;
- the planner's input and output: :class:`Observation`, :class:`Command` and
  :class:`CommandDebug`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from navkit.geometry import rotate_into_frame, rotate_vectors
from navkit.grid_search import astar_cells
from navkit.scenario import LidarConfig

# --------------------------------------------------------------------------- the robot


@dataclass(frozen=True)
class RobotSpec:
    """Limits and size of a robot. Velocities [m/s, rad/s], accelerations [m/s^2, rad/s^2]."""

    name: str
    radius: float
    v_min: float
    v_max: float
    w_max: float
    acc_v: float
    acc_w: float

    def clip(self, v: float, w: float) -> tuple[float, float]:
        """Clip a command to the velocity limits; NaN becomes 0."""
        v = 0.0 if not math.isfinite(v) else min(max(v, self.v_min), self.v_max)
        w = 0.0 if not math.isfinite(w) else min(max(w, -self.w_max), self.w_max)
        return v, w


#: Turtlebot2 (DRL-VO's robot): v in [0, 0.5] m/s, w in [-2, 2] rad/s; accelerations from the
#: ROS dwa_local_planner configuration of the original (acc_lim_x 1.0, acc_lim_theta 2.0).
TURTLEBOT2 = RobotSpec("turtlebot2", radius=0.3, v_min=0.0, v_max=0.5, w_max=2.0,
                       acc_v=1.0, acc_w=2.0)
#: Clearpath Jackal (the BARN challenge robot): v in [0, 2] m/s; the angular limit and the
#: accelerations are navkit's assumptions for a skid-steer platform of that size.
JACKAL = RobotSpec("jackal", radius=0.3, v_min=0.0, v_max=2.0, w_max=3.14,
                   acc_v=2.0, acc_w=4.0)
#: The Jackal's lidar (BARN challenge): Hokuyo UTM-10LX, 720 beams over 270 deg, 0.1-10 m.
JACKAL_LIDAR = LidarConfig(beams=720, fov_deg=270.0, range_min=0.1, range_max=10.0)

PROFILES = {spec.name: spec for spec in (TURTLEBOT2, JACKAL)}


def robot_spec(profile: str, radius: float | None = None) -> RobotSpec:
    """The named profile, optionally with another body radius [m]."""
    spec = PROFILES[profile]
    return spec if radius is None else replace(spec, radius=radius)


class Unicycle:
    """Robot state and its integration. ``pose`` is (x, y, theta), ``twist`` (v, w).

    A commanded twist is clipped to the profile's velocity limits, then approached within the
    acceleration limits over one step, and the pose is integrated exactly along the resulting
    arc: what a :class:`Command` does to the robot.
    """

    def __init__(self, spec: RobotSpec, pose: tuple[float, float, float]):
        self.spec = spec
        self.pose = np.array(pose, dtype=float)
        self.twist = np.zeros(2)

    def apply(self, v_cmd: float, w_cmd: float, dt: float) -> None:
        """Clip the command, respect the acceleration limits for ``dt`` [s], integrate."""
        v_cmd, w_cmd = self.spec.clip(v_cmd, w_cmd)
        v0, w0 = self.twist.tolist()
        dv = self.spec.acc_v * dt
        dw = self.spec.acc_w * dt
        v = min(max(v_cmd, v0 - dv), v0 + dv)
        w = min(max(w_cmd, w0 - dw), w0 + dw)
        self.twist[0] = v
        self.twist[1] = w
        x, y, th = self.pose.tolist()
        self.pose[:] = integrate_unicycle(x, y, th, v, w, dt)


def integrate_unicycle(x: float, y: float, th: float, v: float, w: float,
                       dt: float) -> tuple[float, float, float]:
    """Exact arc integration of (v [m/s], w [rad/s]) over ``dt`` [s] from pose (x, y, th).

    Returns the new pose with the heading wrapped to [-pi, pi).
    """
    if abs(w) < 1e-9:
        th1 = th  # straight: the heading only gets wrapped
        x += v * dt * math.cos(th)
        y += v * dt * math.sin(th)
        return x, y, (th1 + math.pi) % (2 * math.pi) - math.pi
    th1 = th + w * dt
    x += v / w * (math.sin(th1) - math.sin(th))
    y -= v / w * (math.cos(th1) - math.cos(th))
    return x, y, (th1 + math.pi) % (2 * math.pi) - math.pi


# --------------------------------------------------------------------------- perception


@dataclass(frozen=True)
class LaserScan:
    """One planar scan: beam k points at ``angle_min + k * angle_increment`` [rad].

    ``ranges`` [m]; ``inf`` where the beam returned nothing (beyond range or dropped).
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float

    @property
    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(self.ranges.shape[0])

    def points(self) -> np.ndarray:
        """The finite returns as points (M, 2) in the robot frame [m]."""
        a = self.angles
        ok = np.isfinite(self.ranges)
        r = self.ranges[ok]
        return np.stack([r * np.cos(a[ok]), r * np.sin(a[ok])], axis=1)


@dataclass(frozen=True)
class Tracks:
    """Tracked pedestrians in one frame (odometry or robot frame, as the holder says).

    ``ids`` (N,) int track ids; ``positions`` (N, 2) [m]; ``velocities`` (N, 2) [m/s];
    ``covariances`` (N, 4, 4) of the state (x, y, vx, vy) [m, m/s]; ``ages`` (N,) [s] since the
    track was born.
    """

    ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    covariances: np.ndarray
    ages: np.ndarray

    @classmethod
    def empty(cls) -> Tracks:
        return cls(np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2)),
                   np.zeros((0, 4, 4)), np.zeros(0))

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def in_frame(self, x: float, y: float, theta: float) -> Tracks:
        """The same tracks expressed in the frame at pose (x, y, theta) (e.g. the robot's)."""
        if len(self) == 0:
            return self
        c, s = np.cos(theta), np.sin(theta)
        rot = np.zeros((4, 4))
        rot[:2, :2] = rot[2:, 2:] = np.array([[c, s], [-s, c]])
        cov = rot @ self.covariances @ rot.T
        return Tracks(self.ids, rotate_into_frame(self.positions, x, y, theta),
                      rotate_vectors(self.velocities, theta), cov, self.ages)

    def readonly(self) -> Tracks:
        """The same tracks with every array marked read-only."""
        for a in (self.ids, self.positions, self.velocities, self.covariances, self.ages):
            a.setflags(write=False)
        return self


# --------------------------------------------------------------------------- the map


@dataclass(frozen=True)
class OccupancyGrid:
    """A clearance field on a regular grid; row i is y, column j is x.

    ``clearance[i, j]`` is the signed distance [m] from the cell centre to the static geometry,
    ``origin`` the world position of cell (0, 0)'s lower-left corner, ``resolution`` the cell
    size [m]. Built from the static map by :meth:`navkit.world.static_map.StaticMap.
    occupancy_grid`, or from scans by :class:`navkit.world.mapping.ScanMapper`.

    :meth:`plan` is A* on the grid: cells are free when the robot's disc, grown by a safety
    margin, touches no static geometry, and as in a ROS costmap with an inflation layer, cells
    close to obstacles cost more to cross, so paths keep to the middle of doors and corridors
    instead of grazing wall ends: crossing a cell costs its length times
    ``1 + clearance_weight * max(0, 1 - (clearance - inflation) / clearance_range)``.
    """

    clearance: np.ndarray
    origin: tuple[float, float]
    resolution: float

    def occupied(self, inflation: float) -> np.ndarray:
        """Boolean grid: True where a disc of radius ``inflation`` [m] would touch geometry."""
        return self.clearance <= inflation

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell containing world point (x, y), clipped to the grid."""
        ny, nx = self.clearance.shape
        j = int((x - self.origin[0]) / self.resolution)
        i = int((y - self.origin[1]) / self.resolution)
        return min(max(i, 0), ny - 1), min(max(j, 0), nx - 1)

    def center_of(self, i: int, j: int) -> tuple[float, float]:
        return (self.origin[0] + (j + 0.5) * self.resolution,
                self.origin[1] + (i + 0.5) * self.resolution)

    def plan(self, start: tuple[float, float], goal: tuple[float, float], inflation: float,
             clearance_weight: float = 3.0, clearance_range: float = 0.6) -> np.ndarray | None:
        """Cheapest path (K, 2) [m] from start to goal avoiding cells within ``inflation``.

        ``clearance_weight`` [-] and ``clearance_range`` [m] set the extra cost of cells
        within ``clearance_range`` beyond the inflation (0 weight: the shortest path).
        Start and goal cells that lie inside the inflated obstacles are moved to the nearest
        free cell. The path begins at ``start`` and ends at ``goal``. Returns None when no
        path exists.
        """
        occ = self.occupied(inflation)
        closeness = 1.0 - (self.clearance - inflation) / max(clearance_range, 1e-9)
        multiplier = 1.0 + clearance_weight * np.clip(closeness, 0.0, 1.0)
        si, sj = self._nearest_free(occ, *self.cell_of(*start))
        gi, gj = self._nearest_free(occ, *self.cell_of(*goal))
        if si < 0 or gi < 0:
            return None
        cells = astar_cells(occ, multiplier, si, sj, gi, gj)
        if cells.shape[0] == 0:
            return None
        pts = np.empty((cells.shape[0], 2))
        pts[:, 0] = self.origin[0] + (cells[:, 1] + 0.5) * self.resolution
        pts[:, 1] = self.origin[1] + (cells[:, 0] + 0.5) * self.resolution
        pts[0] = start
        pts[-1] = goal
        return pts

    def _nearest_free(self, occ: np.ndarray, i: int, j: int) -> tuple[int, int]:
        if not occ[i, j]:
            return i, j
        free = np.argwhere(~occ)
        if free.size == 0:
            return -1, -1
        k = int(np.argmin((free[:, 0] - i) ** 2 + (free[:, 1] - j) ** 2))
        return int(free[k, 0]), int(free[k, 1])


# --------------------------------------------------------------------------- the planner's view


@dataclass(frozen=True)
class Observation:
    """The planner's view of one step (read-only arrays; robot frame unless named otherwise).

    A planner never sees the simulator's true state; pedestrians reach it only as ``tracks``
    from the perception pipeline (or ground truth under an explicit ground-truth perception
    mode).

    - ``time`` [s], ``step``, ``dt`` [s] the control period.
    - ``robot``: the robot's limits and radius; ``twist``: its current (v [m/s], w [rad/s]).
    - ``scan``: the newest lidar scan; ``scan_history``: the last scans' ranges, oldest first,
      newest last (the newest equals ``scan.ranges``).
    - ``tracks``: tracked pedestrians in the robot frame.
    - ``path``: the global path (K, 2) [m]; ``subgoal`` (2,): the pure-pursuit point on it;
      ``goal`` (2,): the current goal of the leg.
    - ``pose``: the robot's odometry pose (x, y, theta) in the map frame, and ``grid``: the
      static occupancy grid in the map frame, for planners that use the map.
    """

    time: float
    step: int
    dt: float
    robot: RobotSpec
    twist: np.ndarray
    scan: LaserScan
    scan_history: tuple[np.ndarray, ...]
    tracks: Tracks
    path: np.ndarray
    subgoal: np.ndarray
    goal: np.ndarray
    pose: np.ndarray
    grid: OccupancyGrid


@dataclass(frozen=True)
class CommandDebug:
    """What a planner may report next to its command, for plots, logs and tests.

    - ``trajectory`` (K, 2): the positions the planner predicts for the robot, robot frame [m].
    - ``sample``: the chosen sample in the planner's own decision space (a holonomic velocity
      (2,) [m/s] for the velocity-obstacle planners, (v [m/s], w [rad/s]) for DWA).
    - ``fallback``: why a safe fallback command replaced the planner's answer, or None.
    - ``info``: further named numbers (cost, solver iterations, solve time [ms], ...).
    """

    trajectory: np.ndarray | None = None
    sample: np.ndarray | None = None
    fallback: str | None = None
    info: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Command:
    """A velocity command: forward speed ``v`` [m/s] and turn rate ``w`` [rad/s].

    The caller clips it to the robot's limits (:meth:`RobotSpec.clip`) and the robot follows
    it as :class:`Unicycle` says.
    """

    v: float
    w: float
    debug: CommandDebug | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "v", float(self.v))
        object.__setattr__(self, "w", float(self.w))


__all__ = ["JACKAL", "JACKAL_LIDAR", "PROFILES", "TURTLEBOT2", "Command", "CommandDebug",
           "LaserScan", "Observation", "OccupancyGrid", "RobotSpec", "Tracks", "Unicycle",
           "integrate_unicycle", "robot_spec"]
