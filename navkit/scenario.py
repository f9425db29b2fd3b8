"""The scenario schema: the models of a versioned, validated YAML description of a world and
its crowd.

A scenario holds the static world (walls, polygons, round and box obstacles), the robot
(profile, radius, start pose), a fixed goal sequence, the crowd (model, default size,
pedestrian groups with routes or spawn regions, speeds and behaviour mix), the sensors and
the time step. Every model forbids unknown keys. Reading a file, within its limits, and the
readable errors of one that fails are :mod:`navkit.scenario_files`.

Units: metres, seconds, radians unless a key says ``_deg``.

Numbers must be finite (no NaN / inf) and within bounds that mean something: ``sim.dt`` in
[1 ms, 0.5 s], ``goal_tolerance`` at most 2 m, at most :data:`MAX_PEDS` pedestrians, a world
at most :data:`MAX_EXTENT_M` across, seeds below 2^63.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    model_serializer,
    model_validator,
)

SCHEMA_VERSION = 1

#: the largest crowd (a scenario's crowd.size, ``--peds``)
MAX_PEDS = 1000
#: the largest world extent along x or y [m]
MAX_EXTENT_M = 1000.0
#: seeds are stored as SQLite integers (signed 64 bit)
MAX_SEED = 2**63 - 1
#: the highest arrival rate of a one-way flow [pedestrians/s]
MAX_FLOW_RATE = 100.0
#: without a source, a flow's pedestrians enter up to this far from their route's first
#: waypoint along x and y [m]
FLOW_SOURCE_SPREAD = 0.5

Point = tuple[float, float]


class Strict(BaseModel):
    """Base for every scenario model: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Circle(Strict):
    """A round obstacle."""

    center: Point = Field(description="centre (x, y) [m]")
    radius: float = Field(gt=0, description="radius [m]")


class Box(Strict):
    """A rectangular obstacle."""

    center: Point = Field(description="centre (x, y) [m]")
    size: tuple[float, float] = Field(description="width along x and height along y [m]")
    angle: float = Field(0.0, description="rotation [rad]")

    @model_validator(mode="after")
    def _positive(self) -> Box:
        if min(self.size) <= 0:
            raise ValueError("size must be two positive lengths [m]")
        return self


class WorldGeometry(Strict):
    """Static geometry. Walls are open polylines; polygons are closed solid obstacles."""

    bounds: tuple[float, float, float, float] = Field(
        description="map extent (xmin, ymin, xmax, ymax) [m]")
    walls: list[list[Point]] = Field(default_factory=list,
                                     description="polylines, each a list of (x, y) [m]")
    polygons: list[list[Point]] = Field(default_factory=list,
                                        description="closed solid polygons [m]")
    circles: list[Circle] = Field(default_factory=list)
    boxes: list[Box] = Field(default_factory=list)

    @model_validator(mode="after")
    def _shapes(self) -> WorldGeometry:
        x0, y0, x1, y1 = self.bounds
        if not (x1 > x0 and y1 > y0):
            raise ValueError("bounds must be (xmin, ymin, xmax, ymax) with xmax > xmin, "
                             "ymax > ymin")
        if max(x1 - x0, y1 - y0) > MAX_EXTENT_M:
            raise ValueError(f"bounds: the world may be at most {MAX_EXTENT_M:g} m across")
        for i, w in enumerate(self.walls):
            if len(w) < 2:
                raise ValueError(f"walls.{i}: a wall needs at least 2 points")
        for i, p in enumerate(self.polygons):
            if len(p) < 3:
                raise ValueError(f"polygons.{i}: a polygon needs at least 3 points")
        return self


class RobotConfig(Strict):
    """The robot: kinematic profile, body radius and default start pose."""

    profile: Literal["turtlebot2", "jackal"] = "turtlebot2"
    radius: float = Field(0.3, gt=0, le=2.0, description="body radius [m]")
    start: tuple[float, float, float] = Field(
        description="start pose (x [m], y [m], heading [rad])")
    visible_to_crowd: bool = Field(True, description="pedestrians see and react to the robot")


class SpeedDistribution(Strict):
    """Desired walking speed: normal, truncated to [min, max]."""

    mean: float = Field(1.34, gt=0, description="[m/s]")
    std: float = Field(0.26, ge=0, description="[m/s]")
    min: float = Field(0.4, ge=0, description="[m/s]")
    max: float = Field(2.0, gt=0, description="[m/s]")


class BehaviourMix(Strict):
    """Proportions of reactions to the robot; normalised to sum to 1."""

    ignore: float = Field(0.0, ge=0, description="walks as if the robot were not there")
    avoid: float = Field(1.0, ge=0, description="social-force repulsion from the robot")
    curious: float = Field(0.0, ge=0, description="stops to watch or follows for a while")
    scared: float = Field(0.0, ge=0, description="keeps a large distance")

    @model_validator(mode="after")
    def _some(self) -> BehaviourMix:
        if self.ignore + self.avoid + self.curious + self.scared <= 0:
            raise ValueError("at least one behaviour proportion must be positive")
        return self

    def weights(self) -> list[float]:
        """Proportions in the order ignore, avoid, curious, scared, summing to 1."""
        w = [self.ignore, self.avoid, self.curious, self.scared]
        total = sum(w)
        return [x / total for x in w]


class Region(Strict):
    """An axis-aligned rectangle (xmin, ymin, xmax, ymax) [m]."""

    rect: tuple[float, float, float, float]


class Flow(Strict):
    """Arrivals of a one-way group (``walk: one_way``): pedestrians enter at a source, walk
    their route once and leave at its sink.

    After the birth and death waypoints of PEDSIM (pedsim_ros: an agent that reaches its death
    waypoint, within that waypoint's radius, re-enters at its birth waypoint, which ``keep``
    does) and the agent sources of crowd simulators (JuPedSim's sources, one batch every
    ``frequency`` seconds, and Vadere's Poisson sources), which ``regular`` and ``poisson``
    do. The group's share of the crowd size is its pool: at most that many of its
    pedestrians are in the world at once, and an arrival that finds the pool full, or no
    free place at the source, waits.
    """

    arrivals: Literal["poisson", "regular", "keep"] = Field(
        "poisson", description="poisson: arrivals at random times, ``rate`` per second on "
        "average; regular: one every 1/rate seconds; keep: the group's whole share of the "
        "crowd size walks at all times, a new pedestrian entering as one leaves")
    rate: float | None = Field(None, gt=0, le=MAX_FLOW_RATE,
                               description="arrivals per second, each a social group of "
                               "group_size pedestrians [1/s] (poisson and regular only)")
    source: Region | None = Field(None, description="where pedestrians enter (default: up to "
                                  "0.5 m from their route's first waypoint along x and y); "
                                  "they walk on to the route's second waypoint")
    sink: Region | None = Field(None, description="where they leave once on their last leg "
                                "(default: on coming within 0.6 m of the route's last "
                                "waypoint, as at any waypoint)")
    prefill: bool = Field(True, description="start with the routes already populated, near "
                          "the steady state; false: the world starts without the group and "
                          "fills from the sources")

    @model_validator(mode="after")
    def _rate(self) -> Flow:
        if self.arrivals == "keep" and self.rate is not None:
            raise ValueError("rate: arrivals 'keep' replaces each pedestrian that leaves and "
                             "takes no rate")
        if self.arrivals != "keep" and self.rate is None:
            raise ValueError(f"rate: arrivals '{self.arrivals}' needs a rate "
                             "[pedestrians/s]")
        return self


class PedestrianGroup(Strict):
    """A share of the crowd walking the same routes with the same speed and behaviour mix.

    Each pedestrian walks one of ``routes``, chosen at random, as ``walk`` says: round the
    loop (the default), back and forth between its ends, or once from its first to its last
    waypoint with the arrivals of ``flow``. A looping pedestrian starts at a random point of
    its route, or inside ``spawn`` when given.
    """

    name: str = "crowd"
    weight: float = Field(1.0, gt=0, description="share of the crowd size given to this group")
    routes: list[list[Point]] = Field(min_length=1, description="waypoint routes [m]")
    spawn: Region | None = None
    group_size: tuple[int, int] = Field((1, 1), description="social group size range (min, max)")
    speed: SpeedDistribution = SpeedDistribution()
    behaviours: BehaviourMix = BehaviourMix()
    walk: Literal["loop", "back_and_forth", "one_way"] = Field(
        "loop", description="loop: from the last waypoint back to the first and on; "
        "back_and_forth: first to last and back again, turning at the ends; one_way: first "
        "to last once, then the pedestrian leaves (needs a flow)")
    flow: Flow | None = Field(None, description="the arrivals of a one_way group")

    @model_validator(mode="after")
    def _routes(self) -> PedestrianGroup:
        for i, r in enumerate(self.routes):
            if len(r) < 2:
                raise ValueError(f"routes.{i}: a route needs at least 2 waypoints")
        lo, hi = self.group_size
        if lo < 1 or hi < lo or hi > MAX_PEDS:
            raise ValueError(f"group_size must be (min, max) with 1 <= min <= max <= "
                             f"{MAX_PEDS}")
        if self.walk == "one_way" and self.flow is None:
            raise ValueError("flow: walk 'one_way' needs a flow (arrivals and rate)")
        if self.walk != "one_way" and self.flow is not None:
            raise ValueError(f"flow: only a one_way group takes a flow (walk is "
                             f"'{self.walk}')")
        if self.flow is not None and self.spawn is not None:
            raise ValueError("spawn: a one_way group enters at flow.source, not in a spawn "
                             "area")
        return self

    def steady_arrivals(self) -> float:
        """A one-way group's mean number of arrivals (social groups) on its routes in the
        steady state (Little's law): ``flow.rate`` [1/s] x the time to walk a route of the
        routes' mean length at the mean desired speed [s]; 0 for ``keep``."""
        if self.flow is None or self.flow.rate is None:
            return 0.0
        lengths = [float(np.hypot(*np.diff(np.asarray(r, dtype=float), axis=0).T).sum())
                   for r in self.routes]
        return self.flow.rate * float(np.mean(lengths)) / self.speed.mean

    @model_serializer(mode="wrap")
    def _dump(self, handler: Any) -> dict[str, Any]:
        # a group that uses neither key dumps as before they existed, so that the canonical
        # JSON of every existing world, and with it every stored run id, stays the same
        data = handler(self)
        if self.walk == "loop":
            data.pop("walk", None)
        if self.flow is None:
            data.pop("flow", None)
        return data


def split_counts(total: int, weights: list[float]) -> list[int]:
    """Split ``total`` by ``weights`` with the largest-remainder rule (sums exactly): the
    crowd size shared out by the groups' weights."""
    if not weights:
        return []
    w = np.asarray(weights, dtype=float)
    exact = total * w / w.sum()
    counts = np.floor(exact).astype(int)
    rest = total - counts.sum()
    order = np.argsort(-(exact - counts), kind="stable")
    counts[order[:rest]] += 1
    return counts.tolist()


class CrowdConfig(Strict):
    """The crowd: motion model, default size and groups."""

    model: Literal["social_force", "orca"] = "social_force"
    size: int = Field(35, ge=0, le=MAX_PEDS,
                      description="default number of pedestrians (--peds overrides)")
    radius: float = Field(0.35, gt=0, description="pedestrian body radius [m] (PEDSIM)")
    robot_force: float = Field(
        1.0, ge=0, description="strength of the robot repulsion, x social force [-]")
    group_model: Literal["moussaid2010", "navkit"] = Field(
        "moussaid2010", description="social-force group terms: the formulas of Moussaid et al. "
        "2010 with PEDSIM's constants, or navkit 0.1's variant (docs/simulation.md)")
    groups: list[PedestrianGroup] = Field(default_factory=list)


class LidarConfig(Strict):
    """Planar lidar. Defaults: Hokuyo UTM-30LX at 20 Hz."""

    beams: int = Field(1080, ge=1, le=10000)
    fov_deg: float = Field(270.0, gt=0, le=360.0, description="field of view [deg]")
    range_min: float = Field(0.1, ge=0, description="[m]")
    range_max: float = Field(30.0, gt=0, le=1000.0, description="[m]")
    rate_hz: float = Field(20.0, gt=0, le=1000.0, description="scan rate [Hz]")
    noise_std: float = Field(0.01, ge=0, description="Gaussian range noise [m]")
    dropout: float = Field(0.0, ge=0, lt=1, description="probability a beam returns nothing")


class OdometryConfig(Strict):
    """Odometry: the true pose, optionally with drift (random walk) noise."""

    drift_xy_std: float = Field(0.0, ge=0, description="position drift per sqrt(s) [m/sqrt(s)]")
    drift_theta_std: float = Field(0.0, ge=0, description="heading drift per sqrt(s) [rad/sqrt(s)]")


class SensorsConfig(Strict):
    lidar: LidarConfig = LidarConfig()
    odometry: OdometryConfig = OdometryConfig()


class SimConfig(Strict):
    dt: float = Field(0.05, ge=0.001, le=0.5, description="time step [s] (the lidar's 20 Hz)")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="base seed; trials and legs spawn "
                      "from it")


class NavigationConfig(Strict):
    """What the robot knows of the static world (see :mod:`navkit.world.mapping`)."""

    map: Literal["known", "unknown"] = Field(
        "known", description="known: global paths are planned on the static map; unknown: "
        "the robot has only odometry and lidar, and its global path is replanned on a "
        "costmap built from the scans (the BARN Challenge setting)")
    replan_period: float = Field(1.0, gt=0, description="unknown map: the global path is "
                                 "replanned at least this often, and at once when the "
                                 "costmap blocks it [s]")
    map_resolution: float = Field(0.1, gt=0, le=1.0, description="unknown map: cell size of "
                                  "the scan-built costmap [m]")


class Scenario(Strict):
    """A complete scenario (schema version 1)."""

    version: Literal[1] = Field(description="schema version")
    name: str
    description: str = ""
    world: WorldGeometry
    robot: RobotConfig
    goals: list[Point] = Field(min_length=1, description="the goal sequence [m]")
    goal_tolerance: float = Field(0.3, gt=0, le=2.0,
                                  description="goal reached within this distance [m]")
    crowd: CrowdConfig = CrowdConfig()
    sensors: SensorsConfig = SensorsConfig()
    sim: SimConfig = SimConfig()
    navigation: NavigationConfig = NavigationConfig()
