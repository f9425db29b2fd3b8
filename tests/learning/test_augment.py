"""Synthetic crossing pedestrians for imitation (navkit.learning.augment)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.contract import Tracks
from navkit.learning.augment import (
    PED_RADIUS,
    CrossingConfig,
    crossing_pedestrian,
    with_pedestrian,
)
from navkit.robot import TURTLEBOT2


def _standing(observation, **kw):
    import dataclasses

    obs = observation(**kw)
    history = tuple(obs.scan.ranges.copy() for _ in range(10))
    return dataclasses.replace(obs, scan_history=history, twist=np.zeros(2))


def test_the_pedestrian_is_a_track_and_a_disc_in_every_scan(observation):
    obs = _standing(observation)
    p, v = np.array([2.0, 0.5]), np.array([0.0, -1.0])
    seen = with_pedestrian(obs, p, v)
    assert len(seen.tracks) == len(obs.tracks) + 1
    np.testing.assert_allclose(seen.tracks.positions[-1], p)
    np.testing.assert_allclose(seen.tracks.velocities[-1], v)
    angles = obs.scan.angles
    for age, ranges in enumerate(reversed(seen.scan_history)):
        where = p - v * age * obs.dt  # the robot stands: only the pedestrian moved
        k = int(np.argmin(np.abs(angles - math.atan2(where[1], where[0]))))
        assert ranges[k] == pytest.approx(np.hypot(*where) - PED_RADIUS, abs=0.02)
        assert np.all(ranges <= obs.scan_history[-1 - age] + 1e-12)  # returns only nearer
    np.testing.assert_array_equal(seen.scan.ranges, seen.scan_history[-1])
    behind = np.abs(angles - math.pi / 2) < 0.3  # a beam to the left, far from it
    np.testing.assert_array_equal(seen.scan.ranges[behind], obs.scan.ranges[behind])


def test_a_driving_robot_saw_the_pedestrian_from_where_it_was(observation):
    import dataclasses

    obs = dataclasses.replace(_standing(observation), twist=np.array([0.5, 0.0]))
    p = np.array([2.0, 0.0])
    seen = with_pedestrian(obs, p, np.zeros(2))
    k = int(np.argmin(np.abs(obs.scan.angles)))
    # nine steps ago the robot was 9 dt x 0.5 m/s further back
    assert seen.scan_history[0][k] == pytest.approx(2.0 + 9 * obs.dt * 0.5 - PED_RADIUS,
                                                    abs=0.02)


@pytest.mark.parametrize("v", [0.0, 0.5])
def test_crossing_pedestrians_start_in_view_and_meet_the_robots_path(observation, v):
    import dataclasses

    obs = dataclasses.replace(_standing(observation), twist=np.array([v, 0.0]))
    cfg = CrossingConfig()
    rng = np.random.default_rng(4)
    drawn = [crossing_pedestrian(obs, rng, cfg) for _ in range(200)]
    placed = [d for d in drawn if d is not None]
    assert len(placed) > 150
    t = np.linspace(0.0, cfg.meet_s[1], 301)
    for start, vel in placed:
        r = float(np.hypot(*start))
        assert cfg.min_range <= r <= cfg.max_range
        assert abs(math.atan2(start[1], start[0])) <= math.radians(cfg.bearing_deg) + 1e-9
        assert cfg.speed[0] <= np.hypot(*vel) <= cfg.speed[1]
    gaps = [np.min(np.hypot(start[0] + vel[0] * t - v * t, start[1] + vel[1] * t))
            for start, vel in placed]
    assert np.quantile(gaps, 0.9) < 3 * cfg.offset_sd  # on a collision course


def test_no_pedestrian_behind_a_wall(observation):
    import dataclasses

    obs = _standing(observation)
    walled = np.full_like(obs.scan.ranges, 0.8)  # a wall all around at 0.8 m
    obs = dataclasses.replace(obs, scan=dataclasses.replace(obs.scan, ranges=walled),
                              scan_history=(walled,) * 10)
    rng = np.random.default_rng(0)
    assert all(crossing_pedestrian(obs, rng) is None for _ in range(20))


@pytest.mark.slow
def test_labelled_trial_records_crossings_beside_its_decisions():
    pytest.importorskip("torch")
    from navkit.eval.protocol import resolve_planner, run_trial
    from navkit.learning.imitation import LabellingPlanner, TrialSpec, trial_task

    spec = TrialSpec("lobby", 15, 2, 10_000_123)
    counts = {}
    for crossings in (0.0, 1.0):
        rec = LabellingPlanner(resolve_planner("rvo")(), None, 1.0, seed=spec.seed,
                               crossings=crossings)
        result = run_trial(trial_task(spec), planner=rec)
        counts[crossings] = (len(rec.buffer), [leg.outcome for leg in result.legs])
    plain, outcomes = counts[0.0]
    crossed, outcomes_crossed = counts[1.0]
    assert outcomes == outcomes_crossed  # the robot drove on the recorded Observations
    assert 1.5 * plain < crossed <= 2 * plain


def test_a_privileged_teacher_sees_the_crossing_in_its_ground_truth(observation):
    """With a ground-truth teacher the synthetic pedestrian is added to the true pedestrians
    too, and the decision's own ground truth is restored afterwards."""
    import dataclasses

    from navkit.learning.imitation import LabellingPlanner
    from navkit.planners.base import Command, Planner

    class CountingTeacher(Planner):
        def __init__(self):
            super().__init__()
            self.seen = []

        def act(self, obs):
            self.seen.append(len(obs.tracks))
            return Command(0.2, 0.0)

    obs = _standing(observation)
    truth = dataclasses.replace(obs, tracks=Tracks(np.array([7]), np.array([[4.0, -3.0]]),
                                                   np.zeros((1, 2)), np.zeros((1, 4, 4)),
                                                   np.ones(1)))
    teacher = CountingTeacher()
    rec = LabellingPlanner(teacher, None, 1.0, seed=1, teacher_view="ground-truth",
                           crossings=1.0)
    rec.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    rec.labels.see_truth(truth)
    rec.act(obs)
    assert teacher.seen == [1, 2]  # the true pedestrian, then it and the crossing one
    assert rec.labels.truth_obs_ is truth
    assert len(rec.buffer) == 2
