"""The A1-RD and A1-RC baselines: observation, actions and reward (numpy only).

Guldenring, Görner, Hendrich, Jacobsen & Zhang, "Learning Local Planners for Human-aware
Navigation in Indoor Environments", IROS 2020, as the DRL-VO paper (Xie & Dames, T-RO 2023,
Sec. V) ran them as the baselines A1-RD (discrete actions) and A1-RC (continuous actions):
a raw-data PPO policy on a 360 deg scan and waypoints of the global path, deciding at 10 Hz.

**Observation** (:func:`a1_observation`, 106 values in the robot frame):

- the scan as 90 sectors of 4 deg over the full circle, sector ``i`` covering the bearings
  ``[-180 + 4 i, -180 + 4 (i + 1))`` deg (sector 0 starts straight behind the robot, sector
  45 starts straight ahead); each sector holds the minimum range of its beams, clipped to
  ``range_cap`` and divided by it (0: touching, 1: nothing within ``range_cap``);
- the next 8 waypoints of the global path (x, y) [m] divided by ``waypoint_scale`` and
  clipped to [-1, 1]: the path is cut into waypoints every ``waypoint_spacing`` of its length
  from its start; the waypoints are the first 8 of them beyond the robot's place on the path
  (the arc length of the path point nearest the robot), the path's end standing in for those
  beyond it.

*Sectors the lidar does not cover.* The reference robot merged a front and a back lidar into
a full circle; navkit's Turtlebot2 lidar (UTM-30LX) covers 270 deg (+/-135 deg), which leaves
22 sectors behind the robot without a beam (and two sectors partly covered, which take the
minimum over their covered beams). They hold ``range_cap``, i.e. "no return". Reasons: every
action drives forward or turns on the spot (v >= 0), and a disc robot turning on the spot
cannot hit anything, so what lies behind never decides a collision; a constant carries no
false obstacle (0 m, the other natural fill, would read as a contact on every step, the
defect of the original DRL-VO lidar input with missing returns, see
:mod:`navkit.learning.features`); and the fill is the same in training and deployment, so the
network learns that those inputs carry nothing. Missing returns (inf, NaN) also read as
``range_cap``.

**Actions** (:func:`command_of`):

- ``a1-rd``: 6 discrete actions, the reference's table :data:`RD_ACTIONS` (v [m/s], w [rad/s]):
  turn right (0, -1.2), straight (0.8, 0), turn left (0, 1.2), arc left (0.8, 0.6), arc right
  (0.8, -0.6), stop (0, 0). The command is clipped to the robot's limits by the caller: on the
  Turtlebot2 (0.5 m/s) the 0.8 m/s actions drive at 0.5 m/s;
- ``a1-rc``: a in [-1, 1]^2 -> ``v = (a0 + 1) / 2 * 0.5`` in [0, 0.5] m/s,
  ``w = 0.5 a1`` in [-0.5, 0.5] rad/s.

**Reward** (:class:`A1Reward`): the DRL-VO paper gives none for these baselines; navkit uses
the reward the reference implementation's pedestrian agent was trained with (its reward
function "2.2", configured for the agent ``ppo2_1`` whose raw-data variants are the released
discrete and continuous agents), with its constants (:class:`A1RewardConfig`), per decision
(0.1 s):

- waypoints: ``+4.5 x`` the approach [m] to the next waypoint, ``-5.5 x`` the retreat from it,
  ``+0.8`` when the robot has passed a waypoint (the next one changed); 0 while the nearest
  static obstacle is within 0.2 m of the robot's body, and 0 for a change of more than 4
  decisions at top speed (a new global path);
- pedestrians: ``-7`` while a tracked pedestrian's body is within 0.19 m of the robot's body,
  unless the robot has been slower than 0.1 m/s for 0.8 s (the waiver that makes waiting
  worthwhile, the reason the paper saw A1-RD "stop and wait"). The reference measured 0.85 m
  from the centre of its robot of radius 0.66 m; navkit keeps the 0.19 m gap between bodies
  for its own robot;
- the leg's end (the protocol's outcome): ``+10`` at the goal, ``-15`` on any contact (the
  reference's collision penalty; the protocol ends the leg on a contact with a pedestrian as
  with a wall), 0 at the timeout (the reference gave none).

Departures, documented: the reference's waypoint counts as reached within 0.2 m of the robot,
navkit's once the robot's place on the path passes it (a robot that swerves around a person
still moves on); the reference read pedestrians from a pedestrian-only scan, navkit from the
tracks (the perception the planners get) with a body radius of ``ped_radius`` = 0.35 m; the
static distance is the occupancy grid's clearance at the robot's odometry pose (the
reference: a scan of the static obstacles only); its sanity clip (a step reward beyond
+/-2.5 without a goal or collision set to 0) is left out, the jump guard above covers what it
guarded.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

#: The planner kinds of this module.
A1_KINDS = ("a1-rd", "a1-rc")
#: The reference's discrete actions (v [m/s], w [rad/s]), in its order.
RD_ACTIONS = np.array([[0.0, -1.2], [0.8, 0.0], [0.0, 1.2], [0.8, 0.6], [0.8, -0.6],
                       [0.0, 0.0]])
#: A1-RC's continuous limits: v from 0 to RC_V_MAX [m/s], |w| up to RC_W_MAX [rad/s].
RC_V_MAX = 0.5
RC_W_MAX = 0.5
#: Decision rate of both baselines [Hz].
DECISION_HZ = 10.0


@dataclass(frozen=True)
class A1ObservationConfig:
    """How the A1 observation is built (the reference's sizes)."""

    sectors: int = 90
    """sectors of the full circle, each 360 / sectors deg wide [-]"""
    range_cap: float = 6.0
    """ranges are clipped to this and divided by it; also the value of a sector without a
    beam or return [m] (the reference's observation space ended at 6 m)"""
    waypoints: int = 8
    """waypoints of the global path [-]"""
    waypoint_spacing: float = 1.0
    """path length between waypoints [m] (8 m of path ahead; the training legs are 4-7 m)"""
    waypoint_scale: float = 8.0
    """waypoint coordinates are divided by this (then clipped to +-1) [m]"""

    def __post_init__(self) -> None:
        if self.sectors < 4 or self.waypoints < 1:
            raise ValueError("sectors must be >= 4 and waypoints >= 1")
        if min(self.range_cap, self.waypoint_spacing, self.waypoint_scale) <= 0:
            raise ValueError("range_cap, waypoint_spacing and waypoint_scale must be > 0")

    @property
    def size(self) -> int:
        """Length of the observation vector [-]."""
        return self.sectors + 2 * self.waypoints

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> A1ObservationConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})


_SECTOR_CACHE: dict[tuple[int, float, float, int], tuple[np.ndarray, np.ndarray]] = {}


def _sector_layout(n_beams: int, angle_min: float, angle_increment: float, sectors: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(beam order sorted by sector, start of each non-empty sector in it, as sector ids and
    offsets): cached per scan geometry."""
    key = (n_beams, float(angle_min), float(angle_increment), sectors)
    if key not in _SECTOR_CACHE:
        ang = angle_min + angle_increment * np.arange(n_beams)
        wrapped = (ang + math.pi) % (2.0 * math.pi)
        sector = np.minimum((wrapped / (2.0 * math.pi) * sectors).astype(np.int64),
                            sectors - 1)
        order = np.argsort(sector, kind="stable")
        ids, starts = np.unique(sector[order], return_index=True)
        _SECTOR_CACHE[key] = (order, np.stack([ids, starts]))
    return _SECTOR_CACHE[key]


def scan_sectors(ranges: np.ndarray, angle_min: float, angle_increment: float,
                 cfg: A1ObservationConfig) -> np.ndarray:
    """The sector minima (sectors,) of one scan, scaled to [0, 1] by ``range_cap``; a sector
    without a beam, and a missing return, read as ``range_cap`` (1)."""
    r = np.asarray(ranges, dtype=float)
    out = np.ones(cfg.sectors)
    if r.size == 0:
        return out
    order, (ids, starts) = _sector_layout(r.size, angle_min, angle_increment, cfg.sectors)
    r = np.where(np.isfinite(r), r, cfg.range_cap)
    out[ids] = np.minimum.reduceat(np.clip(r[order], 0.0, cfg.range_cap), starts) \
        / cfg.range_cap
    return out


def path_waypoints(path: np.ndarray, goal: np.ndarray, cfg: A1ObservationConfig
                   ) -> tuple[np.ndarray, int]:
    """(the next ``waypoints`` (W, 2) [m, robot frame], the index of the first on the path).

    Waypoints lie every ``waypoint_spacing`` of path length from the path's start (index k at
    arc length k * spacing, the path's end closing the list); the first returned is the first
    beyond the arc length of the path point nearest the robot. Without a path (fewer than two
    points) every waypoint is the goal and the index is 0."""
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    if p.shape[0] < 2:
        return np.tile(np.asarray(goal, dtype=float).reshape(1, 2), (cfg.waypoints, 1)), 0
    seg = np.hypot(*np.diff(p, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    here = arc[int(np.argmin(np.hypot(p[:, 0], p[:, 1])))]
    first = int(math.floor(here / cfg.waypoint_spacing + 1e-9)) + 1
    s = np.minimum((first + np.arange(cfg.waypoints)) * cfg.waypoint_spacing, arc[-1])
    return np.stack([np.interp(s, arc, p[:, 0]), np.interp(s, arc, p[:, 1])], axis=1), first


def a1_observation(obs: Any, cfg: A1ObservationConfig | None = None) -> np.ndarray:
    """The A1 observation (``cfg.size``,) float32 of a navkit Observation: the scan sectors,
    then the waypoints (x0, y0, x1, y1, ...) scaled (see the module docstring)."""
    cfg = cfg or A1ObservationConfig()
    scan = obs.scan
    sectors = scan_sectors(scan.ranges, scan.angle_min, scan.angle_increment, cfg)
    wps, _ = path_waypoints(obs.path, obs.goal, cfg)
    wp = np.clip(wps.reshape(-1) / cfg.waypoint_scale, -1.0, 1.0)
    return np.concatenate([sectors, wp]).astype(np.float32)


def command_of(kind: str, action: Any) -> tuple[float, float]:
    """The (v [m/s], w [rad/s]) of an action: an index into :data:`RD_ACTIONS` for ``a1-rd``,
    a in [-1, 1]^2 (clipped) for ``a1-rc``. Not yet clipped to a robot's limits."""
    if kind == "a1-rd":
        i = int(action)
        if not 0 <= i < len(RD_ACTIONS):
            raise ValueError(f"a1-rd action must be 0..{len(RD_ACTIONS) - 1}, got {action!r}")
        v, w = RD_ACTIONS[i]
        return float(v), float(w)
    if kind == "a1-rc":
        a = np.clip(np.nan_to_num(np.asarray(action, dtype=float).reshape(2)), -1.0, 1.0)
        return float((a[0] + 1.0) * 0.5 * RC_V_MAX), float(a[1] * RC_W_MAX)
    raise ValueError(f"unknown A1 kind {kind!r}; known: {', '.join(A1_KINDS)}")


def action_of(kind: str, v: float, w: float, v_max: float, w_max: float) -> Any:
    """The A1 action nearest a command (v [m/s], w [rad/s]) of a robot with limits
    ``v_max``, ``w_max`` (a teacher's label): for ``a1-rd`` the index of the discrete action
    whose command, clipped to those limits, is nearest in (v / v_max, w / w_max); for
    ``a1-rc`` the a in [-1, 1]^2 that :func:`command_of` maps to it (clipped)."""
    if kind == "a1-rd":
        table = np.stack([np.clip(RD_ACTIONS[:, 0], 0.0, v_max),
                          np.clip(RD_ACTIONS[:, 1], -w_max, w_max)], axis=1)
        d = np.hypot((table[:, 0] - v) / v_max, (table[:, 1] - w) / w_max)
        return int(np.argmin(d))
    if kind == "a1-rc":
        return np.clip(np.array([2.0 * v / RC_V_MAX - 1.0, w / RC_W_MAX], dtype=np.float32),
                       -1.0, 1.0)
    raise ValueError(f"unknown A1 kind {kind!r}; known: {', '.join(A1_KINDS)}")


# --------------------------------------------------------------------------- reward


@dataclass(frozen=True)
class A1RewardConfig:
    """Constants of the A1 reward (the reference implementation's pedestrian setup)."""

    waypoint_gain: float = 4.5
    """reward per metre of approach to the next waypoint [1/m]"""
    waypoint_retreat_gain: float = 5.5
    """penalty per metre of retreat from it [1/m]"""
    waypoint_bonus: float = 0.8
    """reward when the next waypoint changed (one passed) [-]"""
    static_gap: float = 0.2
    """no waypoint reward while a static obstacle is this close to the robot's body [m]"""
    jump_steps: float = 4.0
    """a waypoint distance change beyond jump_steps x v_max x dt counts 0 [-]"""
    ped_penalty: float = 7.0
    """penalty per decision with a pedestrian too near [-]"""
    ped_gap: float = 0.19
    """a pedestrian is too near when its body is this close to the robot's body [m]"""
    ped_radius: float = 0.35
    """body radius of a tracked pedestrian [m]"""
    wait_s: float = 0.8
    """no pedestrian penalty once the robot has been slow this long [s]"""
    wait_speed: float = 0.1
    """forward speeds below this count as waiting [m/s]"""
    goal_reward: float = 10.0
    """reward at the goal (the leg's success) [-]"""
    collision_penalty: float = 15.0
    """penalty on a contact (the leg's collision) [-]"""
    timeout_penalty: float = 0.0
    """penalty at the protocol's timeout (the reference gave none) [-]"""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class A1RewardTerms:
    """One decision's reward and its parts."""

    waypoint: float
    pedestrian: float

    @property
    def total(self) -> float:
        return self.waypoint + self.pedestrian

    def as_dict(self) -> dict[str, float]:
        return {"r_waypoint": self.waypoint, "r_pedestrian": self.pedestrian,
                "total": self.total}


def _static_clearance(obs: Any) -> float:
    """The occupancy grid's clearance [m] at the robot's odometry pose (inf off the grid)."""
    grid = obs.grid
    ny, nx = grid.clearance.shape
    j = int(math.floor((float(obs.pose[0]) - grid.origin[0]) / grid.resolution))
    i = int(math.floor((float(obs.pose[1]) - grid.origin[1]) / grid.resolution))
    if 0 <= i < ny and 0 <= j < nx:
        return float(grid.clearance[i, j])
    return math.inf


def _path_key(obs: Any) -> tuple[int, float, float]:
    """What identifies the global path across decisions: its length in points and its first
    point in the map frame (the robot-frame path moves with the robot)."""
    p = np.asarray(obs.path, dtype=float).reshape(-1, 2)
    if p.shape[0] == 0:
        return (0, 0.0, 0.0)
    x, y, th = (float(v) for v in obs.pose[:3])
    c, s = math.cos(th), math.sin(th)
    return (p.shape[0], round(x + c * p[0, 0] - s * p[0, 1], 3),
            round(y + s * p[0, 0] + c * p[0, 1], 3))


class A1Reward:
    """The A1 reward of a leg's decisions (state: the last waypoint, the time waited).

    :meth:`start` with a leg's first Observation, then :meth:`step` with each following
    decision's Observation (the reward of the transition that led to it), and
    :meth:`end` for the leg's last transition, by its protocol outcome."""

    def __init__(self, config: A1RewardConfig | None = None,
                 observation: A1ObservationConfig | None = None):
        self.config = config or A1RewardConfig()
        self.observation = observation or A1ObservationConfig()
        self.started = False

    def _waypoint(self, obs: Any) -> tuple[tuple[int, float, float], int, float]:
        wps, index = path_waypoints(obs.path, obs.goal, self.observation)
        return _path_key(obs), index, float(np.hypot(*wps[0]))

    def start(self, obs: Any) -> None:
        self.key_, self.index_, self.dist_ = self._waypoint(obs)
        self.wait_s_ = 0.0
        self.started = True

    def step(self, obs: Any) -> A1RewardTerms:
        c = self.config
        if not self.started:
            raise RuntimeError("A1Reward.step before start")
        dt = float(obs.dt)
        radius = float(obs.robot.radius)
        key, index, dist = self._waypoint(obs)
        r_wp = 0.0
        if key == self.key_:
            if index > self.index_:
                r_wp = c.waypoint_bonus
            elif index == self.index_:
                diff = self.dist_ - dist
                if abs(diff) <= c.jump_steps * obs.robot.v_max * dt:
                    r_wp = c.waypoint_gain * diff if diff >= 0 else c.waypoint_retreat_gain * diff
        if _static_clearance(obs) < radius + c.static_gap:
            r_wp = 0.0
        self.key_, self.index_, self.dist_ = key, index, dist
        self.wait_s_ = self.wait_s_ + dt if abs(float(obs.twist[0])) < c.wait_speed else 0.0
        r_ped = 0.0
        pos = np.asarray(obs.tracks.positions, dtype=float).reshape(-1, 2)
        if pos.shape[0] and self.wait_s_ < c.wait_s - 1e-9:
            gap = float(np.hypot(pos[:, 0], pos[:, 1]).min()) - c.ped_radius - radius
            if gap < c.ped_gap:
                r_ped = -c.ped_penalty
        return A1RewardTerms(r_wp, r_ped)

    def end(self, outcome: str) -> float:
        """The last transition's reward: the goal reward, the collision or timeout penalty
        (0 for an error); the next leg starts afresh."""
        self.started = False
        c = self.config
        return {"success": c.goal_reward, "collision": -c.collision_penalty,
                "timeout": -c.timeout_penalty}.get(outcome, 0.0)


__all__ = ["A1ObservationConfig", "A1Reward", "A1RewardConfig", "A1RewardTerms", "A1_KINDS",
           "DECISION_HZ", "RC_V_MAX", "RC_W_MAX", "RD_ACTIONS", "a1_observation",
           "action_of", "command_of", "path_waypoints", "scan_sectors"]
