"""The generated office floors the learned planners train on (navkit.world.offices)."""

from __future__ import annotations

import numpy as np
import pytest

from navkit.world.catalog import UnknownWorldError, load_world
from navkit.world.checks import semantic_problems
from navkit.world.offices import DOOR_M, is_office_name, office_scenario


def test_office_names():
    assert is_office_name("office-0") and is_office_name("office-1234")
    assert not is_office_name("office-") and not is_office_name("office--1")
    assert not is_office_name("offices") and not is_office_name("autolab")


def test_a_floor_is_deterministic_in_its_index_and_differs_between_indices():
    assert office_scenario(7) == office_scenario("office-7") == load_world("office-7")
    assert office_scenario(7).world != office_scenario(8).world


@pytest.mark.parametrize("index", [*range(0, 40, 3), 2000152])  # 2000152: the band was
# drawn taller than the floor leaves beside two rows of rooms
def test_every_floor_is_sound_and_has_doors_of_the_stated_widths(index):
    sc = office_scenario(index)
    assert semantic_problems(sc) == []
    # the band's two walls are broken by one door per room: the gaps between their segments
    lo, hi = sc.world.bounds[0], sc.world.bounds[2]
    for y in {w[0][1] for w in sc.world.walls[1:] if w[0][1] == w[1][1]}:
        segs = sorted((w[0][0], w[1][0]) for w in sc.world.walls[1:]
                      if w[0][1] == w[1][1] == y)
        gaps = [b[0] - a[1] for a, b in zip(segs, segs[1:], strict=False)]
        assert segs[0][0] == lo and segs[-1][1] == hi
        assert gaps and all(DOOR_M[0] - 1e-3 <= g <= DOOR_M[1] + 1e-3 for g in gaps), gaps
    assert sc.crowd.groups and all(g.routes for g in sc.crowd.groups)


def test_the_random_training_goals_go_through_doors():
    """Goals drawn as in training reach into the rooms (not only along the hall)."""
    from navkit.learning.imitation import random_goal_sequence

    sc = office_scenario(3)
    goals = np.array(random_goal_sequence(sc, np.random.default_rng(0), 30))
    band = [w[0][1] for w in sc.world.walls[1:] if w[0][1] == w[1][1]]
    y0, y1 = min(band), max(band)
    assert ((goals[:, 1] < y0) | (goals[:, 1] > y1)).mean() > 0.2


def test_a_bad_office_name_is_a_clear_error():
    with pytest.raises(UnknownWorldError, match="office-0, office-1"):
        load_world("office-x")
