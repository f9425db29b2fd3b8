"""Lookahead labels (navkit.learning.lookahead) and the trial fork they branch on."""

from __future__ import annotations

import numpy as np
import pytest

from navkit.contract import Command
from navkit.eval.protocol import Decision, Trial, run_trial
from navkit.learning.imitation import TrialSpec, trial_task
from navkit.learning.lookahead import (
    LookaheadConfig,
    LookaheadLabelling,
    branch_score,
)
from navkit.planners.base import Planner


class _Straight(Planner):
    """Full speed straight on, whatever it sees."""

    def act(self, obs):
        return Command(0.5, 0.0)


class _Counting(LookaheadLabelling):
    decisions = 0

    def act(self, obs):
        self.decisions += 1
        return super().act(obs)


def _trial(peds: int = 35, goals: int = 2, seed: int = 3) -> Trial:
    return Trial(trial_task(TrialSpec("lobby", peds, goals, seed)))


def _drive(trial: Trial, decisions: int, v: float = 0.3) -> None:
    steps = trial.leg_steps(0, False)
    next(steps)
    for _ in range(decisions):
        steps.send(Decision(Command(v, 0.0), 0.0))
    steps.close()


def test_a_fork_repeats_the_trials_future_and_leaves_the_trial_alone():
    trial = _trial()
    _drive(trial, 20)
    before = (trial.snap.step, trial.snap.ped_positions.copy(), trial.snap.robot_pose.copy())
    a, b = trial.fork(), trial.fork()
    _drive(a, 40)
    _drive(b, 40)
    np.testing.assert_array_equal(a.snap.ped_positions, b.snap.ped_positions)
    np.testing.assert_array_equal(a.snap.robot_pose, b.snap.robot_pose)
    assert a.snap.step == before[0] + 40
    assert trial.snap.step == before[0]  # the forks moved, the trial did not
    np.testing.assert_array_equal(trial.snap.ped_positions, before[1])
    np.testing.assert_array_equal(trial.snap.robot_pose, before[2])
    assert a.scenario is trial.scenario and a.grid is trial.grid  # shared, never written
    assert a.sim is not trial.sim and a.perception is not trial.perception
    _drive(trial, 40)  # the trial itself takes the same future
    np.testing.assert_array_equal(trial.snap.ped_positions, a.snap.ped_positions)


def test_a_branch_scores_the_metres_gained_towards_the_goal():
    trial = _trial(peds=0)
    cfg = LookaheadConfig(hold_s=0.5, horizon_s=1.0)
    # no pedestrians: standing still gains nothing, driving gains what it drove
    assert branch_score(trial, 0, (0.0, 0.0), _Straight(), LookaheadConfig(
        hold_s=1.0, horizon_s=1.0)) == pytest.approx(0.0, abs=1e-9)
    gained = branch_score(trial, 0, (0.5, 0.0), _Straight(), cfg)
    assert 0.0 < gained <= 0.5 * 1.0 + 1e-6  # at most 0.5 m/s for 1 s


def test_a_lookahead_config_refuses_a_hold_longer_than_its_horizon():
    with pytest.raises(ValueError, match="hold_s"):
        LookaheadConfig(hold_s=2.0, horizon_s=1.0)
    with pytest.raises(ValueError, match="repeat"):
        LookaheadConfig(repeat=0)


@pytest.mark.slow
def test_lookahead_labels_replace_a_teachers_command_that_ends_in_a_contact():
    """A teacher and a learner that drive straight on into a crowd of 35: where a fork says
    the teacher's command ends in a contact and a candidate avoids it, the candidate is the
    label, recorded ``repeat`` times; everywhere else the teacher's label, once."""
    cfg = LookaheadConfig(hold_s=1.0, horizon_s=1.0, repeat=3)
    rec = _Counting(_Straight(), _Straight(), seed=0, cfg=cfg)
    result = run_trial(trial_task(TrialSpec("lobby", 35, 1, 6)), planner=rec,
                       trial_to=rec.attach)
    assert result.error is None and rec.legs_driven_by == ["learner"]
    assert result.legs[0].outcome == "collision"  # straight on, the learner meets someone
    assert rec.branched > 0 and rec.relabelled > 0
    assert rec.teacher_contacts >= rec.relabelled == sum(rec.chosen.values())
    assert len(rec.buffer) == rec.decisions + (cfg.repeat - 1) * rec.relabelled
    actions = rec.buffer.arrays()["action"]
    teacher = np.array([1.0, 0.0], dtype=np.float32)  # 0.5 m/s straight on, normalised
    relabelled = ~np.all(actions == teacher, axis=1)
    # "0.5,0" is the teacher's own command: chosen, it would not be a relabel
    assert "0.5,0" not in rec.chosen
    assert relabelled.sum() == cfg.repeat * rec.relabelled


def test_lookahead_labelling_without_its_trial_says_so(observation):
    from navkit.robot import JACKAL

    rec = LookaheadLabelling(_Straight(), _Straight(), seed=0)
    rec.reset(JACKAL, np.array([5.0, 0.0]), seed=0)
    with pytest.raises(RuntimeError, match="trial_to"):
        rec.act(observation(robot=JACKAL))
