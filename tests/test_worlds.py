"""The built-in worlds: they load, their goals and routes lie in free space, every goal can be
reached from the one before, and the goal spacing matches the DRL-VO paper's worlds."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from navkit.contract import OccupancyGrid
from navkit.scenario import Scenario
from navkit.world.catalog import builtin_world_names, load_world
from navkit.world.static_map import StaticMap

WORLDS = builtin_world_names()

# Mean straight-line distance [m] between consecutive goals in the paper's worlds.
PAPER_MEAN_GOAL_DISTANCE = {
    "lobby": 5.5,
    "autolab": 6.2,
    "cumberland": 5.8,
    "freiburg": 6.2,
    "square": 8.9,
}
EXPECTED = {"lobby", "autolab", "cumberland", "freiburg", "square", "hallway", "open"}


@functools.cache
def world(name: str) -> tuple[Scenario, StaticMap, OccupancyGrid]:
    """The scenario, its static map and its 0.1 m occupancy grid, built once per world."""
    sc = load_world(name)
    smap = StaticMap.from_geometry(sc.world)
    return sc, smap, smap.occupancy_grid(0.1)


def test_expected_worlds_are_shipped():
    assert EXPECTED <= set(WORLDS)


@pytest.mark.parametrize("name", WORLDS)
def test_world_loads(name):
    sc, smap, grid = world(name)
    assert sc.version == 1
    assert sc.name == name
    assert smap.segments.shape[0] > 0
    assert grid.clearance.size > 0


@pytest.mark.parametrize("name", WORLDS)
def test_twenty_five_goals(name):
    sc, _, _ = world(name)
    assert len(sc.goals) == 25


@pytest.mark.parametrize("name", WORLDS)
def test_start_and_goals_are_clear(name):
    sc, smap, _ = world(name)
    need = sc.robot.radius + 0.1
    start = np.array([sc.robot.start[:2]])
    assert smap.clearance(start)[0] >= need, f"start {sc.robot.start[:2]} too close to geometry"
    clear = smap.clearance(np.array(sc.goals, dtype=float))
    bad = [(i, sc.goals[i], round(float(c), 2)) for i, c in enumerate(clear) if c < need]
    assert not bad, f"goals (index, position, clearance) closer than {need} m: {bad}"


@pytest.mark.parametrize("name", WORLDS)
def test_consecutive_goals_are_connected(name):
    sc, _, grid = world(name)
    points = [tuple(sc.robot.start[:2])] + [tuple(g) for g in sc.goals]
    inflation = sc.robot.radius + 0.05
    missing = [(a, b) for a, b in zip(points[:-1], points[1:], strict=True)
               if grid.plan(a, b, inflation) is None]
    assert not missing, f"no grid path for legs: {missing}"


@pytest.mark.parametrize("name", WORLDS)
def test_route_waypoints_are_clear(name):
    sc, smap, _ = world(name)
    radius = sc.crowd.radius
    bad = []
    for group in sc.crowd.groups:
        for r, route in enumerate(group.routes):
            clear = smap.clearance(np.array(route, dtype=float))
            bad += [(group.name, r, route[k]) for k, c in enumerate(clear) if c <= radius]
    assert not bad, f"waypoints within the pedestrian radius {radius} m of geometry: {bad}"


@pytest.mark.parametrize("name", sorted(PAPER_MEAN_GOAL_DISTANCE))
def test_mean_goal_distance_matches_paper(name):
    if name not in WORLDS:
        pytest.skip(f"{name} is not a built-in world")
    sc, _, _ = world(name)
    goals = np.array(sc.goals, dtype=float)
    mean = float(np.mean(np.hypot(*np.diff(goals, axis=0).T)))
    assert mean == pytest.approx(PAPER_MEAN_GOAL_DISTANCE[name], abs=0.3)


@pytest.mark.parametrize("name", WORLDS)
def test_default_crowd(name):
    sc, _, _ = world(name)
    assert sc.crowd.size >= 5
    assert sc.crowd.groups, "a world with a default crowd needs pedestrian groups"
