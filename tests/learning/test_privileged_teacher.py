"""The teacher with privileged pedestrians: ``run_trial(..., truth_to=...)`` hands a training
teacher the ground-truth Observation of each decision, while the learner's features come from
the MHT Observation the planner is given."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.planners.base import Command, Planner


class _Spy(Planner):
    """Drives straight on and keeps, per decision, the tracks it was shown."""

    def __init__(self):
        super().__init__()
        self.seen: list = []

    def act(self, obs):
        self.seen.append(obs)
        return Command(0.3, 0.0)


def _task(peds: int = 12, goals: int = 1):
    from navkit.learning.imitation import TrialSpec, trial_task

    return trial_task(TrialSpec("lobby", peds, goals, 10_000_001))


def test_truth_observation_holds_the_true_pedestrians_in_the_robot_frame():
    from navkit.eval.protocol import Trial

    trial = Trial(_task())
    steps = trial.leg_steps(0, False)
    obs = next(steps)
    truth = trial.truth_observation(obs)
    snap = trial.snap
    assert len(truth.tracks) == len(snap.ped_positions) > 0
    # robot-frame positions back in the world frame (odometry = truth at the start)
    x, y, th = snap.robot_pose
    c, s = math.cos(th), math.sin(th)
    p = truth.tracks.positions
    world = np.stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]], axis=1)
    order = np.argsort(truth.tracks.ids)
    assert np.allclose(world[order], snap.ped_positions[np.argsort(snap.ped_ids)], atol=1e-9)
    # everything but the tracks is the planner's own Observation
    assert truth.scan is obs.scan and np.array_equal(truth.subgoal, obs.subgoal)
    assert truth.step == obs.step


def test_a_privileged_labeller_gives_the_teacher_the_truth_and_the_learner_mht():
    from navkit.eval.protocol import run_trial
    from navkit.learning.features import drlvo_features
    from navkit.learning.imitation import LabellingPlanner

    spy_teacher, spy_learner = _Spy(), _Spy()
    rec = LabellingPlanner(spy_teacher, spy_learner, beta=0.0, seed=0,
                           teacher_view="ground-truth")
    result = run_trial(_task(), planner=rec, truth_to=rec.labels.truth_to, stop_after_leg=0)
    assert result.legs and len(spy_teacher.seen) == len(spy_learner.seen) == len(rec.buffer)
    counts = [(len(t.tracks), len(m.tracks))
              for t, m in zip(spy_teacher.seen, spy_learner.seen, strict=True)]
    assert all(t == 12 for t, _ in counts)  # the teacher sees every pedestrian
    assert any(m < t for t, m in counts)  # the tracker misses some at times
    # the recorded features are the learner's, of the MHT Observation: the pedestrian cells
    # of each sample are those of the learner's tracks
    arrays = rec.buffer.arrays()
    for k in (0, len(spy_learner.seen) // 2, len(spy_learner.seen) - 1):
        peds = drlvo_features(spy_learner.seen[k]).peds
        cells = int(np.count_nonzero((peds[0] != 0) | (peds[1] != 0)))
        assert arrays["ped_offsets"][k + 1] - arrays["ped_offsets"][k] == cells


def test_a_privileged_labeller_without_the_truth_is_an_error_not_a_silent_mht_label(
        observation):
    from navkit.learning.imitation import LabellingPlanner
    from navkit.robot import TURTLEBOT2

    rec = LabellingPlanner(_Spy(), None, beta=1.0, seed=0, teacher_view="ground-truth")
    rec.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    with pytest.raises(RuntimeError, match="truth_to"):
        rec.act(observation())


def test_an_unknown_teacher_view_names_the_choices():
    from navkit.learning.imitation import check_teacher_view

    assert check_teacher_view("ground-truth") and check_teacher_view("tracked-truth")
    assert check_teacher_view("sensed-truth")
    assert not check_teacher_view("mht")
    with pytest.raises(ValueError, match="mht, ground-truth, tracked-truth, sensed-truth"):
        check_teacher_view("gt")


def test_dagger_refuses_demonstrations_of_another_teacher_view(tmp_path):
    from navkit.learning.pipeline import ImitationConfig, stage_dagger

    (tmp_path / "demos").mkdir()
    (tmp_path / "demos" / "summary.json").write_text('{"stage": "demos", "teacher_view": "mht"}')
    with pytest.raises(ValueError, match="--teacher-view mht"):
        stage_dagger(tmp_path, ImitationConfig(teacher_view="ground-truth"))


def test_tracked_truth_keeps_the_tracked_pedestrians_with_their_true_states():
    from navkit.contract import Tracks
    from navkit.learning.imitation import tracked_truth

    def tracks(ids, pos, vel):
        n = len(ids)
        return Tracks(np.array(ids), np.array(pos, float).reshape(n, 2),
                      np.array(vel, float).reshape(n, 2), np.tile(np.eye(4), (n, 1, 1)),
                      np.arange(n, dtype=float))

    mht = tracks([7, 8, 9], [(1.0, 0.0), (5.2, 1.0), (9.0, 9.0)],
                 [(0.5, 0.0), (0.0, 0.0), (1.0, 1.0)])  # 9: a false track
    truth = tracks([1, 2, 3], [(5.0, 1.1), (1.3, 0.1), (3.0, -2.0)],
                   [(0.0, -1.0), (0.9, 0.0), (1.0, 0.0)])  # 3: missed by the tracker
    out = tracked_truth(mht, truth, gate=1.0)
    assert out.ids.tolist() == [7, 8]  # the track ids, the false track dropped
    assert np.allclose(out.positions, [(1.3, 0.1), (5.0, 1.1)])
    assert np.allclose(out.velocities, [(0.9, 0.0), (0.0, -1.0)])
    assert np.allclose(out.ages, [0.0, 1.0])
    assert len(tracked_truth(mht, tracks([], [], []), gate=1.0)) == 0


def _seen_pairs(view: str) -> list:
    """(teacher's, learner's) Observation of every decision of one leg that the learner
    drives while a teacher reading ``view`` labels."""
    from navkit.eval.protocol import run_trial
    from navkit.learning.imitation import LabellingPlanner

    spy_teacher, spy_learner = _Spy(), _Spy()
    rec = LabellingPlanner(spy_teacher, spy_learner, beta=0.0, seed=0, teacher_view=view)
    run_trial(_task(), planner=rec, truth_to=rec.labels.truth_to, stop_after_leg=0)
    return list(zip(spy_teacher.seen, spy_learner.seen, strict=True))


def test_a_tracked_truth_teacher_never_sees_more_pedestrians_than_the_learner():
    pairs = _seen_pairs("tracked-truth")
    assert pairs and all(len(t.tracks) <= len(m.tracks) for t, m in pairs)
    assert all(set(t.tracks.ids.tolist()) <= set(m.tracks.ids.tolist()) for t, m in pairs)
    assert any(len(t.tracks) and not np.allclose(t.tracks.positions,
                                                 m.tracks.positions[np.isin(m.tracks.ids,
                                                                            t.tracks.ids)])
               for t, m in pairs)  # the states are the truth's, not the tracker's


def test_sensed_truth_adds_the_untracked_pedestrians_the_scan_shows(observation):
    import dataclasses

    from navkit.contract import LaserScan, Tracks
    from navkit.learning.imitation import sensed_truth

    def tracks(ids, pos):
        n = len(ids)
        return Tracks(np.array(ids), np.array(pos, float).reshape(n, 2),
                      np.full((n, 2), 0.5), np.tile(np.eye(4), (n, 1, 1)), np.zeros(n))

    # the scan: beams over the full circle, one return 0.3 m from pedestrian 2 (at 90 deg,
    # 2 m away), nothing else
    ranges = np.full(360, np.inf)
    ranges[270] = 1.7  # angle_min -pi + 270 deg = +90 deg
    scan = LaserScan(ranges, -np.pi, np.deg2rad(1.0), 0.1, 20.0)
    truth = tracks([1, 2, 3], [(3.0, 0.0), (0.0, 2.0), (-3.0, 0.0)])
    obs = dataclasses.replace(observation(), scan=scan, tracks=tracks([9], [(3.2, 0.1)]))
    out = sensed_truth(obs, truth)
    assert out.ids.tolist() == [1, 2]  # 1 tracked, 2 on the scan, 3 neither
    assert np.allclose(out.positions, [(3.0, 0.0), (0.0, 2.0)])
    far = dataclasses.replace(obs, scan=dataclasses.replace(scan, ranges=np.where(
        np.isfinite(ranges), 1.2, np.inf)))  # the return 0.8 m from pedestrian 2
    assert sensed_truth(far, truth).ids.tolist() == [1]


def test_a_sensed_truth_teacher_sees_pedestrians_the_tracker_misses():
    pairs = _seen_pairs("sensed-truth")
    assert pairs
    assert any(len(t.tracks) > len(m.tracks) for t, m in pairs)  # the scan adds pedestrians
