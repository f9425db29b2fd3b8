"""Gymnasium environments of the A1 baselines: the DRL-VO environment's legs at 10 Hz.

Registered ids (on import of this module, or through
``gymnasium.make("navkit.learning.a1_env:navkit/A1RD-v0")``, which imports it):

- ``navkit/A1RD-v0``: A1-RD, ``Discrete(6)`` actions (the reference's table,
  :data:`navkit.learning.a1.RD_ACTIONS`);
- ``navkit/A1RC-v0``: A1-RC, ``Box(-1, 1, (2,))`` actions, v = (a0 + 1) / 2 x 0.5 m/s and
  w = 0.5 a1 rad/s.

A thin adapter over the same leg runner as :class:`~navkit.learning.env.DRLVOEnv` (which it
extends; :meth:`navkit.eval.protocol.Trial.leg_steps`): an episode is one protocol leg, with
the protocol's simulation, perception, global path, timeout and outcome, and the same trials,
resets and restarts. What differs: the trial decides at 10 Hz (the protocol's ``control_hz``,
so each step lasts 0.1 s, two simulation steps), the observation is the A1 vector of
:func:`navkit.learning.a1.a1_observation` (106 values in [-1, 1]) and the reward is
:class:`navkit.learning.a1.A1Reward` (per step, and by the leg's outcome at its end). A contact
or the goal terminates, the timeout truncates; ``info`` carries the reward's parts.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from navkit.learning.a1 import (
    A1_KINDS,
    DECISION_HZ,
    RD_ACTIONS,
    A1ObservationConfig,
    A1Reward,
    a1_observation,
    command_of,
)
from navkit.learning.env import DRLVOEnv

RD_ENV_ID = "navkit/A1RD-v0"
RC_ENV_ID = "navkit/A1RC-v0"


def at_decision_rate(task: Any) -> Any:
    """A protocol TrialTask whose planner decides at the A1 rate (10 Hz)."""
    proto = task.config.protocol.model_copy(update={"control_hz": DECISION_HZ})
    return dataclasses.replace(task, config=task.config.model_copy(update={"protocol": proto}))


class A1Env(DRLVOEnv):
    """A1 training environment over protocol legs (see the module docstring); ``kind``
    ``a1-rd`` or ``a1-rc``, the other arguments those of :class:`DRLVOEnv`."""

    def __init__(self, kind: str = "a1-rd", world: str = "lobby",
                 peds: int | tuple[int, int] = 34, legs: int = 10, perception: str = "mht",
                 random_goals: bool = True):
        if kind not in A1_KINDS:
            raise ValueError(f"unknown A1 kind {kind!r}; known: {', '.join(A1_KINDS)}")
        super().__init__(world=world, peds=peds, legs=legs, heading_reward=False,
                         perception=perception, random_goals=random_goals)
        self.kind = kind
        self.a1_config = A1ObservationConfig()
        self.reward_ = A1Reward(observation=self.a1_config)
        self.observation_space = spaces.Box(-1.0, 1.0, (self.a1_config.size,),
                                            dtype=np.float32)
        self.action_space: spaces.Space = (spaces.Discrete(len(RD_ACTIONS)) if kind == "a1-rd"
                                           else spaces.Box(-1.0, 1.0, (2,), dtype=np.float32))

    def _task(self, spec: Any) -> Any:
        return at_decision_rate(super()._task(spec))

    def _features(self) -> np.ndarray:
        return a1_observation(self.observation_, self.a1_config)

    def _start_leg(self) -> np.ndarray:
        features = super()._start_leg()
        self.reward_.start(self.observation_)
        return features

    def _command(self, action: Any) -> tuple[float, float]:
        return self.spec_.clip(*command_of(self.kind, action))

    def _step_reward(self, obs: Any) -> Any:
        return self.reward_.step(obs)

    def _end_reward(self, outcome: str) -> float:
        return self.reward_.end(outcome)


def make_a1_env(kind: str = "a1-rd", **kwargs: Any) -> A1Env:
    """An :class:`A1Env` (a picklable factory for vectorised environments)."""
    return A1Env(kind=kind, **kwargs)


def _register() -> None:
    for env_id, kind in ((RD_ENV_ID, "a1-rd"), (RC_ENV_ID, "a1-rc")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="navkit.learning.a1_env:make_a1_env",
                         kwargs={"kind": kind})


_register()

__all__ = ["A1Env", "RC_ENV_ID", "RD_ENV_ID", "at_decision_rate", "make_a1_env"]
