"""The gymnasium environment: checker, registration, action mapping, episode ends."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from navkit.learning.env import (  # noqa: E402
    DRL_ENV_ID,
    ENV_ID,
    DRLVOEnv,
    action_to_command,
    command_to_action,
)


def test_env_checker_passes(tiny_task):
    env = DRLVOEnv(**tiny_task)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (19202,)
    assert env.action_space.shape == (2,)


def test_registered_ids(tiny_task):
    full = gym.make(ENV_ID, **tiny_task)
    drl = gym.make(DRL_ENV_ID, **tiny_task)
    assert full.unwrapped.reward_config.use_heading is True
    assert drl.unwrapped.reward_config.use_heading is False
    obs, _ = full.reset(seed=1)
    assert obs.shape == (19202,)
    drl.reset(seed=1)
    _, _, _, _, info = drl.step(np.zeros(2, dtype=np.float32))
    assert info["r_d"] == 0.0
    full.close()
    drl.close()


def test_action_mapping_round_trip():
    assert action_to_command(np.array([-1.0, 0.0]), 0.5, 2.0) == (0.0, 0.0)
    assert action_to_command(np.array([1.0, -1.0]), 0.5, 2.0) == (0.5, -2.0)
    assert action_to_command(np.array([0.0, 0.5]), 0.5, 2.0) == (0.25, 1.0)
    assert action_to_command(np.array([3.0, np.nan]), 0.5, 2.0) == (0.5, 0.0)  # clipped
    for v, w in [(0.1, 0.3), (0.5, -2.0), (0.0, 1.7)]:
        assert action_to_command(command_to_action(v, w, 0.5, 2.0), 0.5, 2.0) == \
            pytest.approx((v, w), abs=1e-6)


def test_reset_is_seeded_and_task_sane(tiny_task):
    env = DRLVOEnv(**tiny_task)
    a, info = env.reset(seed=3)
    b, info2 = env.reset(seed=3)
    assert np.array_equal(a, b)
    assert np.array_equal(info["goal"], info2["goal"])
    d = np.hypot(*(info["goal"] - info["start"][:2]))
    assert 4.2 <= d <= 7.0
    c, _ = env.reset(seed=4)
    assert not np.array_equal(a, c)
    # the observation is the one a planner would get
    assert env.observation_ is not None and len(env.observation_.scan_history) == 10


def test_timeout_truncates_with_the_penalty(tiny_task):
    env = DRLVOEnv(**{**tiny_task, "max_steps": 3, "peds": 0})
    env.reset(seed=0)
    for _ in range(3):
        _, r, term, trunc, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
    assert trunc and not term and info["timeout"]
    assert info["r_g"] == -20.0


def test_collision_terminates(tiny_task):
    env = DRLVOEnv(**{**tiny_task, "max_steps": 400, "peds": 0})
    env.reset(seed=0)
    # drive straight at full speed: in the lobby a wall comes before 400 steps (20 m)
    for _ in range(400):
        _, r, term, trunc, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if term or trunc:
            break
    assert info["collision"] or info["is_success"]
    if info["collision"]:
        assert term and info["r_c"] == -20.0


def test_privileged_observation_sees_every_pedestrian(tiny_task):
    env = DRLVOEnv(**{**tiny_task, "peds": 12})
    env.reset(seed=2)
    assert len(env.privileged_observation().tracks) == 12
    assert len(env.observation_.tracks) <= 12  # the camera's 90 deg view


def test_tracker_perception(tiny_task):
    env = DRLVOEnv(**{**tiny_task, "perception": "gnn"})
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert obs.shape == (19202,)


@pytest.mark.slow
def test_subproc_vec_env(tiny_task):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from navkit.learning.env import make_env

    venv = SubprocVecEnv([lambda: make_env(**tiny_task) for _ in range(2)])
    try:
        venv.seed(0)
        obs = venv.reset()
        assert obs.shape == (2, 19202)
        obs, r, done, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
        assert obs.shape == (2, 19202) and r.shape == (2,)
    finally:
        venv.close()


def test_make_by_module_path(tiny_task):
    env = gym.make("navkit.learning.env:navkit/DRLVO-v0", **tiny_task)
    assert env.unwrapped.task.peds == tiny_task["peds"]
    env.close()


def test_dagger_episode_executes_the_planner_and_records_the_labeller(tiny_task):
    from navkit.learning.demos import run_episode
    from navkit.learning.env import command_to_action
    from navkit.planners.base import Command, Planner

    class Constant(Planner):
        twist = (0.0, 0.0)

        def act(self, obs):
            return Command(*self.twist)

    class Slow(Constant):
        twist = (0.1, 0.0)

    class Turning(Constant):
        twist = (0.3, 0.5)

    env = DRLVOEnv(**tiny_task)
    labels = []
    res = run_episode(env, Slow(), 5, labeller=Turning(),
                      record=lambda f, a: labels.append(a))
    assert labels and all(np.allclose(a, command_to_action(0.3, 0.5, 0.5, 2.0)) for a in labels)
    assert res.mean_speed_mps <= 0.1 + 1e-6 and res.mean_abs_w < 1e-6  # the planner drove
    mixed = run_episode(env, Slow(), 5, labeller=Turning(), labeller_share=1.0)
    assert mixed.mean_abs_w > 0.1  # with share 1 the labeller's actions are executed
