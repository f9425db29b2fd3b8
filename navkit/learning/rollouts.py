"""The rollouts of PPO (:mod:`navkit.learning.ppo`): the planners that sample the policy
and record what it did, and the worker that runs one protocol trial with them.

Rollouts are protocol trials (:func:`navkit.eval.protocol.run_trial` in the training worlds
with random goal sequences, :mod:`navkit.learning.imitation`): each leg is an episode, ending
on contact (r = -20), at the goal (+20) or at the protocol's timeout (-20); the robot sees
what it sees in the evaluation (MHT at 10 Hz). Decisions at every simulation step (20 Hz;
the A1 baselines at 10 Hz, the trials' ``control_hz``). Each decision records the policy's
input, its sampled action and log-probability, the commanded speed and the teacher's label
(the teacher labels while the learner drives, as in DAgger); each transition its reward.
Workers (``workers`` processes of :func:`~navkit.learning.ppo.train_ppo`, started with
``spawn``) run one trial each with the current policy and a seed of their own
(:func:`run_rollout_trial`, a module-level function so that a spawned worker imports it by
name) and write its transitions to a file; the update runs in the main process.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from navkit.learning.a1 import (
    A1_KINDS,
    A1ObservationConfig,
    A1Reward,
    a1_observation,
    action_of,
    command_of,
)
from navkit.learning.a1_env import at_decision_rate
from navkit.learning.demos import DemoBuffer, DemoSet
from navkit.learning.env import action_to_command, command_to_action
from navkit.learning.features import FeatureConfig, drlvo_features
from navkit.learning.imitation import TEACHER, TeacherLabels, trial_task
from navkit.learning.rewards import (
    RewardConfig,
    leg_end_reward,
    protocol_reward_config,
    step_reward,
)
from navkit.planners import Command, Planner


class RolloutPlanner(Planner):
    """Samples the policy's Gaussian, records each decision (features, action, log-prob,
    the teacher's label) and the reward of the transition it ends. Not registered.

    ``noise_tau_s`` > 0 draws the exploration noise from an AR(1) (discretised
    Ornstein-Uhlenbeck) process with that correlation time [s] instead of afresh at every
    decision: z_t = rho z_(t-1) + sqrt(1 - rho^2) xi_t, rho = exp(-dt / tau), xi_t ~ N(0, I),
    restarted at each leg. Its marginal is N(0, I), so each action is still distributed as
    the policy's Gaussian and the recorded log-probability is that Gaussian's; what changes is
    that a perturbation lasts long enough (tau against the 0.05 s decision period) for the
    robot's dynamics to carry it into the outcome (temporally correlated exploration as in
    Raffin, Kober & Stulp, "Smooth Exploration for Robotic Reinforcement Learning", CoRL 2021,
    and Eberhard et al., "Pink Noise Is All You Need", ICLR 2023)."""

    def __init__(self, model: Any, log_std: np.ndarray, teacher: TeacherLabels, seed: int,
                 reward: RewardConfig, noise_tau_s: float = 0.0):
        from navkit.learning.networks import decision_function

        super().__init__()
        self.log_std, self.view = np.asarray(log_std), teacher
        self.decide = decision_function(model)
        self.rng = np.random.default_rng(seed)
        self.noise_tau_s = float(noise_tau_s)
        self.noise_: np.ndarray | None = None
        self.reward = reward
        self.features = FeatureConfig()
        self.buffer = DemoBuffer()
        self.actions: list[np.ndarray] = []
        self.logp: list[float] = []
        self.rewards: list[float] = []
        self.dones: list[bool] = []
        self.speeds: list[float] = []
        self.episodes = -1

    def reset(self, robot: Any, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        self.view.teacher.reset(robot, goal, seed=seed)
        self.episodes += 1
        self.buffer.current_episode = self.episodes
        self.prev_dist_: float | None = None
        self.noise_ = None  # the AR(1) process restarts at each leg

    def act(self, obs: Any) -> Command:
        import torch

        if self.prev_dist_ is not None:
            self.rewards.append(step_reward(self.prev_dist_, obs, self.reward).total)
            self.dones.append(False)
        self.prev_dist_ = float(np.hypot(*obs.goal))
        label = self.view.label(obs)
        f = drlvo_features(obs, self.features)
        with torch.no_grad():
            mean = self.decide(f)[0].numpy()
        std = np.exp(self.log_std)
        a = mean + std * self._noise(obs.dt)
        logp = float(np.sum(-0.5 * ((a - mean) / std) ** 2 - self.log_std
                            - 0.5 * math.log(2 * math.pi)))
        self.buffer.add(f, command_to_action(label.v, label.w, 0.5, 2.0))
        self.actions.append(a.astype(np.float32))
        self.logp.append(logp)
        v, w = action_to_command(a, 0.5, 2.0)
        self.speeds.append(v)
        return Command(v, w)

    def _noise(self, dt: float) -> np.ndarray:
        """The standard normal noise of this decision (white, or the AR(1) process)."""
        if self.noise_tau_s <= 0.0:
            return self.rng.standard_normal(2)
        if self.noise_ is None:  # a leg's first decision: a draw from the marginal
            self.noise_ = self.rng.standard_normal(2)
            return self.noise_
        rho = math.exp(-dt / self.noise_tau_s)
        self.noise_ = rho * self.noise_ + math.sqrt(1.0 - rho * rho) * self.rng.standard_normal(2)
        return self.noise_

    def end_leg(self, leg: Any) -> None:
        """The leg's last transition: +20 at the goal, -20 on contact or at the timeout."""
        if self.prev_dist_ is None:
            return
        self.rewards.append(leg_end_reward(leg.outcome, self.reward))
        self.dones.append(True)
        self.prev_dist_ = None


class A1RolloutPlanner(Planner):
    """Samples an A1 policy (the categorical of ``a1-rd``, the Gaussian of ``a1-rc``) and
    records each decision's observation, action, log-probability, commanded speed, the
    teacher's command as the nearest A1 action (:func:`~navkit.learning.a1.action_of`) and
    the A1 reward of the transition it ends. Not registered."""

    def __init__(self, model: Any, kind: str, teacher: TeacherLabels, seed: int):
        super().__init__()
        self.model, self.kind, self.view = model, kind, teacher
        self.labels: list[Any] = []
        self.rng = np.random.default_rng(seed)
        self.observation = A1ObservationConfig()
        self.reward = A1Reward(observation=self.observation)
        self.log_std = (None if model.discrete
                        else model.log_std.detach().numpy().astype(float).copy())
        self.obs: list[np.ndarray] = []
        self.actions: list[Any] = []
        self.logp: list[float] = []
        self.rewards: list[float] = []
        self.dones: list[bool] = []
        self.speeds: list[float] = []

    def reset(self, robot: Any, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        self.view.teacher.reset(robot, goal, seed=seed)

    def act(self, obs: Any) -> Command:
        import torch

        label = self.view.label(obs)
        self.labels.append(action_of(self.kind, label.v, label.w, obs.robot.v_max,
                                     obs.robot.w_max))
        if self.reward.started:
            self.rewards.append(self.reward.step(obs).total)
            self.dones.append(False)
        else:
            self.reward.start(obs)
        x = a1_observation(obs, self.observation)
        with torch.no_grad():
            out = self.model(torch.from_numpy(x[None]))[0].numpy().astype(float)
        if self.log_std is None:
            z = out - out.max()
            logp_all = z - math.log(float(np.exp(z).sum()))
            prob = np.exp(logp_all)
            a: Any = int(self.rng.choice(len(out), p=prob / prob.sum()))
            logp = float(logp_all[a])
        else:
            std = np.exp(self.log_std)
            a = (out + std * self.rng.standard_normal(2)).astype(np.float32)
            logp = float(np.sum(-0.5 * ((a - out) / std) ** 2 - self.log_std
                                - 0.5 * math.log(2 * math.pi)))
        v, w = command_of(self.kind, a)
        v, w = obs.robot.clip(v, w)
        self.obs.append(x)
        self.actions.append(a)
        self.logp.append(logp)
        self.speeds.append(v)
        return Command(v, w)

    def end_leg(self, leg: Any) -> None:
        """The leg's last transition: the A1 reward of its protocol outcome."""
        if self.reward.started:
            self.rewards.append(self.reward.end(leg.outcome))
            self.dones.append(True)


def _transitions(rec: Any, n: int) -> dict[str, np.ndarray]:
    """The recorded rewards, episode ends and speeds of ``n`` decisions (a trial that failed
    mid-leg has its open episode closed)."""
    if len(rec.rewards) < n:
        rec.rewards.append(0.0)
        rec.dones.append(True)
    return {"logp": np.asarray(rec.logp, np.float32),
            "reward": np.asarray(rec.rewards[:n], np.float32),
            "done": np.asarray(rec.dones[:n], bool), "v": np.asarray(rec.speeds, np.float32)}


def run_rollout_trial(job: tuple[str, Any, str, str, float, str]) -> dict[str, Any]:
    """Worker: one protocol trial with the policy in ``weights`` -> transitions file; ``job``
    is (weights, trial spec, kind, output file, exploration-noise correlation time [s], what
    the teacher reads (:data:`~navkit.learning.imitation.TEACHER_VIEWS`))."""
    import torch

    from navkit.eval.protocol import TrialResult, resolve_planner, run_trial
    from navkit.learning.weight_files import load_policy

    weights, spec, kind, out, noise_tau_s, teacher_view = job
    teacher = TeacherLabels(resolve_planner(TEACHER)(), teacher_view)
    torch.set_num_threads(1)
    model, _, _ = load_policy(weights, check_manifest=False)
    try:
        task = trial_task(spec)
    except ValueError as exc:  # a generated floor that cannot be built: an empty trial
        task, built = None, f"world {spec.world!r} cannot be built: {exc}"

    def run(rec: Any, task: Any) -> Any:
        if task is None:
            return TrialResult(0, [], 0.0, built)
        return run_trial(task, planner=rec, on_leg=rec.end_leg, truth_to=teacher.truth_to)

    rec: Any
    if kind in A1_KINDS:
        rec = A1RolloutPlanner(model, kind, teacher, spec.seed)
        result = run(rec, at_decision_rate(task) if task is not None else None)
        n = len(rec.actions)
        as_actions = ((lambda a: np.asarray(a, np.int64)) if model.discrete
                      else (lambda a: np.asarray(a, np.float32).reshape(-1, 2)))
        arrays = {"obs": np.asarray(rec.obs, np.float32).reshape(n, rec.observation.size),
                  "taken": as_actions(rec.actions), "label": as_actions(rec.labels)}
    else:
        log_std = model.log_std.detach().numpy().copy()
        reward = protocol_reward_config(kind == "drlvo")
        rec = RolloutPlanner(model, log_std, teacher, spec.seed, reward, noise_tau_s)
        result = run(rec, task)
        n = len(rec.actions)
        arrays = rec.buffer.arrays() | {
            "taken": np.asarray(rec.actions, np.float32).reshape(-1, 2)}
    arrays |= _transitions(rec, n)
    np.savez(out, **arrays)
    legs = [leg.outcome for leg in result.legs]
    return {"file": out, "steps": n, "legs": legs, "seed": spec.seed,
            "return": float(np.sum(arrays["reward"])), "error": result.error}


def rollout_batches(kind: str, parts: list[dict[str, np.ndarray]], points: int | None = None
                    ) -> tuple[Callable[[np.ndarray], Any], np.ndarray]:
    """(the network inputs of sample indices, as tensors; the teacher's labels) of the rollout
    files' arrays: A1 observations as recorded; for DRL-VO
    :meth:`~navkit.learning.demos.DemoSet.network_input` (``points``: the set encoder's K)."""
    import torch

    if kind in A1_KINDS:
        obs = np.concatenate([p["obs"] for p in parts])
        return (lambda idx: torch.from_numpy(obs[idx])), \
            np.concatenate([p["label"] for p in parts])
    ds = DemoSet.merge(parts)
    return (lambda idx: ds.network_input(idx, points)), ds.action


__all__ = ["A1RolloutPlanner", "RolloutPlanner", "rollout_batches", "run_rollout_trial"]
