"""A scenario's static world: its map, its 0.1 m occupancy grid and its spatial index.

Built once per world geometry and cached, so that the simulations of many trials, the
semantic checks of :mod:`navkit.world.checks` and the figures of one world share them.
"""

from __future__ import annotations

import functools

from navkit.contract import OccupancyGrid
from navkit.scenario import Scenario, WorldGeometry
from navkit.world.static_index import StaticIndex
from navkit.world.static_map import StaticMap

#: Cell size [m] of the occupancy grid that global paths are planned on.
GRID_RESOLUTION = 0.1


@functools.lru_cache(maxsize=32)
def _static_world(world_json: str) -> tuple[StaticMap, OccupancyGrid, StaticIndex]:
    geo = WorldGeometry.model_validate_json(world_json)
    static_map = StaticMap.from_geometry(geo)
    return (static_map, static_map.occupancy_grid(GRID_RESOLUTION),
            StaticIndex.build(static_map))


def static_world(scenario: Scenario) -> tuple[StaticMap, OccupancyGrid, StaticIndex]:
    """The scenario's static map, its occupancy grid (``GRID_RESOLUTION``) and its spatial
    index (cached per geometry)."""
    return _static_world(scenario.world.model_dump_json())
