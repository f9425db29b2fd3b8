"""Shared fixtures: small hand-made scenarios; property tests draw the same examples every run."""

from __future__ import annotations

import pytest
from hypothesis import settings

from navkit.scenario import Scenario
from navkit.scenario_files import parse_scenario

# Property tests search with a fixed seed (derandomize): the suite gives the same verdict on
# every run, as the project's determinism asks; a new edge case is found by changing the code
# or the strategies, not by the calendar.
settings.register_profile("navkit", derandomize=True)
settings.load_profile("navkit")


def room_scenario(size: float = 12.0, **overrides) -> Scenario:
    """A square empty room with walls and a robot in a corner; ``overrides`` replace top-level
    keys (crowd, robot, sensors, world, ...)."""
    data = {
        "version": 1,
        "name": "room",
        "world": {
            "bounds": [0.0, 0.0, size, size],
            "walls": [[[0, 0], [size, 0], [size, size], [0, size], [0, 0]]],
        },
        "robot": {"start": [1.0, 1.0, 0.0]},
        "goals": [[size - 1.0, size - 1.0], [1.0, size - 1.0]],
        "crowd": {"size": 0, "groups": []},
    }
    for key, value in overrides.items():
        data[key] = value
    return parse_scenario(data)


@pytest.fixture(name="room_scenario")
def room_scenario_factory():
    """The :func:`room_scenario` factory, for tests that build their own rooms."""
    return room_scenario
