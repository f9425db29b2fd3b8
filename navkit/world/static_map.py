"""The static world: walls, polygons, boxes and round obstacles as flat kernel arrays."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from navkit.contract import OccupancyGrid
from navkit.geometry import box_segments, polygon_segments
from navkit.scenario import WorldGeometry


@dataclass(frozen=True)
class StaticMap:
    """Static geometry ready for the kernels of :mod:`navkit.geometry`.

    ``segments`` (S, 4) holds every wall, polygon edge and box edge; ``circles`` (C, 3) the round
    obstacles; ``solid_ids`` (S,) the index of the solid shape (polygon or box) an edge belongs
    to, or -1 for an open wall, so that inside/outside tests work per shape.
    """

    bounds: tuple[float, float, float, float]
    segments: np.ndarray
    circles: np.ndarray
    solid_ids: np.ndarray

    @classmethod
    def from_geometry(cls, geo: WorldGeometry) -> StaticMap:
        segs: list[np.ndarray] = []
        ids: list[np.ndarray] = []
        for wall in geo.walls:
            s = polygon_segments(np.array(wall, dtype=float), closed=False)
            segs.append(s)
            ids.append(np.full(len(s), -1))
        solid = 0
        for poly in geo.polygons:
            s = polygon_segments(np.array(poly, dtype=float), closed=True)
            segs.append(s)
            ids.append(np.full(len(s), solid))
            solid += 1
        for box in geo.boxes:
            s = box_segments(box.center[0], box.center[1], box.size[0], box.size[1], box.angle)
            segs.append(s)
            ids.append(np.full(len(s), solid))
            solid += 1
        segments = np.vstack(segs) if segs else np.zeros((0, 4))
        circles = (np.array([[c.center[0], c.center[1], c.radius] for c in geo.circles])
                   if geo.circles else np.zeros((0, 3)))
        solid_ids = np.concatenate(ids).astype(np.int64) if ids else np.zeros(0, np.int64)
        return cls(tuple(geo.bounds), np.ascontiguousarray(segments, dtype=float),
                   np.ascontiguousarray(circles, dtype=float), solid_ids)

    @property
    def n_solids(self) -> int:
        return int(self.solid_ids.max()) + 1 if self.solid_ids.size else 0

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] from each point (N, 2) to the static geometry.

        Negative inside a solid polygon, box or circle, or outside the bounds.
        """
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        return _signed_clearance(pts, self.segments, self.circles, self.solid_ids,
                                 max(self.n_solids, 1), np.array(self.bounds, dtype=float))

    def is_free(self, points: np.ndarray, margin: float) -> np.ndarray:
        """True where a disc of radius ``margin`` [m] at each point touches nothing."""
        return self.clearance(points) > margin

    def occupancy_grid(self, resolution: float = 0.1) -> OccupancyGrid:
        """The map's clearance field on square cells of ``resolution`` [m] covering the
        bounds (what the global path is planned on)."""
        x0, y0, x1, y1 = self.bounds
        nx = int(math.ceil((x1 - x0) / resolution))
        ny = int(math.ceil((y1 - y0) / resolution))
        xs = x0 + (np.arange(nx) + 0.5) * resolution
        ys = y0 + (np.arange(ny) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys)
        pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
        clear = self.clearance(pts).reshape(ny, nx)
        return OccupancyGrid(clear, (x0, y0), resolution)


@njit(cache=True)
def _signed_clearance(points, segments, circles, solid_ids, n_solids, bounds):
    out = np.empty(points.shape[0])
    parity = np.zeros(n_solids, dtype=np.int64)
    for i in range(points.shape[0]):
        px = points[i, 0]
        py = points[i, 1]
        best = np.inf
        parity[:] = 0
        for k in range(segments.shape[0]):
            x1 = segments[k, 0]
            y1 = segments[k, 1]
            x2 = segments[k, 2]
            y2 = segments[k, 3]
            ex = x2 - x1
            ey = y2 - y1
            ll = ex * ex + ey * ey
            u = ((px - x1) * ex + (py - y1) * ey) / ll if ll > 0.0 else 0.0
            u = min(1.0, max(0.0, u))
            d = np.hypot(px - x1 - u * ex, py - y1 - u * ey)
            if d < best:
                best = d
            sid = solid_ids[k]
            if sid >= 0 and ((y1 > py) != (y2 > py)):
                xc = x1 + (py - y1) * ex / ey
                if xc > px:
                    parity[sid] ^= 1
        inside = False
        for s in range(n_solids):
            if parity[s] == 1:
                inside = True
        for k in range(circles.shape[0]):
            d = np.hypot(px - circles[k, 0], py - circles[k, 1]) - circles[k, 2]
            if d < 0.0:
                inside = True
                d = -d
            if d < best:
                best = d
        if px < bounds[0] or px > bounds[2] or py < bounds[1] or py > bounds[3]:
            inside = True
        out[i] = -best if inside else best
    return out
