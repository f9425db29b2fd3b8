"""The BARN-style generator: deterministic per seed, always a free path, a fixed set."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest

from navkit.contract import JACKAL, OccupancyGrid
from navkit.world import barn, barn_lattice
from navkit.world.static_map import StaticMap

# Fingerprints of the generator's output. A change here means the worlds changed: bump
# barn.GENERATOR_VERSION and rebuild the attempt table (python -m navkit.world.barn).
FINGERPRINTS = {0: "5349787b02fc5f44", 7: "883890713413b0a3", 11: "c8a8a14911b4c9de",
                123: "c8086d9e67d768a1", 300: "a59b64cf93e7d0b2", 349: "d1fac0d47632e4d2"}
SAMPLE = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 305, 318, 331, 344, 345, 346, 347]


def fingerprint(field: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(field).tobytes()).hexdigest()[:16]


def engine_grid(world: barn.BarnWorld) -> OccupancyGrid:
    """The simulator's own 0.1 m occupancy grid of the world's scenario."""
    return StaticMap.from_geometry(world.scenario.world).occupancy_grid(0.1)


@pytest.mark.parametrize("index", sorted(FINGERPRINTS))
def test_worlds_are_pinned(index):
    assert barn.GENERATOR_VERSION == 1
    assert fingerprint(barn.generate_world(index).field) == FINGERPRINTS[index]


def test_generation_is_deterministic_and_worlds_differ():
    a = barn._generate.__wrapped__(7)  # bypass the cache: generate again from scratch
    b = barn.generate_world(7)
    assert np.array_equal(a.field, b.field) and np.array_equal(a.path, b.path)
    assert a.scenario == b.scenario and a.metrics == b.metrics
    fields = {fingerprint(barn.generate_world(n).field) for n in SAMPLE}
    assert len(fields) == len(SAMPLE)


def test_cellular_automaton_is_deterministic_per_seed():
    f1 = barn_lattice.cellular_automaton(np.random.default_rng(5), 0.25, 3)
    f2 = barn_lattice.cellular_automaton(np.random.default_rng(5), 0.25, 3)
    f3 = barn_lattice.cellular_automaton(np.random.default_rng(6), 0.25, 3)
    assert np.array_equal(f1, f2) and not np.array_equal(f1, f3)
    assert f1.shape == (30, 30) and f1[:, 0].all() and f1[:, -1].all()


def _walled(n: int = 5) -> np.ndarray:
    g = np.zeros((n, n), dtype=bool)
    g[:, 0] = g[:, -1] = True
    return g


def test_smoothing_rule():
    g = _walled()
    g[1, 1] = g[1, 2] = g[1, 3] = g[2, 1] = g[2, 3] = True
    assert barn_lattice.smoothing_step(g)[2, 2]  # 5 filled neighbours: fills
    g = _walled(7)
    g[1, 1] = g[1, 2] = g[2, 1] = g[3, 1] = True
    g[5, 4] = True
    out = barn_lattice.smoothing_step(g)
    assert not out[2, 2]  # 4 filled neighbours: stays empty
    assert out[1, 2] and out[3, 1]  # 2 to 4 neighbours: kept
    assert not out[5, 4]  # no filled neighbour: cleared
    assert out[:, 0].all() and out[:, -1].all()  # the lateral walls stay
    # beyond the entry edge counts as empty: 4 filled neighbours in the grid, 3 beyond it
    g = _walled()
    g[0, 1] = g[0, 3] = g[1, 1] = g[1, 2] = True
    assert not barn_lattice.smoothing_step(g)[0, 2]


def test_footprint_is_the_robots_disc():
    k = barn_lattice.footprint_kernel(2.0)
    assert k.shape == (5, 5) and k.sum() == 21  # 5 x 5 without its corners
    assert not k[0, 0] and k[0, 1] and k[2, 2]


@pytest.mark.parametrize("index", SAMPLE)
def test_every_world_has_a_free_path(index):
    w = barn.generate_world(index)
    # the C-space path through the field exists and avoids C-space obstacles
    assert len(w.metric_path) > 0
    assert not w.cspace[w.metric_path[:, 0], w.metric_path[:, 1]].any()
    # the simulator's grid plans start -> goal with the evaluation's inflation
    grid = engine_grid(w)
    path = grid.plan(barn_lattice.START[:2], barn_lattice.GOAL, JACKAL.radius + barn.PLANNER_MARGIN)
    assert path is not None
    # the reference path is free for the robot's disc (checked on the exact geometry)
    smap = StaticMap.from_geometry(w.scenario.world)
    pts = _densify(w.path, 0.02)
    assert smap.clearance(pts).min() > JACKAL.radius - 1e-6
    assert w.path_length >= 10.0 - 1e-9  # never shorter than the straight line
    assert w.optimal_time() == pytest.approx(w.path_length / 2.0)


def _densify(path: np.ndarray, step: float) -> np.ndarray:
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(int(np.hypot(*(b - a)) / step), 1)
        out += [a + (b - a) * t for t in np.linspace(0, 1, n + 1)[1:]]
    return np.array(out)


def test_many_seeds_always_leave_a_free_path():
    """Beyond the fixed set: any accepted attempt, and the carving fallback, give a path."""
    accepted = 0
    for attempt in range(24):
        found = barn._accept(339, attempt)  # fill 0.20, 2 iterations: about half pass
        if found is None:
            continue
        accepted += 1
        field, scenario = found
        assert len(barn_lattice.cspace_path(field)) > 0 and barn.planner_check(scenario)
        lattice = barn_lattice.world_lattice(field)
        assert barn_lattice.reference_path(lattice, JACKAL.radius) is not None
    assert 4 <= accepted < 24
    dense = barn_lattice.cellular_automaton(np.random.default_rng(0), 0.45, 3)
    assert len(barn_lattice.cspace_path(dense)) == 0  # hopeless as drawn
    carved = barn_lattice.carve_crossing(dense)
    assert len(barn_lattice.cspace_path(carved)) > 0
    assert carved[:, 0].all() and carved[:, -1].all()  # the lateral walls stay
    assert (carved <= dense).all()  # carving only removes obstacles


def test_scenario_is_the_barn_setup():
    sc = barn.generate_world(3).scenario
    assert sc.name == "barn-3" and sc.robot.profile == "jackal"
    assert sc.robot.radius == JACKAL.radius
    assert math.hypot(sc.goals[0][0] - sc.robot.start[0],
                      sc.goals[0][1] - sc.robot.start[1]) == pytest.approx(10.0)
    assert sc.robot.start[2] == pytest.approx(math.pi / 2)
    lidar = sc.sensors.lidar
    assert (lidar.beams, lidar.fov_deg, lidar.range_max) == (720, 270.0, 10.0)
    assert sc.crowd.size == 0 and sc.navigation.map == "unknown"
    assert sc.goal_tolerance == barn.GOAL_TOLERANCE
    x0, y0, x1, y1 = sc.world.bounds
    for b in sc.world.boxes:
        assert x0 <= b.center[0] - b.size[0] / 2 and b.center[0] + b.size[0] / 2 <= x1
        assert y0 <= b.center[1] - b.size[1] / 2 and b.center[1] + b.size[1] / 2 <= y1


def test_merged_boxes_cover_exactly_the_occupied_cells():
    w = barn.generate_world(9)
    lattice = barn_lattice.world_lattice(w.field)
    rects = barn_lattice.merge_cells(lattice)
    cover = np.zeros(lattice.shape, dtype=int)
    for i0, j0, i1, j1 in rects:
        cover[i0:i1, j0:j1] += 1
    assert np.array_equal(cover, lattice.astype(int))  # disjoint, and nothing else
    assert len(rects) < lattice.sum() / 3  # runs merge
    assert len(w.scenario.world.boxes) == len(rects)


def test_splits_and_names():
    assert len(barn.barn_names("train")) == 300 and len(barn.barn_names("test")) == 50
    assert barn.barn_names("test")[0] == "barn-300" and barn.barn_names("all")[-1] == "barn-349"
    assert barn.split_of(299) == "train" and barn.split_of(300) == "test"
    assert barn.barn_index("barn-42") == 42 and barn.is_barn_name("barn-7")
    assert not barn.is_barn_name("barn-07") and not barn.is_barn_name("barnyard")
    with pytest.raises(ValueError, match="out of range: barn-0 .. barn-349"):
        barn.barn_index("barn-350")
    with pytest.raises(ValueError, match="unknown BARN split 'val'"):
        barn.barn_names("val")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="generator version 1, not 2"):
        barn.generate_world(0, version=2)
    # each split covers every (fill, smoothing) pair evenly
    test_pairs = [barn.PARAMETER_GRID[n % 12] for n in barn.SPLITS["test"]]
    assert set(test_pairs) == set(barn.PARAMETER_GRID)


def test_attempt_table_is_current_for_a_sample():
    assert len(barn._ATTEMPTS) == barn.N_WORLDS
    for n in (0, 5, 6, 19, 301):  # small attempts: check that each is the first that passes
        assert barn.find_attempt(n, 0, barn._ATTEMPTS[n] + 1) == barn._ATTEMPTS[n]


@pytest.mark.slow
def test_attempt_table_passes_the_planner_test_for_every_world():
    for n in range(barn.N_WORLDS):
        assert barn._accept(n, barn._ATTEMPTS[n]) is not None, f"barn-{n}"
