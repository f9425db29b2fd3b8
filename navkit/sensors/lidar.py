"""Simulated planar lidar: ray casting against walls, obstacles and pedestrians, with noise.

Defaults are the Hokuyo UTM-30LX of DRL-VO's Turtlebot (1080 beams over 270 deg, 0.1-30 m);
the Jackal profile uses a UTM-10LX (720 beams, 270 deg, 10 m; :data:`navkit.contract.JACKAL_LIDAR`).
A beam returns ``inf`` when nothing lies within range, when the hit is closer than the minimum
range, or when it drops out.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navkit.geometry import cast_scan
from navkit.scenario import LidarConfig


class Lidar:
    """Casts one scan from a pose; beam 0 at ``angle_min`` in the sensor (robot) frame."""

    def __init__(self, config: LidarConfig):
        self.config = config
        self.fov = math.radians(config.fov_deg)
        self.angle_min = -0.5 * self.fov
        self.angle_increment = self.fov / (config.beams - 1) if config.beams > 1 else 0.0
        self._no_noise = np.zeros(config.beams)

    def scan(self, pose: np.ndarray, segments: np.ndarray, circles: np.ndarray,
             rng: np.random.Generator) -> np.ndarray:
        """Ranges (beams,) [m] from ``pose`` (x, y, theta) against segments and circles."""
        c = self.config
        ranges = cast_scan(float(pose[0]), float(pose[1]), float(pose[2]), self.fov, c.beams,
                           c.range_max, segments, circles)
        noise = rng.standard_normal(c.beams) if c.noise_std > 0.0 else self._no_noise
        if c.dropout > 0.0:
            ranges[rng.random(c.beams) < c.dropout] = math.inf
        _finish(ranges, noise, c.noise_std, c.range_min, c.range_max)
        return ranges


@njit(cache=True)
def _finish(ranges: np.ndarray, noise: np.ndarray, std: float, rmin: float, rmax: float) -> None:
    """Add range noise [m] and drop returns outside [rmin, rmax], in place."""
    for k in range(ranges.shape[0]):
        r = ranges[k] + std * noise[k]
        ranges[k] = r if rmin <= r <= rmax else math.inf
