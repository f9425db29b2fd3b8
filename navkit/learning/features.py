"""The DRL-VO observation, built from a navkit :class:`~navkit.contract.Observation`.

After Xie & Dames, "DRL-VO: Learning to Navigate Through Crowded Dynamic Scenes Using Velocity
Obstacles", IEEE T-RO 2023, Sec. IV-A. Everything is in the robot frame (x forward, y left).
One function, :func:`drlvo_features`, serves training (the gymnasium environment), the expert
demonstrations and deployment (the planners), so the three can never drift apart.

Three parts, each scaled to [-1, 1]:

- **lidar history** (20, 80): the last ``n_scans`` = 10 scans (0.5 s at 20 Hz), oldest first.
  Of each scan the beams of the front 180 deg are used (``fov="front"``; 720 beams of the
  1080-beam Hokuyo UTM-30LX) or the whole scan (``fov="full"``, the BARN/Jackal variant). They
  are split into 80 equal sectors (9 beams each for 720 beams) and each sector gives its
  minimum and its mean, so scan ``i`` gives rows ``2i`` (min) and ``2i + 1`` (mean). A range r
  is scaled as ``2 r / range_scale - 1`` (``r / 15 - 1`` for the 30 m scale) after clipping to
  [0, range_scale]. The network sees these 20 rows tiled 4 times into an 80 x 80 image.
- **pedestrian velocities** (2, 80, 80): a grid over 0 <= x <= 20 m ahead and |y| <= 10 m with
  0.25 m cells, ``row = floor(x / 0.25)``, ``col = floor((10 - y) / 0.25)`` (points on the far
  edges x = 20 or y = -10 fall in the last row / column). A tracked pedestrian's cell holds its
  velocity (robot frame) divided by ``velocity_scale`` = 2 m/s, clipped to [-1, 1].
- **sub-goal** (2,): the pure-pursuit point of the global path (``Observation.subgoal``, 2 m
  lookahead) divided by ``lookahead``, clipped to [-1, 1]. With ``subgoal="visible"`` it is
  first pulled back along the path to the farthest point the robot's disc can reach in a
  straight line (:func:`visible_subgoal`). The default, and what the training stages record,
  is the paper's ``"pursuit"``: policies trained on ``visible`` scored worse (docs/learning.md,
  "A run trained on the visible sub-goal"); the learned planners deploy with ``visible``
  (their ``subgoal`` parameter).

Documented choices where the original implementation (its ROS nodes) differs or is silent:

- *Invalid returns.* The original set NaN/inf ranges to 0, i.e. "an obstacle touching the
  sensor", so a beam into open space looked like a collision. navkit's default
  ``invalid="max"`` reads a missing return as free space out to the scan's ``range_max``
  (NaN likewise); ``invalid="zero"`` reproduces the original.
- *Two pedestrians in one cell.* The original overwrote the cell with whichever came last.
  navkit's default ``overlap="nearest"`` keeps the pedestrian nearest the robot (the one that
  matters for avoidance); ``overlap="last"`` reproduces the original (the last track wins).
- *Sub-goal around corners.* The original takes the pursuit point of move_base's global path.
  Behind a door post the 2 m pursuit point of navkit's path lies around the corner, and the
  straight line to it crosses the post: a policy that heads for it hits the wall beside the
  door. ``subgoal="visible"`` keeps the pursuit point when the segment to it is free for the
  robot's disc and otherwise takes the last path point before it whose segment is
  (docs/learning.md gives the measured effect); ``"pursuit"`` is the paper's.
- *Short history.* At the start of an episode, fewer than 10 scans are padded with the oldest
  scan (as if the robot had stood still), as :class:`navkit.sim.observe.ScanHistory` does.

The network input order is the original's: channels (lidar, vx, vy), then the sub-goal. The
flat vector of :meth:`DRLVOFeatures.flat` (19202 values: the 3 x 80 x 80 image in C order,
then the sub-goal) is the gymnasium observation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from navkit.contract import Observation

#: Image side of the network input [cells].
IMAGE_SIZE = 80
#: Channels of the network input: lidar, pedestrian vx, pedestrian vy.
CHANNELS = 3
#: Length of the flat observation vector: image then sub-goal.
FLAT_SIZE = CHANNELS * IMAGE_SIZE * IMAGE_SIZE + 2


@dataclass(frozen=True)
class FeatureConfig:
    """How the DRL-VO observation is built; the defaults are the paper's (Turtlebot2)."""

    n_scans: int = 10
    """scans in the lidar history [-] (0.5 s at 20 Hz)"""
    sectors: int = 80
    """angular sectors per scan, each pooled to (min, mean) [-]"""
    fov: Literal["front", "full"] = "front"
    """'front': the beams within +/-90 deg; 'full': every beam (BARN / Jackal)"""
    range_scale: float = 30.0
    """ranges [m] in [0, range_scale] map to [-1, 1]"""
    invalid: Literal["max", "zero"] = "max"
    """NaN/inf returns read as the scan's range_max ('max') or as 0 m ('zero', the original)"""
    grid_cells: int = 80
    """cells per side of the pedestrian grids [-]"""
    cell_size: float = 0.25
    """pedestrian grid cell [m]"""
    velocity_scale: float = 2.0
    """pedestrian velocities are divided by this [m/s]"""
    overlap: Literal["nearest", "last"] = "nearest"
    """which pedestrian a shared grid cell holds"""
    lookahead: float = 2.0
    """the sub-goal is divided by this [m] (BARN: 1 m)"""
    subgoal: Literal["pursuit", "visible"] = "pursuit"
    """``pursuit``: the path's pure-pursuit point as given; ``visible``: pulled back along the
    path until the straight segment to it is free for the robot (:func:`visible_subgoal`)"""
    subgoal_margin: float = 0.0
    """with ``visible``: how much farther than the robot's radius from the static map the
    segment to the sub-goal keeps [m]"""

    def __post_init__(self) -> None:
        if self.n_scans < 1 or self.sectors < 1 or self.grid_cells < 1:
            raise ValueError("n_scans, sectors and grid_cells must be positive")
        if self.range_scale <= 0 or self.cell_size <= 0 or self.velocity_scale <= 0 \
                or self.lookahead <= 0:
            raise ValueError("range_scale, cell_size, velocity_scale and lookahead must be > 0")
        if self.subgoal_margin < 0:
            raise ValueError(f"subgoal_margin must be >= 0, got {self.subgoal_margin}")
        if self.fov not in ("front", "full"):
            raise ValueError(f"fov must be 'front' or 'full', got {self.fov!r}")
        if self.invalid not in ("max", "zero"):
            raise ValueError(f"invalid must be 'max' or 'zero', got {self.invalid!r}")
        if self.overlap not in ("nearest", "last"):
            raise ValueError(f"overlap must be 'nearest' or 'last', got {self.overlap!r}")
        if self.subgoal not in ("pursuit", "visible"):
            raise ValueError(f"subgoal must be 'pursuit' or 'visible', got {self.subgoal!r}")

    @property
    def lidar_rows(self) -> int:
        return 2 * self.n_scans

    @property
    def image_shape(self) -> tuple[int, int, int]:
        return (CHANNELS, self.grid_cells, self.grid_cells)

    @property
    def flat_size(self) -> int:
        return CHANNELS * self.grid_cells * self.grid_cells + 2

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FeatureConfig:
        """The configuration a weights file records; files from before the ``subgoal`` key
        were trained on the plain pursuit point."""
        known = {k: v for k, v in data.items() if k in cls.__dataclass_fields__}
        known.setdefault("subgoal", "pursuit")
        return cls(**known)


DEFAULT = FeatureConfig()


def beam_window(n_beams: int, angle_min: float, angle_increment: float,
                fov: str = "front") -> slice:
    """The beams a scan contributes: every beam for ``"full"``; for ``"front"`` those with
    bearing within +/-90 deg, an even number of them (the last one dropped when the window
    holds an odd count): 720 of the 1080 beams of the UTM-30LX."""
    if fov == "full":
        return slice(0, n_beams)
    angles = angle_min + angle_increment * np.arange(n_beams)
    idx = np.flatnonzero(np.abs(angles) <= 0.5 * math.pi + 1e-9)
    if idx.shape[0] == 0:
        raise ValueError(f"a scan of {n_beams} beams from {angle_min:.3f} rad has no beam in "
                         "the front 180 deg")
    n = idx.shape[0] - (idx.shape[0] % 2) if idx.shape[0] > 1 else 1
    return slice(int(idx[0]), int(idx[0]) + n)


def clean_ranges(ranges: np.ndarray, range_max: float, invalid: str = "max") -> np.ndarray:
    """Ranges [m] with NaN/inf replaced (``range_max`` or 0, see :class:`FeatureConfig`)."""
    r = np.asarray(ranges, dtype=float)
    bad = ~np.isfinite(r)
    if bad.any():
        r = r.copy()
        r[bad] = range_max if invalid == "max" else 0.0
    return r


def pool_sectors(ranges: np.ndarray, sectors: int) -> tuple[np.ndarray, np.ndarray]:
    """(min, mean) of each of ``sectors`` consecutive, equal groups of beams.

    When the beam count is not a multiple of ``sectors`` the groups differ by one beam
    (numpy's ``array_split``); with fewer beams than sectors some beams are repeated.
    """
    r = np.asarray(ranges, dtype=float)
    n = r.shape[0]
    if n == 0:
        raise ValueError("cannot pool an empty scan")
    if n % sectors == 0:
        g = r.reshape(sectors, n // sectors)
        return g.min(axis=1), g.mean(axis=1)
    if n < sectors:
        r = r[np.floor(np.arange(sectors) * n / sectors).astype(int)]
        return r.copy(), r.copy()
    parts = np.array_split(r, sectors)
    return (np.array([p.min() for p in parts]), np.array([p.mean() for p in parts]))


def lidar_rows(history: Sequence[np.ndarray], angle_min: float, angle_increment: float,
               range_max: float, config: FeatureConfig = DEFAULT) -> np.ndarray:
    """The lidar history (2 n_scans, sectors) float32 in [-1, 1]: per scan, oldest first, a
    row of sector minima then a row of sector means (see the module docstring)."""
    scans = list(history)
    if not scans:
        raise ValueError("the scan history is empty")
    scans = scans[-config.n_scans:]
    scans = [scans[0]] * (config.n_scans - len(scans)) + scans
    window = beam_window(len(scans[-1]), angle_min, angle_increment, config.fov)
    r = np.stack([np.asarray(s, dtype=float)[window] for s in scans])  # (n_scans, beams)
    bad = ~np.isfinite(r)
    if bad.any():
        r[bad] = range_max if config.invalid == "max" else 0.0
    n = r.shape[1]
    out = np.empty((config.n_scans, 2, config.sectors), dtype=np.float64)
    if n % config.sectors == 0:
        g = r.reshape(config.n_scans, config.sectors, n // config.sectors)
        out[:, 0] = g.min(axis=2)
        out[:, 1] = g.mean(axis=2)
    else:
        for i in range(config.n_scans):
            out[i, 0], out[i, 1] = pool_sectors(r[i], config.sectors)
    out = out.reshape(config.lidar_rows, config.sectors)
    out = np.clip(out, 0.0, config.range_scale) * (2.0 / config.range_scale) - 1.0
    return out.astype(np.float32)


def tile_lidar(rows: np.ndarray, size: int = IMAGE_SIZE) -> np.ndarray:
    """The lidar rows (R, size) tiled vertically into a (size, size) image (the original's
    ``repmat`` of the flattened rows): image row k is ``rows[k % R]``."""
    rows = np.asarray(rows)
    reps = -(-size // rows.shape[0])
    return np.tile(rows, (reps, 1))[:size]


def pedestrian_cells(positions: np.ndarray, config: FeatureConfig = DEFAULT
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid cells of pedestrians at ``positions`` (N, 2) [m, robot frame].

    Returns (mask (N,) of those inside the grid, rows, cols) for the masked ones.
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    depth = config.grid_cells * config.cell_size
    half = 0.5 * depth
    inside = ((p[:, 0] >= 0.0) & (p[:, 0] <= depth) & (p[:, 1] >= -half) & (p[:, 1] <= half)
              & np.isfinite(p).all(axis=1))
    q = p[inside]
    last = config.grid_cells - 1
    rows = np.minimum(np.floor(q[:, 0] / config.cell_size).astype(np.int64), last)
    cols = np.minimum(np.floor((half - q[:, 1]) / config.cell_size).astype(np.int64), last)
    return inside, rows, cols


def pedestrian_grids(positions: np.ndarray, velocities: np.ndarray,
                     config: FeatureConfig = DEFAULT) -> np.ndarray:
    """The (2, cells, cells) float32 grids of pedestrian (vx, vy) / velocity_scale.

    ``positions`` (N, 2) [m] and ``velocities`` (N, 2) [m/s] in the robot frame. Cells without
    a pedestrian hold 0; a shared cell follows ``config.overlap``.
    """
    n = config.grid_cells
    grid = np.zeros((2, n, n), dtype=np.float32)
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    v = np.asarray(velocities, dtype=float).reshape(-1, 2)
    if p.shape[0] == 0:
        return grid
    inside, rows, cols = pedestrian_cells(p, config)
    if not inside.any():
        return grid
    vel = np.clip(np.nan_to_num(v[inside] / config.velocity_scale), -1.0, 1.0)
    if config.overlap == "nearest":
        d = np.hypot(p[inside, 0], p[inside, 1])
        order = np.argsort(-d, kind="stable")  # farthest first, so the nearest is written last
    else:
        order = np.arange(rows.shape[0])
    # keep the last of the ordered writes to each cell, explicitly
    lin = (rows * n + cols)[order][::-1]
    _, first = np.unique(lin, return_index=True)
    keep = order[::-1][first]
    grid[0, rows[keep], cols[keep]] = vel[keep, 0]
    grid[1, rows[keep], cols[keep]] = vel[keep, 1]
    return grid


#: spacing of the clearance samples along a segment to a sub-goal candidate [m]
SEGMENT_STEP_M = 0.05
#: the first part of the segment, where the robot already stands, is not checked [m]
SEGMENT_SKIP_M = 0.25


def visible_subgoal(obs: Observation, margin: float = 0.0) -> np.ndarray:
    """The sub-goal (2,) [m, robot frame] the robot can drive to in a straight line.

    ``obs.subgoal`` (the path's pursuit point) when the segment from the robot to it keeps the
    robot's radius plus ``margin`` [m] from the static map (``obs.grid``'s clearance, sampled
    every 5 cm beyond the first 25 cm); otherwise the farthest path point between the
    robot's nearest path point and the pursuit point whose segment does; failing that, the
    path point after the nearest. A path of fewer than 2 points leaves the sub-goal as it is.
    """
    path = np.asarray(obs.path, dtype=float)
    sub = np.asarray(obs.subgoal, dtype=float).reshape(2)
    if len(path) < 2:
        return sub
    grid = obs.grid
    x, y, th = (float(v) for v in obs.pose[:3])
    c, s = math.cos(th), math.sin(th)
    ny, nx = grid.clearance.shape

    def reachable(p: np.ndarray) -> bool:
        n = int(math.ceil(math.hypot(p[0], p[1]) / SEGMENT_STEP_M)) + 1
        pts = np.linspace(0.0, 1.0, n)[:, None] * p[None, :]
        pts = pts[np.hypot(pts[:, 0], pts[:, 1]) >= SEGMENT_SKIP_M]
        wx = x + c * pts[:, 0] - s * pts[:, 1]
        wy = y + s * pts[:, 0] + c * pts[:, 1]
        j = np.clip(((wx - grid.origin[0]) / grid.resolution).astype(int), 0, nx - 1)
        i = np.clip(((wy - grid.origin[1]) / grid.resolution).astype(int), 0, ny - 1)
        return bool((grid.clearance[i, j] >= obs.robot.radius + margin).all())

    if reachable(sub):
        return sub
    k_sub = int(np.argmin(np.hypot(path[:, 0] - sub[0], path[:, 1] - sub[1])))
    k_near = int(np.argmin(np.hypot(path[:, 0], path[:, 1])))
    for k in range(k_sub, k_near, -1):
        if reachable(path[k]):
            return path[k].copy()
    return path[min(k_near + 1, len(path) - 1)].copy()


def subgoal_feature(subgoal: np.ndarray, config: FeatureConfig = DEFAULT) -> np.ndarray:
    """The sub-goal (2,) [m, robot frame] divided by the lookahead and clipped to [-1, 1]."""
    g = np.nan_to_num(np.asarray(subgoal, dtype=float).reshape(2) / config.lookahead)
    return np.clip(g, -1.0, 1.0).astype(np.float32)


@dataclass(frozen=True)
class DRLVOFeatures:
    """One DRL-VO observation: ``lidar`` (20, 80), ``peds`` (2, 80, 80), ``goal`` (2,)."""

    lidar: np.ndarray
    peds: np.ndarray
    goal: np.ndarray

    def image(self) -> np.ndarray:
        """The network image (3, 80, 80) float32: lidar, vx, vy."""
        n = self.peds.shape[-1]
        out = np.empty((CHANNELS, n, n), dtype=np.float32)
        out[0] = tile_lidar(self.lidar, n)
        out[1:] = self.peds
        return out

    def flat(self) -> np.ndarray:
        """The flat observation vector (3 * 80 * 80 + 2,) float32: image, then sub-goal."""
        return np.concatenate([self.image().ravel(), self.goal]).astype(np.float32, copy=False)


def drlvo_features(obs: Observation, config: FeatureConfig = DEFAULT) -> DRLVOFeatures:
    """The DRL-VO observation of one navkit Observation."""
    scan = obs.scan
    history = obs.scan_history if len(obs.scan_history) else (scan.ranges,)
    lidar = lidar_rows(history, scan.angle_min, scan.angle_increment, scan.range_max, config)
    peds = pedestrian_grids(obs.tracks.positions, obs.tracks.velocities, config)
    sub = (visible_subgoal(obs, config.subgoal_margin) if config.subgoal == "visible"
           else obs.subgoal)
    return DRLVOFeatures(lidar, peds, subgoal_feature(sub, config))


def flat_from_parts(lidar: np.ndarray, peds: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Batch version of :meth:`DRLVOFeatures.flat`: lidar (B, 20, 80), peds (B, 2, 80, 80),
    goal (B, 2) -> (B, 19202) float32."""
    b = lidar.shape[0]
    n = peds.shape[-1]
    out = np.empty((b, CHANNELS * n * n + 2), dtype=np.float32)
    img = out[:, :CHANNELS * n * n].reshape(b, CHANNELS, n, n)
    rows = lidar.shape[1]
    for k in range(0, n, rows):
        img[:, 0, k:k + rows] = lidar[:, :min(rows, n - k)]
    img[:, 1:] = peds
    out[:, -2:] = goal
    return out


__all__ = ["CHANNELS", "DEFAULT", "DRLVOFeatures", "FLAT_SIZE", "FeatureConfig", "IMAGE_SIZE",
           "beam_window", "clean_ranges", "drlvo_features", "flat_from_parts", "lidar_rows",
           "pedestrian_cells", "pedestrian_grids", "pool_sectors", "subgoal_feature",
           "tile_lidar", "visible_subgoal"]
