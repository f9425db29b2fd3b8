"""The DRL-VO reward: goal progress, obstacle proximity, turning and the velocity-obstacle
heading term (Xie & Dames, T-RO 2023, Sec. IV-C and Algorithm 1).

``r = r_g + r_c + r_w + r_d`` with the paper's constants (:class:`RewardConfig`):

- :func:`goal_reward` r_g: ``+20`` when the goal is within 0.3 m, ``-20`` at the timeout,
  otherwise ``3.2 (d_prev - d_now)``, the progress towards the final goal [m];
- :func:`collision_reward` r_c: ``-20`` when the nearest obstacle is within d_r = 0.3 m (a
  collision), ``-0.2 (d_m - d)`` within d_m = 1.2 m (the original code used 0.9 m), else 0;
- :func:`angular_reward` r_w: ``-0.1 |w|`` when ``|w| > 1`` rad/s;
- :func:`heading_reward` r_d: ``0.6 (pi/6 - |theta_d|)``, ``theta_d`` the desired heading (robot
  frame) of :func:`desired_heading`, Algorithm 1.

The DRL ablation of the paper is the same reward without r_d (``use_heading=False``).

Algorithm 1 samples N headings theta_u in [-pi, pi); heading theta_u is *free* when, for every
tracked pedestrian B, the relative velocity ``v_A (cos theta_u, sin theta_u) - v_B`` points
outside B's collision cone ``[theta_B - beta, theta_B + beta]`` with
``theta_B = atan2(p_By, p_Bx)`` and ``sin beta = (r_A + r_B) / |p_B|``; ``theta_d`` is the free
heading closest to the sub-goal direction, ``pi/2`` when none is free, and the sub-goal
direction itself when no pedestrian is near. ``v_A`` is the robot's current forward speed.

Defects of the original implementation, fixed here (each pinned by a test):

1. *Angles not wrapped.* The original compared raw differences of ``atan2`` angles, so a
   cone straddling +/-pi (a pedestrian behind the robot) or a sub-goal direction near +/-pi
   was judged wrongly. All differences are wrapped to [-pi, pi) here.
2. *Overlap gave NaN.* With ``|p_B| < r_A + r_B`` the original's ``arcsin`` returned NaN, every
   comparison with NaN was false and the heading counted as *free*. Here a pedestrian
   within the combined radius blocks every heading.
3. *Zero relative velocity.* When ``v_A (cos, sin) - v_B`` is (almost) zero, e.g. a standing
   robot next to a standing pedestrian, its direction is undefined (``atan2(0, 0) = 0``) and
   the original tested an arbitrary direction. Such a heading cannot close the distance and
   is free here.

The original's other settings are kept as configurable constants: only pedestrians within
``vo_range`` = 7 m are considered, ``r_A + r_B`` = ``vo_combined_radius`` = 0.9 m, N = 60.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RewardConfig:
    """Constants of the DRL-VO reward (paper values)."""

    goal_reward: float = 20.0
    """r_g on reaching the goal [-]"""
    goal_tolerance: float = 0.3
    """the goal is reached within this distance [m]"""
    timeout_penalty: float = 20.0
    """r_g = -timeout_penalty at the timeout [-]"""
    progress_gain: float = 3.2
    """r_g = progress_gain * progress [1/m]"""
    progress_window: int = 1
    """progress measured over this many steps (paper 1; the original code 10) [-]"""
    collision_penalty: float = 20.0
    """r_c on a collision [-]"""
    collision_distance: float = 0.3
    """d_r: nearest obstacle within this counts as a collision [m]"""
    near_distance: float = 1.2
    """d_m: the proximity penalty starts here (the original code: 0.9) [m]"""
    near_gain: float = 0.2
    """r_c = -near_gain * (d_m - d) [1/m]"""
    spin_threshold: float = 1.0
    """r_w applies above this turn rate [rad/s]"""
    spin_gain: float = 0.1
    """r_w = -spin_gain * |w| [s/rad]"""
    use_heading: bool = True
    """include r_d (DRL-VO); False gives the DRL ablation"""
    heading_gain: float = 0.6
    """r_d = heading_gain * (heading_bias - |theta_d|) [1/rad]"""
    heading_bias: float = math.pi / 6
    """[rad]"""
    vo_headings: int = 60
    """N, headings sampled by Algorithm 1 [-]"""
    vo_range: float = 7.0
    """pedestrians farther than this are ignored by Algorithm 1 [m]"""
    vo_combined_radius: float = 0.9
    """r_A + r_B in Algorithm 1 [m]"""
    no_free_heading: float = math.pi / 2
    """theta_d when every heading is blocked [rad]"""

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> RewardConfig:
        return cls(**{k: v for k, v in data.items() if k in cls.__dataclass_fields__})


DEFAULT = RewardConfig()


def _wrap(a: np.ndarray | float) -> np.ndarray | float:
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def goal_reward(progress: float, reached: bool, timed_out: bool,
                config: RewardConfig = DEFAULT) -> float:
    """r_g: goal bonus, timeout penalty, or ``progress_gain * progress`` (progress [m])."""
    if reached:
        return config.goal_reward
    if timed_out:
        return -config.timeout_penalty
    return config.progress_gain * float(progress)


def collision_reward(nearest: float, config: RewardConfig = DEFAULT,
                     collided: bool = False) -> float:
    """r_c from the distance [m] to the nearest obstacle (``inf`` when nothing is seen);
    ``collided`` (a contact reported by the simulation) counts as a collision too."""
    d = float(nearest)
    if collided or d <= config.collision_distance:
        return -config.collision_penalty
    if d <= config.near_distance:
        return -config.near_gain * (config.near_distance - d)
    return 0.0


def angular_reward(w: float, config: RewardConfig = DEFAULT) -> float:
    """r_w: ``-spin_gain |w|`` above ``spin_threshold`` [rad/s], else 0."""
    w = abs(float(w))
    return -config.spin_gain * w if w > config.spin_threshold else 0.0


def vo_headings(n: int) -> np.ndarray:
    """The N headings Algorithm 1 tests: ``-pi + 2 pi k / N``, k = 0..N-1 [rad]."""
    return -math.pi + 2.0 * math.pi * np.arange(n) / n


def free_headings(positions: np.ndarray, velocities: np.ndarray, speed: float,
                  config: RewardConfig = DEFAULT) -> tuple[np.ndarray, np.ndarray]:
    """(headings (N,), free (N,) bool) of Algorithm 1 for pedestrians at ``positions`` (M, 2)
    [m] moving at ``velocities`` (M, 2) [m/s], robot frame, robot speed ``speed`` [m/s].

    Pedestrians beyond ``vo_range`` are ignored (see the module docstring for the fixes).
    """
    th = vo_headings(config.vo_headings)
    free = np.ones(th.shape[0], dtype=bool)
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    v = np.asarray(velocities, dtype=float).reshape(-1, 2)
    if p.shape[0] == 0:
        return th, free
    d = np.hypot(p[:, 0], p[:, 1])
    near = d <= config.vo_range
    if not near.any():
        return th, free
    p, v, d = p[near], v[near], d[near]
    r = config.vo_combined_radius
    if (d <= r).any():  # fix 2: overlapping pedestrian blocks every heading
        return th, np.zeros_like(free)
    theta_b = np.arctan2(p[:, 1], p[:, 0])
    beta = np.arcsin(r / d)
    ux, uy = speed * np.cos(th), speed * np.sin(th)
    rel_x = ux[:, None] - v[None, :, 0]  # (N, M)
    rel_y = uy[:, None] - v[None, :, 1]
    moving = np.hypot(rel_x, rel_y) > 1e-6  # fix 3: no relative motion, no collision
    rel_dir = np.arctan2(rel_y, rel_x)
    inside = np.abs(_wrap(rel_dir - theta_b[None, :])) <= beta[None, :]  # fix 1: wrapped
    free = ~(inside & moving).any(axis=1)
    return th, free


def desired_heading(positions: np.ndarray, velocities: np.ndarray, speed: float,
                    subgoal: np.ndarray, config: RewardConfig = DEFAULT) -> float:
    """theta_d of Algorithm 1 [rad, robot frame]: the free heading closest to the sub-goal
    direction; ``no_free_heading`` when all are blocked; the sub-goal direction when no
    pedestrian is within ``vo_range``."""
    goal_dir = math.atan2(float(subgoal[1]), float(subgoal[0]))
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    if p.shape[0] == 0 or not (np.hypot(p[:, 0], p[:, 1]) <= config.vo_range).any():
        return goal_dir
    th, free = free_headings(p, velocities, speed, config)
    if not free.any():
        return config.no_free_heading
    cand = th[free]
    return float(cand[np.argmin(np.abs(_wrap(cand - goal_dir)))])


def heading_reward(theta_d: float, config: RewardConfig = DEFAULT) -> float:
    """r_d = ``heading_gain (heading_bias - |theta_d|)`` (theta_d wrapped first)."""
    return config.heading_gain * (config.heading_bias - abs(float(_wrap(theta_d))))


@dataclass(frozen=True)
class RewardTerms:
    """One step's reward and its parts."""

    r_g: float
    r_c: float
    r_w: float
    r_d: float
    theta_d: float

    @property
    def total(self) -> float:
        return self.r_g + self.r_c + self.r_w + self.r_d

    def as_dict(self) -> dict[str, float]:
        return {"r_g": self.r_g, "r_c": self.r_c, "r_w": self.r_w, "r_d": self.r_d,
                "theta_d": self.theta_d, "total": self.total}


def drlvo_reward(*, progress: float, reached: bool, timed_out: bool, nearest: float,
                 collided: bool, w: float, ped_positions: np.ndarray,
                 ped_velocities: np.ndarray, speed: float, subgoal: np.ndarray,
                 config: RewardConfig = DEFAULT) -> RewardTerms:
    """The full reward of one step (robot frame for pedestrians and sub-goal).

    ``progress`` [m] towards the final goal, ``nearest`` [m] the nearest scan return,
    ``collided`` a contact, ``w`` [rad/s] the turn rate, ``speed`` [m/s] the forward speed.
    With ``config.use_heading`` False, r_d is 0 (the DRL ablation).
    """
    rg = goal_reward(progress, reached, timed_out, config)
    rc = collision_reward(nearest, config, collided)
    rw = angular_reward(w, config)
    if config.use_heading:
        theta_d = desired_heading(ped_positions, ped_velocities, speed, subgoal, config)
        rd = heading_reward(theta_d, config)
    else:
        theta_d, rd = float("nan"), 0.0
    return RewardTerms(rg, rc, rw, rd, theta_d)





def protocol_reward_config(use_heading: bool = True) -> RewardConfig:
    """The paper's constants with the protocol's collision: a contact ends the leg with
    ``-collision_penalty`` (:func:`leg_end_reward`), so a return within d_r no longer counts
    as one (``collision_distance`` 0); the shaping within d_m = 1.2 m stays."""
    return RewardConfig(use_heading=use_heading, collision_distance=0.0)


def step_reward(previous_goal_distance: float, obs: Any, config: RewardConfig) -> RewardTerms:
    """The reward of a decision step that ended in the Observation ``obs`` (robot frame):
    progress to the goal since ``previous_goal_distance`` [m], the nearest scan return, the
    turn rate and forward speed of ``obs.twist``, the tracks and the sub-goal."""
    ranges = obs.scan.ranges
    finite = ranges[np.isfinite(ranges)]
    return drlvo_reward(progress=previous_goal_distance - float(np.hypot(*obs.goal)),
                        reached=False, timed_out=False,
                        nearest=float(finite.min()) if finite.size else math.inf,
                        collided=False, w=float(obs.twist[1]),
                        ped_positions=obs.tracks.positions,
                        ped_velocities=obs.tracks.velocities, speed=float(obs.twist[0]),
                        subgoal=obs.subgoal, config=config)


def leg_end_reward(outcome: str, config: RewardConfig) -> float:
    """The last step's reward of a leg by its protocol outcome: r_g at the goal, the collision
    penalty on contact, the timeout penalty at the timeout (0 for an error)."""
    return {"success": config.goal_reward, "collision": -config.collision_penalty,
            "timeout": -config.timeout_penalty}.get(outcome, 0.0)


__all__ = ["DEFAULT", "RewardConfig", "RewardTerms", "angular_reward", "collision_reward",
           "desired_heading", "drlvo_reward", "free_headings", "goal_reward",
           "heading_reward", "leg_end_reward", "protocol_reward_config", "step_reward",
           "vo_headings"]
