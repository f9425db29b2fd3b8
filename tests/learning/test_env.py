"""The gymnasium environment: checker, registration, action mapping, legs as episodes."""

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


def test_reset_is_seeded_and_draws_a_new_goal_sequence(tiny_task):
    env = DRLVOEnv(**tiny_task)
    a, _ = env.reset(seed=3)
    goals3 = env.trial_.goals.copy()
    b, _ = env.reset(seed=3)
    assert np.array_equal(a, b)
    assert np.array_equal(goals3, env.trial_.goals)
    env.reset(seed=4)
    assert not np.array_equal(goals3, env.trial_.goals)
    for g0, g1 in zip(goals3[:-1], goals3[1:], strict=True):
        assert 4.2 <= np.hypot(*(g1 - g0)) <= 7.0


def _drive(env, action, limit=2000):
    for _ in range(limit):
        _, r, term, trunc, info = env.step(np.asarray(action, dtype=np.float32))
        if term or trunc:
            return r, term, trunc, info
    raise AssertionError("the leg did not end")


def test_a_leg_ends_as_the_protocol_decides(tiny_task):
    """Standing still ends the leg at the protocol's timeout (truncated, -20); driving into
    the world ends it with a protocol outcome, terminated."""
    env = DRLVOEnv(**tiny_task)
    env.reset(seed=5)
    r, term, trunc, info = _drive(env, [-1.0, 0.0])
    assert info["outcome"] == "timeout" and trunc and not term and r == -20.0
    env.reset()  # the next leg of the same trial, put down at the failed leg's goal
    assert env.leg_ == 1
    r, term, trunc, info = _drive(env, [1.0, 0.0])
    assert info["outcome"] in ("success", "collision", "timeout")
    assert r == {"success": 20.0, "collision": -20.0, "timeout": -20.0}[info["outcome"]]
    assert term == (info["outcome"] != "timeout")


def test_the_environment_runs_the_evaluation_legs():
    """The environment's leg is the protocol's: a planner driving it through
    ``observation_`` gets the outcome run_trial gives the same planner on the same trial."""
    from navkit.eval.protocol import resolve_planner, run_trial
    from navkit.learning.imitation import TrialSpec, trial_task

    env = DRLVOEnv(peds=6, legs=2)
    env.reset(seed=11)
    planner = resolve_planner("rvo")()
    outcomes = []
    for leg in range(2):
        if leg:
            env.reset()
        planner.reset(env.spec_, env.trial_.goals[env.leg_], seed=None)
        while True:
            cmd = planner.act(env.observation_)
            _, _, term, trunc, info = env.step(
                command_to_action(cmd.v, cmd.w, env.spec_.v_max, env.spec_.w_max))
            if term or trunc:
                outcomes.append(info["outcome"])
                break
    task = trial_task(TrialSpec("lobby", 6, 2, 11))
    ref = run_trial(task, planner=resolve_planner("rvo")())
    assert outcomes == [leg.outcome for leg in ref.legs]


def test_make_by_module_path(tiny_task):
    env = gym.make("navkit.learning.env:navkit/DRLVO-v0", **tiny_task)
    assert env.reset(seed=0)[0].shape == (19202,)
