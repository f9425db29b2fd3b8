"""Who closed the gap at a pedestrian contact: the geometry and its rate in the aggregate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.eval.aggregate import aggregate
from navkit.eval.outcomes import contact_geometry


def test_a_pedestrian_walking_into_a_standing_robot_from_behind_struck_it():
    # robot at the origin facing +y; the pedestrian 0.6 m behind it walks +y at 1.2 m/s
    g = contact_geometry(np.array([0.0, 0.0, math.pi / 2]), 0.0, np.array([0.0, -0.6]),
                         np.array([0.0, 1.2]))
    assert g["collision_bearing_deg"] == pytest.approx(180.0) or \
        g["collision_bearing_deg"] == pytest.approx(-180.0)
    assert g["collision_robot_closing_mps"] == pytest.approx(0.0)
    assert g["collision_ped_closing_mps"] == pytest.approx(1.2)
    assert g["collision_struck"]


def test_a_robot_driving_into_a_standing_pedestrian_was_not_struck():
    # robot facing +x at 0.5 m/s, a pedestrian 0.6 m ahead and a little to its left
    g = contact_geometry(np.array([1.0, 2.0, 0.0]), 0.5, np.array([1.6, 2.1]),
                         np.array([0.0, 0.0]))
    assert 0.0 < g["collision_bearing_deg"] < 15.0
    assert g["collision_robot_closing_mps"] == pytest.approx(0.5 * 0.6 / math.hypot(0.6, 0.1))
    assert g["collision_ped_closing_mps"] == pytest.approx(0.0)
    assert not g["collision_struck"]


def test_the_struck_rate_counts_only_legs_ended_by_a_pedestrian_that_walked_in():
    def leg(outcome, kind=None, struck=None):
        return {"outcome": outcome, "collision_kind": kind, "collision_struck": struck,
                "time_s": 10.0, "path_length_m": 5.0}

    legs = ([leg("success")] * 6 + [leg("collision", "pedestrian", True)] * 2
            + [leg("collision", "pedestrian", False), leg("collision", "static")])
    a = aggregate(legs)
    assert a["collision_rate"] == 0.4 and a["collision_ped_rate"] == 0.3
    assert a["collision_struck_rate"] == 0.2


def test_a_real_leg_ended_by_a_pedestrian_records_who_closed_the_gap():
    from navkit.eval.protocol import run_trial
    from navkit.learning.imitation import TrialSpec, trial_task

    # test-seek drives blind to its sub-goal through 55 pedestrians: a contact comes soon
    legs = run_trial(trial_task(TrialSpec("lobby", 55, 4, 1), planner="test-seek")).legs
    ped = [leg.metrics for leg in legs if leg.metrics.get("collision_kind") == "pedestrian"]
    assert ped, "no leg of this trial ended on a pedestrian: choose another seed"
    for m in ped:
        assert -180.0 <= m["collision_bearing_deg"] <= 180.0
        assert m["collision_struck"] == (m["collision_robot_closing_mps"] <= 0.05)
    others = [leg.metrics for leg in legs if leg.metrics.get("collision_kind") != "pedestrian"]
    assert all("collision_struck" not in m for m in others)


def test_a_head_on_meeting_is_not_a_strike_though_the_pedestrian_closes_faster():
    g = contact_geometry(np.array([0.0, 0.0, 0.0]), 0.4, np.array([0.65, 0.0]),
                         np.array([-1.3, 0.0]))
    assert g["collision_ped_closing_mps"] > g["collision_robot_closing_mps"] > 0.05
    assert not g["collision_struck"]
