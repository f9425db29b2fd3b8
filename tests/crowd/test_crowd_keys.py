"""Crowd placement along loops by length, the ``crowd.group_model`` key, and world digests
that ignore keys at their defaults (issue 17)."""

from __future__ import annotations

import numpy as np
import pytest

from navkit.crowd.spawning import spawn_crowd
from navkit.eval.config import scenario_digest
from navkit.scenario_files import ScenarioError, parse_scenario
from navkit.sim.engine import Simulation
from navkit.world.catalog import load_world
from navkit.world.static_world import static_world

STEADY = {"mean": 1.3, "std": 0.0, "min": 0.1, "max": 3.0}


def _room(crowd: dict, size: int = 1) -> dict:
    return {"version": 1, "name": "room",
            "world": {"bounds": [0, 0, 30, 12],
                      "walls": [[[0, 0], [30, 0], [30, 12], [0, 12], [0, 0]]]},
            "robot": {"start": [29, 1, 0]}, "goals": [[29, 11]],
            "sensors": {"lidar": {"beams": 8, "noise_std": 0.0}},
            "crowd": {"size": size, **crowd}}


def test_loop_starts_are_spread_along_the_length_not_per_leg():
    # a triangle loop: legs of 24 m, 4 m and 24.3 m; a leg chosen uniformly would put a third
    # of the starts on the 4 m leg, placement by length puts 4 / 52.3 = 7.6 % there
    loop = [[2.0, 2.0], [26.0, 2.0], [26.0, 6.0]]
    sc = parse_scenario(_room({"groups": [{"routes": [loop], "speed": STEADY}]}))
    static_map = static_world(sc)[0]
    starts = []
    for seed in range(2000):
        layout = spawn_crowd(sc.crowd, 1, static_map, np.array([29.0, 1.0]),
                             np.random.default_rng(seed))
        starts.append(layout.waypoint[0])
    share = np.bincount(starts, minlength=3) / len(starts)
    lengths = np.array([24.0, 4.0, np.hypot(24.0, 4.0)])
    # share[k]: the starts walking to waypoint k, i.e. on the leg that ends there
    on_leg = np.array([share[1], share[2], share[0]])
    assert on_leg == pytest.approx(lengths / lengths.sum(), abs=0.03)
    assert on_leg[1] < 0.15


def test_group_model_key_reaches_the_crowd_and_defaults_to_the_cited_formulas():
    group = {"routes": [[[2, 2], [26, 2], [26, 10]]], "speed": STEADY, "group_size": [2, 2]}
    for key, expected in ((None, "moussaid2010"), ("navkit", "navkit"),
                          ("moussaid2010", "moussaid2010")):
        crowd = {"groups": [group]} | ({"group_model": key} if key else {})
        sim = Simulation(parse_scenario(_room(crowd, size=2)), seed=0)
        sim.reset()
        assert sim.crowd.params.group_model == expected
    with pytest.raises(ScenarioError, match="crowd.group_model"):
        parse_scenario(_room({"group_model": "pedsim", "groups": [group]}))


def test_the_two_group_models_walk_different_crowds():
    paths = {}
    for model in ("navkit", "moussaid2010"):
        sc = load_world("lobby").model_copy(deep=True)
        sc = sc.model_copy(update={"crowd": sc.crowd.model_copy(update={"group_model": model})})
        sim = Simulation(sc, seed=0, peds=20)
        sim.reset()
        paths[model] = np.array([sim.step(0.0, 0.0).ped_positions for _ in range(100)])
    assert not np.allclose(paths["navkit"], paths["moussaid2010"])


def test_digest_ignores_keys_at_their_defaults_and_follows_the_others():
    base = _room({"groups": [{"routes": [[[2, 2], [26, 2], [26, 10]]]}]})
    same = _room({"group_model": "moussaid2010", "robot_force": 1.0,
                  "groups": [{"routes": [[[2, 2], [26, 2], [26, 10]]]}]})
    other = _room({"group_model": "navkit", "groups": [{"routes": [[[2, 2], [26, 2], [26, 10]]]}]})
    d = scenario_digest(parse_scenario(base))
    assert scenario_digest(parse_scenario(same)) == d
    assert scenario_digest(parse_scenario(other)) != d
    moved = dict(base, goals=[[28, 11]])
    assert scenario_digest(parse_scenario(moved)) != d
