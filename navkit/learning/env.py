"""A gymnasium environment for DRL-VO and DRL: a thin adapter over the protocol's legs.

Registered ids (on import of this module, or through ``gymnasium.make("navkit/DRLVO-v0")``,
which imports it):

- ``navkit/DRLVO-v0``: the full DRL-VO reward (r_g + r_c + r_w + r_d);
- ``navkit/DRL-v0``: the paper's DRL ablation, without r_d.

An episode is one leg of a protocol trial (:meth:`navkit.eval.protocol.Trial.leg_steps`, the
loop the evaluation runs): the same simulation, perception (MHT at 10 Hz by default), global
path, sub-goal, timeout and outcome (:func:`~navkit.eval.protocol.leg_outcome`). It ends on a
contact (terminated, r = -20), at the goal (terminated, +20) or at the protocol's timeout
(truncated, -20). ``reset(seed=s)`` starts a new trial in ``world`` with ``peds`` pedestrians
(an int, or a (low, high) range drawn from the seed) and a random goal sequence drawn from
``s`` (:func:`navkit.learning.imitation.random_goal_sequence`; ``random_goals=False`` keeps the
world's own sequence); ``reset()`` without a seed goes on with the next leg of the running
trial, from where the robot is after a success or put down at the failed leg's goal after a
failure, as in the protocol.

Each step is one decision (every simulation step: 20 Hz, the lidar's rate). The action
a in [-1, 1]^2 maps to ``v = (a0 + 1) / 2 * v_max`` and ``w = a1 * w_max`` (0.25 (a0 + 1) and
2 a1 for the Turtlebot2). The observation is the flat DRL-VO vector of
:mod:`navkit.learning.features` (19202 values in [-1, 1]) of the Observation that a planner
would receive, exposed as :attr:`DRLVOEnv.observation_`. The reward is
:func:`~navkit.learning.rewards.step_reward` per step and
:func:`~navkit.learning.rewards.leg_end_reward` at the leg's end, with
:func:`~navkit.learning.rewards.protocol_reward_config`. When a leg ends the returned
observation is that of the last decision (the leg's final state is not a decision point).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from navkit.contract import Command
from navkit.learning.features import FeatureConfig, drlvo_features
from navkit.learning.rewards import leg_end_reward, protocol_reward_config, step_reward

ENV_ID = "navkit/DRLVO-v0"
DRL_ENV_ID = "navkit/DRL-v0"


def action_to_command(action: np.ndarray, v_max: float, w_max: float) -> tuple[float, float]:
    """Normalised action a in [-1, 1]^2 (clipped) -> (v [m/s], w [rad/s])."""
    a = np.clip(np.nan_to_num(np.asarray(action, dtype=float).reshape(2)), -1.0, 1.0)
    return float((a[0] + 1.0) * 0.5 * v_max), float(a[1] * w_max)


def command_to_action(v: float, w: float, v_max: float, w_max: float) -> np.ndarray:
    """(v, w) -> the normalised action that :func:`action_to_command` maps back to it."""
    a = np.array([2.0 * v / v_max - 1.0, w / w_max], dtype=np.float32)
    return np.clip(a, -1.0, 1.0)


class DRLVOEnv(gym.Env):
    """DRL-VO training environment over protocol legs (see the module docstring).

    ``world``: a training world; ``peds``: crowd size or (low, high); ``legs``: legs per trial
    before ``reset()`` starts a new trial by itself; ``heading_reward`` False gives the DRL
    ablation; ``perception``: ``mht``, ``gnn`` or ``ground-truth``.
    """

    metadata = {"render_modes": []}

    def __init__(self, world: str = "lobby", peds: int | tuple[int, int] = 34, legs: int = 10,
                 heading_reward: bool = True, perception: str = "mht",
                 random_goals: bool = True):
        super().__init__()
        if perception not in ("mht", "gnn", "ground-truth"):
            raise ValueError(f"unknown perception {perception!r}; known: mht, gnn, "
                             "ground-truth")
        self.world, self.peds, self.legs = world, peds, int(legs)
        self.perception, self.random_goals = perception, bool(random_goals)
        self.reward_config = protocol_reward_config(heading_reward)
        self.feature_config = FeatureConfig()
        self.observation_space = spaces.Box(-1.0, 1.0, (self.feature_config.flat_size,),
                                            dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.trial_: Any = None
        self.observation_: Any = None

    # --- the trial behind the episodes ---------------------------------------------------
    def _new_trial(self, seed: int) -> None:
        from navkit.eval.protocol import Trial
        from navkit.learning.imitation import TrialSpec

        peds = self.peds
        if not isinstance(peds, int):
            lo, hi = peds
            peds = int(np.random.default_rng([seed, 2]).integers(lo, hi + 1))
        self.trial_ = Trial(self._task(TrialSpec(self.world, peds, self.legs, seed)))
        self.leg_ = -1
        self.failed_ = False
        self.spec_ = self.trial_.spec

    def _task(self, spec: Any) -> Any:
        """The protocol task of a trial (:func:`~navkit.learning.imitation.trial_task`)."""
        from navkit.learning.imitation import trial_task

        return trial_task(spec, random_goals=self.random_goals, perception=self.perception)

    def _start_leg(self) -> np.ndarray:
        self.leg_ += 1
        if self.failed_:
            self.trial_.restart(self.leg_ - 1)
        self._steps = self.trial_.leg_steps(self.leg_, self.failed_)
        self.observation_ = next(self._steps)
        self._goal_distance = float(np.hypot(*self.observation_.goal))
        return self._features()

    def _features(self) -> np.ndarray:
        return drlvo_features(self.observation_, self.feature_config).flat()

    # --- gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None or self.trial_ is None or self.leg_ + 1 >= self.legs:
            self._new_trial(int(self.np_random.integers(2**31 - 1)) if seed is None
                            else int(seed))
        obs = self._start_leg()
        return obs, {"leg": self.leg_, "goal_distance": self._goal_distance}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        from navkit.eval.protocol import Decision

        if self.observation_ is None:
            raise RuntimeError("call reset() before step()")
        v, w = self._command(action)
        try:
            obs = self._steps.send(Decision(Command(v, w)))
        except StopIteration as stop:
            leg = stop.value
            self.failed_ = leg.outcome != "success"
            reward = self._end_reward(leg.outcome)
            info = {"outcome": leg.outcome, "is_success": leg.outcome == "success",
                    "collision_kind": leg.metrics.get("collision_kind"), "v": v, "w": w}
            self.observation_ = None if leg.outcome == "error" else self.observation_
            features = (self._features() if self.observation_ is not None
                        else np.zeros(self.observation_space.shape, np.float32))
            truncated = leg.outcome == "timeout"
            return features, float(reward), not truncated, truncated, info
        terms = self._step_reward(obs)
        self.observation_ = obs
        info = {"outcome": None, "is_success": False, "v": v, "w": w, **terms.as_dict()}
        return self._features(), float(terms.total), False, False, info

    # --- what a variant changes (navkit.learning.a1_env) ------------------------------------
    def _command(self, action: Any) -> tuple[float, float]:
        """The (v [m/s], w [rad/s]) of an action."""
        return action_to_command(action, self.spec_.v_max, self.spec_.w_max)

    def _step_reward(self, obs: Any) -> Any:
        """The reward terms (``total``, ``as_dict()``) of the step that led to ``obs``."""
        terms = step_reward(self._goal_distance, obs, self.reward_config)
        self._goal_distance = float(np.hypot(*obs.goal))
        return terms

    def _end_reward(self, outcome: str) -> float:
        """The reward of a leg's last step, by its protocol outcome."""
        return leg_end_reward(outcome, self.reward_config)

    def close(self) -> None:
        self.observation_ = None
        self.trial_ = None


def make_env(heading_reward: bool = True, **kwargs: Any) -> DRLVOEnv:
    """A :class:`DRLVOEnv` (a picklable factory for vectorised environments)."""
    return DRLVOEnv(heading_reward=heading_reward, **kwargs)


def _register() -> None:
    for env_id, heading in ((ENV_ID, True), (DRL_ENV_ID, False)):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="navkit.learning.env:make_env",
                         kwargs={"heading_reward": heading})


_register()

__all__ = ["DRL_ENV_ID", "DRLVOEnv", "ENV_ID", "action_to_command", "command_to_action",
           "make_env"]
