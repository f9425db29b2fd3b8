"""The difficulty metrics of Perille et al. 2020 on hand-made grids (golden values worked out
by hand in the comments)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navkit.world.barn_metrics import (
    cell_characteristic_dimension,
    cell_dispersion,
    cell_visibility,
    closest_obstacle_map,
    difficulty_metrics,
    metric_maps,
    tortuosity,
)


def test_closest_obstacle_is_euclidean_in_cells(corridor):
    d = closest_obstacle_map(corridor)
    assert d[2, 2] == 2.0 and d[1, 0] == 1.0 and d[0, 3] == 0.0
    single = np.zeros((4, 4), dtype=bool)
    single[0, 0] = True
    assert closest_obstacle_map(single)[3, 3] == pytest.approx(math.sqrt(18))
    assert np.isinf(closest_obstacle_map(np.zeros((3, 3), dtype=bool))).all()


def test_visibility_skips_rays_that_leave_the_grid(corridor):
    # centre of the 5 x 5 corridor: the two horizontal rays leave the grid (not counted);
    # the 2 vertical and 4 diagonal rays each see 2 free cells (the cell itself included)
    assert cell_visibility(corridor, 2, 2) == pytest.approx(2.0)
    single = np.zeros((4, 4), dtype=bool)
    single[0, 0] = True
    # from (3, 3) only the ray towards (0, 0) meets an obstacle: (3,3), (2,2), (1,1) free
    assert cell_visibility(single, 3, 3) == pytest.approx(3.0)
    assert math.isnan(cell_visibility(np.zeros((3, 3), dtype=bool), 1, 1))
    assert math.isnan(cell_visibility(corridor, 0, 0))  # on an obstacle


def test_dispersion_counts_wall_no_wall_changes_around_16_rays(corridor):
    # from (2, 2), rays in angular order (0 deg first): walls within 3 cells on
    # F F T T T T T F  F F T T T T T F  -> 4 changes (the horizontal and shallow knight rays
    # leave the grid; the knight ray (2, 1) reaches row 4 in one step)
    assert cell_dispersion(corridor, 2, 2, 3) == 4.0
    single = np.zeros((4, 4), dtype=bool)
    single[0, 0] = True
    assert cell_dispersion(single, 3, 3, 3) == 2.0  # one ray of 16 meets (0, 0)
    assert cell_dispersion(single, 3, 3, 2) == 0.0  # two cells are too short to get there


def test_characteristic_dimension_is_the_narrowest_free_chord(corridor):
    # horizontal 2 + 2, vertical 1 + 1, diagonals sqrt2 + sqrt2: the narrowest is 2
    assert cell_characteristic_dimension(corridor, 2, 2) == pytest.approx(2.0)
    lane = np.ones((3, 5), dtype=bool)
    lane[1, :] = False  # a corridor one cell wide
    assert cell_characteristic_dimension(lane, 1, 2) == 0.0
    assert cell_visibility(lane, 1, 2) == pytest.approx(1.0)


def test_tortuosity_is_arc_over_chord():
    path = np.array([(1, 0), (2, 1), (2, 2), (2, 3), (3, 4)])
    assert tortuosity(path) == pytest.approx((2 + 2 * math.sqrt(2)) / math.hypot(2, 4))
    assert tortuosity(np.array([(0, 0), (0, 5)])) == 1.0
    assert tortuosity(np.array([(0, 0)])) == 1.0


def test_path_averages(corridor):
    path = np.array([(2, j) for j in range(5)])  # straight along the middle row
    m = difficulty_metrics(corridor, path)
    assert m.closest_obstacle == pytest.approx(2.0)
    assert m.visibility == pytest.approx(2.0)
    # characteristic dimension along the row: vertical chord 2 everywhere but at the ends,
    # where the horizontal chord is 4 and the diagonals are cut by the grid's edge (sqrt 2)
    expected_width = np.mean([cell_characteristic_dimension(corridor, 2, j) for j in range(5)])
    assert m.characteristic_dimension == pytest.approx(expected_width)
    assert cell_characteristic_dimension(corridor, 2, 0) == pytest.approx(math.sqrt(2))
    assert m.tortuosity == 1.0
    assert set(m.as_dict()) == {"closest_obstacle", "visibility", "dispersion",
                                "characteristic_dimension", "tortuosity"}


def test_metric_maps_are_nan_on_obstacles(corridor):
    maps = metric_maps(corridor)
    for grid in maps.values():
        assert grid.shape == corridor.shape
        assert np.isnan(grid[corridor]).all() and np.isfinite(grid[~corridor]).all()
