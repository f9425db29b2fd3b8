"""How much of rvo's perception gap lies outside the observation's sector (session 25).

``navkit eval -p 'docs/experiments-s25/sector_rvo.py:SectorRVO[sector_deg=90]'
--perception ground-truth --world lobby --peds 35 --seed 20000000 --trials 12 --workers 2``.
rvo at its defaults, given only the true pedestrians whose bearing from the robot's heading
is within +-``sector_deg`` degrees and whose distance is within ``sector_range`` metres:
45 is the camera's 90 deg field of view, 90 the front 180 deg of lidar that the DRL-VO
observation reads, 180 every pedestrian (the same legs as plain ``rvo``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydantic import Field

from navkit.contract import Tracks
from navkit.planners.rvo import RVOPlanner


class SectorRVO(RVOPlanner, name="rvo-sector"):
    """rvo reading only the tracks inside a sector ahead of the robot."""

    class Params(RVOPlanner.Params):
        sector_deg: float = Field(180.0, gt=0, le=180, description="half-width of the sector "
                                  "of bearings whose tracks rvo reads [deg]")
        sector_range: float = Field(1e9, gt=0, description="tracks farther than this are "
                                    "dropped [m]")

    def act(self, obs):
        t = obs.tracks
        p = np.asarray(t.positions, dtype=float).reshape(-1, 2)
        ahead = np.abs(np.arctan2(p[:, 1], p[:, 0])) <= math.radians(self.params.sector_deg)
        keep = ahead & (np.hypot(p[:, 0], p[:, 1]) <= self.params.sector_range)
        tracks = Tracks(t.ids[keep], t.positions[keep], t.velocities[keep],
                        t.covariances[keep], t.ages[keep])
        return super().act(dataclasses.replace(obs, tracks=tracks))
