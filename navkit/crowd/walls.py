"""Pedestrians kept out of static geometry.

Pedestrians move in sub-steps shorter than half their radius and are projected out of every
wall and obstacle after each sub-step, so no speed lets them tunnel through a thin wall: from a
valid position a sub-step cannot reach the far side of a segment.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navkit.geometry import closest_point_on_segment
from navkit.world.static_index import cell_range


@njit(cache=True)
def constrain_pedestrians(old_pos: np.ndarray, new_pos: np.ndarray, clearance: np.ndarray,
                          radius: float, origin: np.ndarray, cell: float, ny: int, nx: int,
                          start: np.ndarray, items: np.ndarray, segments: np.ndarray,
                          circles: np.ndarray) -> np.ndarray:
    """Move each pedestrian from ``old_pos`` towards ``new_pos`` without entering geometry.

    Returns the reachable positions (N, 2) [m]: sub-steps of at most 0.45 ``radius``, each
    followed by projection out of any segment or circle closer than ``radius``. ``clearance``
    (N,) is each pedestrian's distance to the geometry at ``old_pos`` (inf when farther than
    the index reach): a pedestrian that cannot reach any geometry this step is moved directly.
    The static geometry comes as the arrays of a :class:`~navkit.world.static_index.StaticIndex`.
    """
    n = old_pos.shape[0]
    out = np.empty_like(new_pos)
    max_sub = 0.45 * radius
    ns = segments.shape[0]
    for i in range(n):
        px = old_pos[i, 0]
        py = old_pos[i, 1]
        dx = new_pos[i, 0] - px
        dy = new_pos[i, 1] - py
        step = math.hypot(dx, dy)
        if clearance[i] - step > radius + 1e-9:
            out[i, 0] = new_pos[i, 0]
            out[i, 1] = new_pos[i, 1]
            continue
        nsub = max(1, int(math.ceil(step / max_sub)))
        sx = dx / nsub
        sy = dy / nsub
        for _ in range(nsub):
            prevx = px
            prevy = py
            px += sx
            py += sy
            for _rep in range(2):
                a, b = cell_range(px, py, origin, cell, ny, nx, start)
                for m in range(a, b):
                    k = items[m]
                    if k < ns:
                        qx, qy = closest_point_on_segment(px, py, segments[k, 0],
                                                          segments[k, 1], segments[k, 2],
                                                          segments[k, 3])
                        ox = px - qx
                        oy = py - qy
                        d = math.hypot(ox, oy)
                        if d < radius:
                            if d < 1e-9:  # exactly on the wall: back to the side we came from
                                ox = prevx - qx
                                oy = prevy - qy
                                d = math.hypot(ox, oy)
                                if d < 1e-12:
                                    continue
                            px = qx + ox / d * radius
                            py = qy + oy / d * radius
                    else:
                        k -= ns
                        ox = px - circles[k, 0]
                        oy = py - circles[k, 1]
                        d = math.hypot(ox, oy)
                        reach = radius + circles[k, 2]
                        if d < reach and d > 1e-12:
                            px = circles[k, 0] + ox / d * reach
                            py = circles[k, 1] + oy / d * reach
        out[i, 0] = px
        out[i, 1] = py
    return out
