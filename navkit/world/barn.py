"""BARN-style highly constrained worlds: generator, difficulty metrics and a fixed, versioned set.

After D. Perille, A. Truong, X. Xiao and P. Stone, "Benchmarking Metric Ground Navigation",
IEEE SSRR 2020 (the BARN dataset: 300 worlds from a cellular automaton, ordered by difficulty
metrics), and the ICRA 2022 BARN Challenge (X. Xiao et al., "Autonomous Ground Navigation in
Highly Constrained Spaces: Lessons Learned From the BARN Challenge at ICRA 2022", IEEE Robotics
& Automation Magazine 29(4), 2022), where a Jackal drives from a fixed start to a goal 10 m
ahead through one of the worlds without a map.

How one world is made (all of it deterministic in ``(GENERATOR_VERSION, index, attempt)``):

1. *Obstacle field*: a 30 x 30 grid of 0.15 m cells (4.5 x 4.5 m). Each cell is filled with
   probability ``fill`` and the outermost lateral columns are walls; then ``smoothing``
   iterations of the cellular automaton: a cell with at least 5 filled neighbours (of 8) fills,
   one with at most 1 empties, others keep their state (neighbours beyond the lateral walls
   count as filled, those beyond the entry and exit edges as empty). BARN's 300 worlds used
   fill 0.15, 0.20, 0.25, 0.30 with 2, 3, 4 iterations, 25 worlds per pair; world ``n`` here
   uses pair ``n % 12`` of the same grid, so both splits cover every pair evenly.
2. *Enclosure*: as in BARN's Gazebo worlds the robot starts in a box (the lateral walls go on
   for 4.95 m behind the field and a back wall closes it), so the only way out is through the
   field; beyond the field the space is open up to the goal.
3. *Free path*: a draw is kept only when (a) start and goal are connected in the
   configuration space (C-space) of the robot's disc on the cell grid (a cell is blocked when
   its centre lies within the 0.3 m radius of an obstacle cell: BARN's 5 x 5 Jackal footprint
   with its corners cut) and (b) the simulator's own 0.1 m occupancy grid, inflated by the
   robot radius + ``PLANNER_MARGIN`` as the evaluation does, has an A* path from start to
   goal. Otherwise the next attempt's seed is drawn (BARN threw such worlds away too); the
   first passing attempt of every world is cached in ``_ATTEMPTS``. If ``SEARCH_LIMIT``
   attempts all failed, the cells blocking the cheapest crossing would be carved away.
4. *Geometry*: occupied cells become axis-aligned boxes, runs of cells merged into rectangles
   (fewer primitives keep ray casting fast).
5. *Reference path*: the shortest path for the robot's disc (radius 0.3 m) from start to goal
   on a 0.05 m raster of the world, made taut by line-of-sight shortcuts; its length at the
   robot's top speed gives the BARN score's optimal time.
6. *Difficulty metrics* (the paper's five), on the field's C-space along the C-space path
   through the field (cell units): distance to the closest obstacle, average visibility,
   dispersion, characteristic dimension and tortuosity; see :func:`difficulty_metrics`.

The frame: x lateral, y forward. The field spans x 0-4.5 m, y 5-9.5 m; the robot starts at
(2.65, 3.0) facing +y and the goal is (2.65, 13.0). This is the BARN Challenge frame (start
(-2, 3), goal 10 m along +y, field y 5-9.5) shifted by +4.65 m in x.

Worlds are named ``barn-<n>``: ``barn-0`` .. ``barn-299`` form the training split, ``barn-300``
.. ``barn-349`` the test split (as the challenge kept its 50 test worlds apart from the 300 of
the dataset). They are generated on demand (about 50 ms), never stored.
"""

from __future__ import annotations

import functools
import heapq
import math
import re
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit
from scipy import ndimage

from navkit.contract import JACKAL, JACKAL_LIDAR
from navkit.grid_search import trace_back
from navkit.scenario import Scenario, parse_scenario

#: Bump when anything below changes the worlds it generates (the tests pin fingerprints).
GENERATOR_VERSION = 1

CELL_M = 0.15  #: obstacle cell size [m] (BARN: cylinders of radius 0.075 m)
FIELD_CELLS = 30  #: the field is FIELD_CELLS x FIELD_CELLS cells
FILL_LEVELS = (0.15, 0.20, 0.25, 0.30)  #: initial fill probabilities [-] (BARN)
SMOOTHING_LEVELS = (2, 3, 4)  #: cellular-automaton iterations (BARN)
#: The 12 (fill, smoothing) pairs; world n uses PARAMETER_GRID[n % 12].
PARAMETER_GRID = tuple((f, s) for f in FILL_LEVELS for s in SMOOTHING_LEVELS)
FILL_THRESHOLD = 5  #: a cell with at least this many filled neighbours fills
CLEAR_THRESHOLD = 1  #: a cell with at most this many filled neighbours empties
FOOTPRINT_CELLS = 2.0  #: the robot's radius in cells: 0.3 m / 0.15 m (BARN: 2 cells)
PLANNER_MARGIN = 0.05  #: clearance beyond the robot radius that the planner test asks [m]
DISPERSION_RADIUS = 3  #: ray length of the dispersion metric [cells] (BARN)
SEARCH_LIMIT = 20000  #: attempts searched (when no stored attempt fits) before carving

N_TRAIN = 300
N_TEST = 50
N_WORLDS = N_TRAIN + N_TEST
SPLITS = {"train": range(0, N_TRAIN), "test": range(N_TRAIN, N_WORLDS)}

#: Map extent (xmin, ymin, xmax, ymax) [m], on the 0.15 m lattice.
BOUNDS = (-0.45, -0.4, 4.95, 14.0)
START = (2.65, 3.0, math.pi / 2)  #: robot start pose (x [m], y [m], heading [rad])
GOAL = (2.65, 13.0)  #: the goal, 10 m ahead [m]
#: Goal radius [m] of the challenge's evaluation script (the one that computes the score).
GOAL_TOLERANCE = 1.0
ROBOT_RADIUS = JACKAL.radius  #: [m]
RASTER_SUBDIV = 3  #: the reference path's raster: CELL_M / 3 = 0.05 m

_LATTICE_SHAPE = (96, 36)  # rows along y, columns along x, covering BOUNDS
_FIELD_I0 = 36  # lattice row of field row 0 (y = 5.0 m)
_FIELD_J0 = 3  # lattice column of field column 0 (x = 0.0 m)
_BACK_WALL_I = 3  # lattice row of the back wall (y 0.05-0.2 m)
_SEED_TAG = 20200831  # mixed into every seed (the BARN paper's arXiv date)
_NAME = re.compile(r"^barn-(0|[1-9][0-9]*)$")
#: For each world, the first seed attempt that passes both tests (a cache of
#: :func:`find_attempt`, so that generating a world takes one attempt; rebuild it with
#: ``python -m navkit.world.barn`` whenever GENERATOR_VERSION changes).
_ATTEMPTS: tuple[int, ...] = (
    0, 0, 0, 0, 0, 1, 13, 44, 20, 405, 1143, 889, 0, 0, 0, 0,
    0, 0, 43, 2, 10, 2476, 232, 543, 0, 0, 0, 2, 0, 0, 15, 18,
    28, 2469, 447, 273, 0, 0, 0, 0, 2, 1, 14, 28, 5, 2089, 1035, 5,
    1, 0, 0, 0, 1, 0, 100, 11, 2, 3688, 716, 648, 0, 0, 0, 0,
    3, 1, 21, 1, 2, 5349, 207, 418, 0, 0, 0, 1, 0, 0, 96, 9,
    3, 752, 258, 481, 0, 0, 0, 0, 0, 1, 78, 28, 17, 3163, 358, 387,
    0, 0, 0, 1, 0, 1, 70, 32, 10, 6213, 83, 392, 0, 0, 0, 5,
    2, 0, 54, 15, 26, 1186, 3152, 118, 0, 0, 2, 2, 5, 1, 0, 5,
    11, 1249, 1156, 259, 0, 1, 0, 3, 3, 2, 43, 4, 1, 1489, 295, 235,
    0, 0, 0, 0, 0, 0, 18, 4, 12, 2138, 1672, 746, 0, 0, 1, 1,
    2, 1, 2, 16, 2, 11, 290, 203, 0, 0, 0, 5, 2, 1, 1, 6,
    18, 2602, 258, 276, 0, 0, 0, 0, 0, 3, 18, 3, 5, 1407, 812, 283,
    0, 0, 0, 0, 4, 0, 18, 14, 24, 2495, 531, 687, 0, 0, 0, 4,
    3, 1, 17, 8, 13, 844, 339, 1077, 0, 1, 0, 0, 0, 2, 80, 23,
    10, 2565, 702, 1485, 0, 0, 0, 5, 0, 1, 2, 8, 30, 2610, 138, 212,
    0, 0, 0, 0, 0, 0, 15, 13, 34, 1145, 240, 152, 0, 0, 0, 1,
    0, 0, 14, 12, 15, 643, 140, 666, 0, 0, 0, 0, 0, 0, 29, 6,
    56, 1497, 991, 160, 0, 0, 0, 0, 0, 0, 39, 2, 8, 315, 431, 188,
    0, 0, 0, 0, 0, 2, 64, 3, 25, 820, 1482, 493, 0, 0, 0, 4,
    0, 0, 0, 19, 2, 1538, 670, 576, 0, 0, 0, 1, 3, 0, 2, 16,
    3, 1279, 208, 61, 0, 0, 0, 2, 0, 0, 4, 26, 24, 230, 103, 413,
    0, 0, 0, 0, 0, 0, 16, 2, 35, 1311, 169, 161, 1, 0,
)


@dataclass(frozen=True)
class DifficultyMetrics:
    """The five difficulty metrics of Perille et al. 2020, averaged along a path [cells].

    - ``closest_obstacle``: Euclidean distance to the nearest C-space obstacle cell;
    - ``visibility``: mean, over the 8 grid directions whose ray meets an obstacle before the
      grid's edge, of the free cells along the ray (the cell itself included);
    - ``dispersion``: how many times, going round 16 rays of ``DISPERSION_RADIUS`` cells, a
      ray that meets an obstacle neighbours one that does not [-];
    - ``characteristic_dimension``: the free length through the cell (the cell itself not
      counted; diagonal steps sqrt 2) along the narrowest of 4 axes;
    - ``tortuosity``: the path's length over the distance between its ends [-].
    """

    closest_obstacle: float
    visibility: float
    dispersion: float
    characteristic_dimension: float
    tortuosity: float

    def as_dict(self) -> dict[str, float]:
        return {"closest_obstacle": self.closest_obstacle, "visibility": self.visibility,
                "dispersion": self.dispersion,
                "characteristic_dimension": self.characteristic_dimension,
                "tortuosity": self.tortuosity}


@dataclass(frozen=True)
class BarnWorld:
    """One generated world: its grids, reference path, metrics and scenario.

    Grids are indexed ``[i, j]``: ``i`` along the driving direction (y), ``j`` lateral (x).
    ``field`` and ``cspace`` (30, 30) are the obstacle field and its C-space; ``metric_path``
    (K, 2) the C-space path's cells inside the field; ``path`` (M, 2) [m] the reference path
    from start to goal and ``path_length`` [m] its length. ``attempt`` is the seed attempt that
    gave a connected world; ``carved`` tells that no attempt did and cells were removed.
    """

    index: int
    split: Literal["train", "test"]
    version: int
    fill: float
    smoothing: int
    attempt: int
    carved: bool
    field: np.ndarray
    cspace: np.ndarray
    metric_path: np.ndarray
    path: np.ndarray
    path_length: float
    metrics: DifficultyMetrics
    scenario: Scenario

    @property
    def name(self) -> str:
        return f"barn-{self.index}"

    def optimal_time(self, v_max: float = JACKAL.v_max) -> float:
        """The reference path driven at ``v_max`` [m/s] (default the Jackal's 2 m/s) [s]."""
        return self.path_length / v_max


# --------------------------------------------------------------------------- names, splits


def is_barn_name(name: str) -> bool:
    """True for names of the form ``barn-<n>`` (any n; see :func:`barn_index`)."""
    return _NAME.match(name) is not None


def barn_index(name: str) -> int:
    """The index n of ``barn-<n>``; ValueError for other names or n outside 0..349."""
    m = _NAME.match(name)
    if m is None:
        raise ValueError(f"'{name}' is not a BARN world name; expected barn-<n>, "
                         f"n in 0..{N_WORLDS - 1}")
    n = int(m.group(1))
    if n >= N_WORLDS:
        raise ValueError(f"BARN world index {n} out of range: barn-0 .. barn-{N_WORLDS - 1} "
                         f"(train barn-0 .. barn-{N_TRAIN - 1}, test barn-{N_TRAIN} .. "
                         f"barn-{N_WORLDS - 1})")
    return n


def split_of(index: int) -> Literal["train", "test"]:
    if not 0 <= index < N_WORLDS:
        raise ValueError(f"BARN world index {index} out of range 0..{N_WORLDS - 1}")
    return "train" if index < N_TRAIN else "test"


def barn_names(split: Literal["train", "test", "all"] = "test") -> list[str]:
    """World names of a split: ``train`` (300), ``test`` (50) or ``all`` (350)."""
    if split == "all":
        indices: range = range(N_WORLDS)
    elif split in SPLITS:
        indices = SPLITS[split]
    else:
        raise ValueError(f"unknown BARN split '{split}'; expected train, test or all")
    return [f"barn-{n}" for n in indices]


# --------------------------------------------------------------------------- generation


def cellular_automaton(rng: np.random.Generator, fill: float, iterations: int,
                       shape: tuple[int, int] = (FIELD_CELLS, FIELD_CELLS)) -> np.ndarray:
    """BARN's obstacle field (bool, True = obstacle); lateral edge columns are walls."""
    grid = rng.random(shape) < fill
    grid[:, 0] = True
    grid[:, -1] = True
    for _ in range(iterations):
        grid = smoothing_step(grid)
    return grid


def smoothing_step(grid: np.ndarray) -> np.ndarray:
    """One cellular-automaton iteration (fill at >= 5 filled neighbours, clear at <= 1).

    Neighbours beyond the lateral edges (columns) count as filled, beyond the entry and exit
    edges (rows) as empty; the lateral edge columns stay walls.
    """
    g = np.pad(grid.astype(np.int8), ((1, 1), (0, 0)), constant_values=0)
    g = np.pad(g, ((0, 0), (1, 1)), constant_values=1)
    n = (g[:-2, :-2] + g[:-2, 1:-1] + g[:-2, 2:] + g[1:-1, :-2] + g[1:-1, 2:]
         + g[2:, :-2] + g[2:, 1:-1] + g[2:, 2:])
    out = grid.copy()
    out[n >= FILL_THRESHOLD] = True
    out[n <= CLEAR_THRESHOLD] = False
    out[:, 0] = True
    out[:, -1] = True
    return out


def footprint_kernel(radius_cells: float = FOOTPRINT_CELLS) -> np.ndarray:
    """The robot's disc on the lattice: offsets (a, b) whose cell square lies within
    ``radius_cells`` of the centre cell's centre (radius 2: 5 x 5 without its corners)."""
    m = int(math.ceil(radius_cells))
    a = np.abs(np.arange(-m, m + 1))
    gap = np.maximum(a - 0.5, 0.0)
    return np.hypot(gap[:, None], gap[None, :]) <= radius_cells + 1e-9


def configuration_space(occupied: np.ndarray, radius_cells: float = FOOTPRINT_CELLS
                        ) -> np.ndarray:
    """Cells whose centre lies within ``radius_cells`` of an obstacle cell (the robot's disc
    centred there would touch it); beyond the grid is free."""
    if radius_cells <= 0:
        return occupied.copy()
    return ndimage.binary_dilation(occupied, structure=footprint_kernel(radius_cells),
                                   border_value=0)


def _lattice(field: np.ndarray) -> np.ndarray:
    """The whole world on the 0.15 m lattice: field, enclosure walls, open exit."""
    lat = np.zeros(_LATTICE_SHAPE, dtype=bool)
    i0, j0 = _FIELD_I0, _FIELD_J0
    lat[i0:i0 + FIELD_CELLS, j0:j0 + FIELD_CELLS] = field
    lat[_BACK_WALL_I:i0, j0] = True
    lat[_BACK_WALL_I:i0, j0 + FIELD_CELLS - 1] = True
    lat[_BACK_WALL_I, j0:j0 + FIELD_CELLS] = True
    return lat


def _lattice_cell(x: float, y: float) -> tuple[int, int]:
    return int((y - BOUNDS[1]) / CELL_M), int((x - BOUNDS[0]) / CELL_M)


def _seed(index: int, attempt: int) -> np.random.Generator:
    return np.random.default_rng([_SEED_TAG, GENERATOR_VERSION, index, attempt])


def generate_world(index: int, version: int = GENERATOR_VERSION) -> BarnWorld:
    """BARN world ``index`` (0..349) of generator ``version`` (cached)."""
    if version != GENERATOR_VERSION:
        raise ValueError(f"this navkit generates BARN worlds of generator version "
                         f"{GENERATOR_VERSION}, not {version}")
    split_of(index)  # validates the index
    return _generate(index)


def barn_world(name_or_index: str | int) -> BarnWorld:
    """The generated world for ``barn-<n>`` or n."""
    index = name_or_index if isinstance(name_or_index, int) else barn_index(name_or_index)
    return generate_world(index)


def barn_scenario(name: str) -> Scenario:
    """The scenario of ``barn-<n>`` (what :func:`navkit.world.catalog.load_world` returns)."""
    return barn_world(name).scenario


def cspace_path(field: np.ndarray) -> np.ndarray:
    """The shortest 8-connected path (K, 2) of lattice cells from the start cell to the goal
    cell through the world's C-space (no corner cutting); (0, 2) when there is none."""
    cspace = configuration_space(_lattice(field))
    si, sj = _lattice_cell(START[0], START[1])
    gi, gj = _lattice_cell(GOAL[0], GOAL[1])
    return _astar(~cspace, np.ones(_LATTICE_SHAPE), si, sj, gi, gj, False)


def _connected(field: np.ndarray) -> bool:
    """Start and goal in one 4-connected component of the free C-space (fast test)."""
    free = ~configuration_space(_lattice(field))
    labels, _ = ndimage.label(free)
    si, sj = _lattice_cell(START[0], START[1])
    gi, gj = _lattice_cell(GOAL[0], GOAL[1])
    return bool(labels[si, sj] > 0 and labels[si, sj] == labels[gi, gj])


def planner_check(scenario: Scenario) -> bool:
    """The evaluation's own test: A* on the simulator's 0.1 m occupancy grid of the scenario,
    inflated by the robot radius + ``PLANNER_MARGIN``, finds a path from start to goal."""
    from navkit.world.static_map import StaticMap

    grid = StaticMap.from_geometry(scenario.world).occupancy_grid(0.1)
    return grid.plan(START[:2], GOAL, ROBOT_RADIUS + PLANNER_MARGIN) is not None


def _accept(index: int, attempt: int, check_planner: bool = True
            ) -> tuple[np.ndarray, Scenario] | None:
    """The field and scenario of this attempt if it passes the C-space test (and, with
    ``check_planner``, the planner test), else None."""
    fill, smoothing = PARAMETER_GRID[index % len(PARAMETER_GRID)]
    field = cellular_automaton(_seed(index, attempt), fill, smoothing)
    if not _connected(field):
        return None
    scenario = _scenario(index, _lattice(field), fill, smoothing, False)
    if check_planner and not planner_check(scenario):
        return None
    return field, scenario


def find_attempt(index: int, start: int = 0, limit: int = SEARCH_LIMIT) -> int | None:
    """The first attempt >= ``start`` (below ``limit``) whose world passes both tests."""
    for attempt in range(start, limit):
        if _accept(index, attempt) is not None:
            return attempt
    return None


@functools.lru_cache(maxsize=64)
def _generate(index: int) -> BarnWorld:
    fill, smoothing = PARAMETER_GRID[index % len(PARAMETER_GRID)]
    carved = False
    attempt = _ATTEMPTS[index] if len(_ATTEMPTS) == N_WORLDS else 0
    # a stored attempt passed the planner test when the table was built (the tests check it
    # again for every world), so only the fast C-space test runs here
    found = _accept(index, attempt, check_planner=False)
    if found is None:  # no stored attempt (or a stale one): search
        searched = find_attempt(index, 0, SEARCH_LIMIT)
        if searched is not None:
            attempt = searched
            found = _accept(index, attempt)
    if found is None:
        attempt = 0
        field = _carve(cellular_automaton(_seed(index, 0), fill, smoothing))
        carved = True
        scenario = _scenario(index, _lattice(field), fill, smoothing, True)
        if not (_connected(field) and planner_check(scenario)):
            raise RuntimeError(f"BARN world {index}: carving left no free path")
    else:
        field, scenario = found
    cells = cspace_path(field)
    inside = (cells[:, 0] >= _FIELD_I0) & (cells[:, 0] < _FIELD_I0 + FIELD_CELLS)
    metric_path = cells[inside] - np.array([_FIELD_I0, _FIELD_J0])
    cspace = configuration_space(field)
    path = reference_path(_lattice(field), ROBOT_RADIUS)
    if path is None:  # the C-space path is free for the disc; keep its centre line
        path = np.array([START[:2]] + [_lattice_center(i, j) for i, j in cells[1:-1]]
                        + [GOAL])
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    metrics = difficulty_metrics(cspace, metric_path)
    for a in (field, cspace, metric_path, path):
        a.setflags(write=False)
    return BarnWorld(index=index, split=split_of(index), version=GENERATOR_VERSION, fill=fill,
                     smoothing=smoothing, attempt=attempt, carved=carved, field=field,
                     cspace=cspace, metric_path=metric_path, path=path, path_length=length,
                     metrics=metrics, scenario=scenario)


def _lattice_center(i: int, j: int) -> tuple[float, float]:
    return BOUNDS[0] + (j + 0.5) * CELL_M, BOUNDS[1] + (i + 0.5) * CELL_M


def _carve(field: np.ndarray) -> np.ndarray:
    """Remove the obstacle cells that block the cheapest crossing of the field.

    The cheapest path from start to goal where entering a C-space cell of the field's interior
    costs 20 free cells; every obstacle cell within ``FOOTPRINT_CELLS + 1`` cells (Chebyshev)
    of that path's C-space cells is removed (the lateral walls stay)."""
    lattice = _lattice(field)
    cspace = configuration_space(lattice)
    i0, j0, k = _FIELD_I0, _FIELD_J0, int(math.ceil(FOOTPRINT_CELLS)) + 1
    interior = np.zeros(_LATTICE_SHAPE, dtype=bool)
    interior[i0 - k:i0 + FIELD_CELLS + k, j0 + k + 1:j0 + FIELD_CELLS - k - 1] = True
    cost = np.where(cspace & interior, 20.0, 1.0)
    si, sj = _lattice_cell(START[0], START[1])
    gi, gj = _lattice_cell(GOAL[0], GOAL[1])
    cells = _astar(~cspace | interior, cost, si, sj, gi, gj, False)
    out = field.copy()
    for i, j in cells:
        if cspace[i, j]:
            fi, fj = i - i0, j - j0
            out[max(fi - k, 0):max(fi + k + 1, 0),
                max(fj - k, 1):min(fj + k + 1, FIELD_CELLS - 1)] = False
    return out


def reference_path(lattice: np.ndarray, radius: float) -> np.ndarray | None:
    """The shortest path (M, 2) [m] from START to GOAL for a disc of ``radius`` [m].

    A* with 16 neighbours on a raster of ``CELL_M / RASTER_SUBDIV``, a cell being free when
    its centre lies farther than ``radius`` from every obstacle cell, then shortcut by line
    of sight. None when no such path exists.
    """
    res = CELL_M / RASTER_SUBDIV
    fine = np.repeat(np.repeat(lattice, RASTER_SUBDIV, axis=0), RASTER_SUBDIV, axis=1)
    clearance = ndimage.distance_transform_edt(~fine) * res - 0.5 * res
    free = clearance > radius
    si, sj = int((START[1] - BOUNDS[1]) / res), int((START[0] - BOUNDS[0]) / res)
    gi, gj = int((GOAL[1] - BOUNDS[1]) / res), int((GOAL[0] - BOUNDS[0]) / res)
    if not (free[si, sj] and free[gi, gj]):
        return None
    cells = _astar(free, np.ones(free.shape), si, sj, gi, gj, True)
    if not len(cells):
        return None
    pts = np.empty((len(cells), 2))
    pts[:, 0] = BOUNDS[0] + (cells[:, 1] + 0.5) * res
    pts[:, 1] = BOUNDS[1] + (cells[:, 0] + 0.5) * res
    pts[0] = START[:2]
    pts[-1] = GOAL
    keep = _shortcut(pts, free, BOUNDS[0], BOUNDS[1], res)
    return pts[keep]


@njit(cache=True)
def _astar(free, cost, si, sj, gi, gj, knight):
    """Cheapest 8- (or 16-) connected cell path on ``free``; entering a cell costs the move's
    length times ``cost`` of the cell. No corner cutting. Returns (K, 2) cells or (0, 2)."""
    ny, nx = free.shape
    if not (free[si, sj] and free[gi, gj]):
        return np.zeros((0, 2), dtype=np.int64)
    g = np.full((ny, nx), np.inf)
    parent = np.full((ny, nx), -1, dtype=np.int64)
    closed = np.zeros((ny, nx), dtype=np.bool_)
    n_moves = 16 if knight else 8
    di = np.array([-1, -1, -1, 0, 0, 1, 1, 1, -1, -1, 1, 1, -2, -2, 2, 2])
    dj = np.array([-1, 0, 1, -1, 1, -1, 0, 1, -2, 2, -2, 2, -1, 1, -1, 1])
    g[si, sj] = 0.0
    heap = [(math.hypot(gi - si, gj - sj), si * nx + sj)]
    found = False
    while len(heap) > 0:
        _, idx = heapq.heappop(heap)
        i = idx // nx
        j = idx % nx
        if closed[i, j]:
            continue
        closed[i, j] = True
        if i == gi and j == gj:
            found = True
            break
        for k in range(n_moves):
            a = di[k]
            b = dj[k]
            ni = i + a
            nj = j + b
            if ni < 0 or nj < 0 or ni >= ny or nj >= nx or not free[ni, nj] or closed[ni, nj]:
                continue
            if k < 8:
                if a != 0 and b != 0 and not (free[i + a, j] and free[i, j + b]):
                    continue
            elif abs(b) == 2:
                if not (free[i, j + b // 2] and free[i + a, j + b // 2]):
                    continue
            else:
                if not (free[i + a // 2, j] and free[i + a // 2, j + b]):
                    continue
            ng = g[i, j] + math.hypot(a, b) * cost[ni, nj]
            if ng < g[ni, nj]:
                g[ni, nj] = ng
                parent[ni, nj] = idx
                heapq.heappush(heap, (ng + math.hypot(gi - ni, gj - nj), ni * nx + nj))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    return trace_back(parent, gi, gj)


@njit(cache=True)
def _visible(p, q, free, x0, y0, res):
    """True when every point of segment p-q (sampled at res / 4) lies in a free cell."""
    ny, nx = free.shape
    d = math.hypot(q[0] - p[0], q[1] - p[1])
    n = int(d / (0.25 * res)) + 1
    for s in range(n + 1):
        t = s / n
        x = p[0] + t * (q[0] - p[0])
        y = p[1] + t * (q[1] - p[1])
        i = int((y - y0) / res)
        j = int((x - x0) / res)
        if i < 0 or j < 0 or i >= ny or j >= nx or not free[i, j]:
            return False
    return True


@njit(cache=True)
def _shortcut(pts, free, x0, y0, res):
    """Indices of a taut subsequence of ``pts``: from each kept point, the farthest point
    still in line of sight."""
    n = pts.shape[0]
    keep = [0]
    i = 0
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not _visible(pts[i], pts[j], free, x0, y0, res):
            j -= 1
        keep.append(j)
        i = j
    return np.array(keep, dtype=np.int64)


# --------------------------------------------------------------------------- metrics

#: The 16 dispersion rays (di, dj), in order of angle; knight rays take 2 cells per step.
DISPERSION_RAYS = ((0, 1), (1, 2), (1, 1), (2, 1), (1, 0), (2, -1), (1, -1), (1, -2),
                   (0, -1), (-1, -2), (-1, -1), (-2, -1), (-1, 0), (-2, 1), (-1, 1), (-1, 2))
_RAYS = np.array(DISPERSION_RAYS, dtype=np.int64)
_DIRS8 = np.array([(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)],
                  dtype=np.int64)
_AXES = np.array([(0, 1), (1, 0), (1, 1), (1, -1)], dtype=np.int64)


def closest_obstacle_map(occupied: np.ndarray) -> np.ndarray:
    """Euclidean distance [cells] from each cell to the nearest occupied cell (0 on one);
    inf everywhere when nothing is occupied."""
    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    return ndimage.distance_transform_edt(~occupied)


@njit(cache=True)
def cell_visibility(occupied, i, j):
    """Average visibility of cell (i, j) [cells]; NaN on an obstacle or when no ray meets
    one."""
    ny, nx = occupied.shape
    if occupied[i, j]:
        return np.nan
    total = 0.0
    count = 0
    for k in range(8):
        a = _DIRS8[k, 0]
        b = _DIRS8[k, 1]
        r, c = i, j
        run = 0
        hit = False
        while 0 <= r < ny and 0 <= c < nx:
            if occupied[r, c]:
                hit = True
                break
            run += 1
            r += a
            c += b
        if hit:
            total += run
            count += 1
    return total / count if count > 0 else np.nan


@njit(cache=True)
def cell_dispersion(occupied, i, j, radius):
    """Dispersion of cell (i, j): changes between rays that meet an obstacle within
    ``radius`` cells and rays that do not, going once round the 16 rays; NaN on an obstacle."""
    ny, nx = occupied.shape
    if occupied[i, j]:
        return np.nan
    walls = np.zeros(16, dtype=np.bool_)
    for k in range(16):
        a = _RAYS[k, 0]
        b = _RAYS[k, 1]
        per_step = 2 if (abs(a) == 2 or abs(b) == 2) else 1
        steps = (radius + per_step - 1) // per_step
        r, c = i, j
        for _ in range(steps):
            r += a
            c += b
            if r < 0 or c < 0 or r >= ny or c >= nx:
                break
            if occupied[r, c]:
                walls[k] = True
                break
    changes = 0
    for k in range(16):
        if walls[k] != walls[(k + 1) % 16]:
            changes += 1
    return float(changes)


@njit(cache=True)
def cell_characteristic_dimension(occupied, i, j):
    """Free length [cells] through (i, j) along the narrowest of 4 axes, the cell itself not
    counted, diagonal steps sqrt 2; NaN on an obstacle."""
    ny, nx = occupied.shape
    if occupied[i, j]:
        return np.nan
    best = np.inf
    for k in range(4):
        a = _AXES[k, 0]
        b = _AXES[k, 1]
        step = math.hypot(a, b)
        length = 0.0
        for sgn in (1, -1):
            r = i + sgn * a
            c = j + sgn * b
            while 0 <= r < ny and 0 <= c < nx and not occupied[r, c]:
                length += step
                r += sgn * a
                c += sgn * b
        best = min(best, length)
    return best


def tortuosity(path: np.ndarray) -> float:
    """Path length over the distance between its ends [-] (1 for fewer than 2 points or a
    closed path)."""
    p = np.asarray(path, dtype=float)
    if len(p) < 2:
        return 1.0
    arc = float(np.sum(np.hypot(*np.diff(p, axis=0).T)))
    chord = float(np.hypot(*(p[-1] - p[0])))
    return arc / chord if chord > 0 else 1.0


def metric_maps(occupied: np.ndarray, radius: int = DISPERSION_RADIUS) -> dict[str, np.ndarray]:
    """Every cell's value of the four per-cell metrics (NaN on obstacles), for plots."""
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    ny, nx = occ.shape
    out = {"closest_obstacle": closest_obstacle_map(occ).astype(float)}
    for key in ("visibility", "dispersion", "characteristic_dimension"):
        out[key] = np.full((ny, nx), np.nan)
    for i in range(ny):
        for j in range(nx):
            out["visibility"][i, j] = cell_visibility(occ, i, j)
            out["dispersion"][i, j] = cell_dispersion(occ, i, j, radius)
            out["characteristic_dimension"][i, j] = cell_characteristic_dimension(occ, i, j)
    out["closest_obstacle"][occ] = np.nan
    return out


def difficulty_metrics(occupied: np.ndarray, path: np.ndarray,
                       radius: int = DISPERSION_RADIUS) -> DifficultyMetrics:
    """The five metrics of Perille et al. 2020 for ``path`` (K, 2) cells on the C-space
    ``occupied`` (the per-cell ones averaged over the path's cells, NaN-skipping)."""
    occ = np.ascontiguousarray(occupied, dtype=np.bool_)
    cells = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 0:
        nan = math.nan
        return DifficultyMetrics(nan, nan, nan, nan, nan)
    dist = closest_obstacle_map(occ)
    vals: dict[str, list[float]] = {"c": [], "v": [], "d": [], "w": []}
    for i, j in cells:
        i, j = int(i), int(j)
        vals["c"].append(math.nan if occ[i, j] else float(dist[i, j]))
        vals["v"].append(cell_visibility(occ, i, j))
        vals["d"].append(cell_dispersion(occ, i, j, radius))
        vals["w"].append(cell_characteristic_dimension(occ, i, j))

    def mean(x: list[float]) -> float:
        a = np.asarray(x, dtype=float)
        a = a[np.isfinite(a)]
        return float(a.mean()) if a.size else math.nan

    return DifficultyMetrics(mean(vals["c"]), mean(vals["v"]), mean(vals["d"]), mean(vals["w"]),
                             tortuosity(cells))


# --------------------------------------------------------------------------- geometry


def merge_cells(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Occupied cells as disjoint rectangles ``(i0, j0, i1, j1)`` (ends exclusive): runs along
    each row, stacked while the next row has the same run; the orientation (rows or columns)
    that gives fewer rectangles wins."""
    a = _merge_rows(occupied)
    b = [(i0, j0, i1, j1) for (j0, i0, j1, i1) in _merge_rows(occupied.T)]
    return a if len(a) <= len(b) else b


def _merge_rows(occ: np.ndarray) -> list[tuple[int, int, int, int]]:
    rects: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}
    ny = occ.shape[0]
    for i in range(ny + 1):
        runs: set[tuple[int, int]] = set()
        if i < ny:
            row = np.concatenate([[False], occ[i], [False]]).astype(np.int8)
            edges = np.flatnonzero(np.diff(row))
            runs = {(int(edges[k]), int(edges[k + 1])) for k in range(0, len(edges), 2)}
        for run in [r for r in open_runs if r not in runs]:
            rects.append((open_runs.pop(run), run[0], i, run[1]))
        for run in runs:
            open_runs.setdefault(run, i)
    return sorted(rects)


def _scenario(index: int, lattice: np.ndarray, fill: float, smoothing: int,
              carved: bool) -> Scenario:
    boxes = []
    for i0, j0, i1, j1 in merge_cells(lattice):
        cx = BOUNDS[0] + 0.5 * (j0 + j1) * CELL_M
        cy = BOUNDS[1] + 0.5 * (i0 + i1) * CELL_M
        boxes.append({"center": [round(cx, 6), round(cy, 6)],
                      "size": [round((j1 - j0) * CELL_M, 6), round((i1 - i0) * CELL_M, 6)]})
    split = split_of(index)
    note = ", carved" if carved else ""
    data = {
        "version": 1,
        "name": f"barn-{index}",
        "description": (f"BARN-style world {index} ({split} split; fill {fill:.2f}, "
                        f"{smoothing} smoothing iterations{note}; generator "
                        f"v{GENERATOR_VERSION})"),
        "world": {"bounds": list(BOUNDS), "boxes": boxes},
        "robot": {"profile": "jackal", "radius": ROBOT_RADIUS, "start": list(START)},
        "goals": [list(GOAL)],
        "goal_tolerance": GOAL_TOLERANCE,
        "crowd": {"size": 0, "groups": []},
        "sensors": {"lidar": JACKAL_LIDAR.model_dump()},
        "navigation": {"map": "unknown", "map_resolution": 0.05},
    }
    return parse_scenario(data, f"barn-{index}")


# --------------------------------------------------------------------------- catalog rows


def catalog_note() -> str:
    """The line ``navkit worlds`` prints under its table about the BARN family."""
    return (f"+ {N_WORLDS} generated BARN worlds barn-0 .. barn-{N_WORLDS - 1} (train "
            f"barn-0..{N_TRAIN - 1}, test barn-{N_TRAIN}..{N_WORLDS - 1}); "
            f"navkit worlds --all lists them")


def catalog_rows() -> list[dict[str, object]]:
    """One row per BARN world for ``navkit worlds --all`` (the built-in worlds' columns)."""
    rows: list[dict[str, object]] = []
    for n in range(N_WORLDS):
        w = generate_world(n)
        m = w.metrics
        geo = w.scenario.world
        rows.append({
            "name": w.name,
            "size_m": f"{BOUNDS[2] - BOUNDS[0]:g} x {BOUNDS[3] - BOUNDS[1]:g}",
            "walls": 0, "obstacles": len(geo.boxes), "segments": 4 * len(geo.boxes),
            "goals": 1, "default_peds": 0, "crowd_model": "-",
            "description": (f"{w.split}; fill {w.fill:.2f}, smooth {w.smoothing}; path "
                            f"{w.path_length:.2f} m; closest {m.closest_obstacle:.2f}, vis "
                            f"{m.visibility:.2f}, disp {m.dispersion:.2f}, dim "
                            f"{m.characteristic_dimension:.2f}, tort {m.tortuosity:.2f}"),
        })
    return rows


__all__ = ["BOUNDS", "BarnWorld", "DifficultyMetrics", "GENERATOR_VERSION", "GOAL",
           "N_TEST", "N_TRAIN", "N_WORLDS", "PARAMETER_GRID", "START", "barn_index",
           "barn_names", "barn_scenario", "barn_world", "catalog_note", "catalog_rows",
           "cellular_automaton", "configuration_space", "cspace_path", "difficulty_metrics",
           "find_attempt", "footprint_kernel", "generate_world", "is_barn_name", "merge_cells",
           "metric_maps", "planner_check", "reference_path", "smoothing_step", "split_of",
           "tortuosity"]


def _attempt_table_source() -> str:
    """The ``_ATTEMPTS`` assignment for this generator version, as Python source."""
    table = []
    for n in range(N_WORLDS):
        a = find_attempt(n)
        table.append(-1 if a is None else a)
    lines = ["_ATTEMPTS: tuple[int, ...] = ("]
    for k in range(0, N_WORLDS, 16):
        lines.append("    " + ", ".join(str(a) for a in table[k:k + 16]) + ",")
    lines.append(")")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m navkit.world.barn: print the attempt table
    print(_attempt_table_source())
