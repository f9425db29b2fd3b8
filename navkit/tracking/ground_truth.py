"""Ground-truth "tracker": the true pedestrians, optionally blurred with Gaussian noise.

The upper bound against which the real trackers are compared, and the perception mode
"ground truth" of the planners. It ignores the detections except for their sensor pose
(for the optional range limit); the true pedestrians arrive through :meth:`set_truth`
before each :meth:`update`, in the odometry frame.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from navkit.contract import Tracks
from navkit.sensors.detector import Detections
from navkit.tracking.base import BaseTrackerConfig, Tracker


class GroundTruthConfig(BaseTrackerConfig):
    """Noise and range of the ground-truth tracker."""

    position_std: float = Field(0.0, ge=0, description="Gaussian noise added to each "
                                                       "position, per axis [m]")
    velocity_std: float = Field(0.0, ge=0, description="Gaussian noise added to each "
                                                       "velocity, per axis [m/s]")
    range_limit: float | None = Field(None, gt=0, description="only pedestrians within this "
                                      "distance of the sensor [m]; None: all")
    seed: int = Field(0, ge=0, description="seed of the noise stream (restarted by reset)")


class GroundTruthTracker(Tracker):
    """Returns the true pedestrians with their true ids (see :class:`GroundTruthConfig`).

    The reported covariance is diagonal with the noise variances, floored at
    ``min_measurement_std`` so that it stays positive definite.
    """

    name = "ground-truth"
    config_class = GroundTruthConfig
    needs_truth = True

    def _reset(self) -> None:
        self._rng = np.random.default_rng(self.config.seed)
        self._ids = np.zeros(0, dtype=np.int64)
        self._pos = np.zeros((0, 2))
        self._vel = np.zeros((0, 2))
        self._first_seen: dict[int, float] = {}

    def set_truth(self, ids: np.ndarray, positions: np.ndarray,
                  velocities: np.ndarray) -> None:
        """The true pedestrians of the coming frame: ids (N,), positions (N, 2) [m] and
        velocities (N, 2) [m/s] in the odometry frame."""
        self._ids = np.asarray(ids, dtype=np.int64).copy()
        self._pos = np.asarray(positions, dtype=float).reshape(-1, 2).copy()
        self._vel = np.asarray(velocities, dtype=float).reshape(-1, 2).copy()

    def _update(self, det: Detections, t: float) -> Tracks:
        c = self.config
        keep = np.ones(self._ids.shape[0], dtype=bool)
        if c.range_limit is not None:
            d = self._pos - det.sensor_pose[:2]
            keep = np.hypot(d[:, 0], d[:, 1]) <= c.range_limit
        ids, pos, vel = self._ids[keep], self._pos[keep], self._vel[keep]
        n = ids.shape[0]
        if c.position_std > 0:
            pos = pos + c.position_std * self._rng.standard_normal((n, 2))
        if c.velocity_std > 0:
            vel = vel + c.velocity_std * self._rng.standard_normal((n, 2))
        for i in ids.tolist():
            self._first_seen.setdefault(i, t)
        ages = np.array([t - self._first_seen[i] for i in ids.tolist()], dtype=float)
        pv = max(c.position_std, c.min_measurement_std) ** 2
        vv = max(c.velocity_std, c.min_measurement_std) ** 2
        cov = np.zeros((n, 4, 4))
        cov[:, 0, 0] = cov[:, 1, 1] = pv
        cov[:, 2, 2] = cov[:, 3, 3] = vv
        return Tracks(ids, pos, vel, cov, ages)
