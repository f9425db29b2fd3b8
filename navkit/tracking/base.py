"""The tracker interface, the registry of trackers by name, and what every tracker shares.

A :class:`Tracker` turns one frame of :class:`~navkit.sensors.detector.Detections` at a time
into :class:`~navkit.contract.Tracks` in the odometry frame: ``reset()``, then
``update(detections, t)`` once per frame, ``t`` [s] being the time the tracks are wanted
for. Before a tracker sees a frame, detections with a non-finite position are dropped and
counted, and measurement covariances that are not finite, not symmetric or not positive
definite are repaired (:func:`repair_covariances`).

The MHT and GNN trackers share one filter (:mod:`navkit.tracking.kalman`) and one set of
track rules, :class:`TrackScorer`: the track score is the log-likelihood ratio of "target"
against "false alarms" accumulated over the track's measurements (Blackman & Popoli,
"Design and Analysis of Modern Tracking Systems", 1999, ch. 6; Blackman 2004, "Multiple
hypothesis tracking for multiple target tracking", IEEE AES Magazine 19(1), sec. III):

* birth from one measurement: ``log(beta_NT / beta_FA)``;
* a measurement with Gaussian likelihood ``g``: ``+ log(P_D g / beta_FA)``;
* a miss: ``+ log(1 - P_D)``, with ``P_D = p_detect`` inside the sensor footprint and 0
  outside (a target out of view coasts without penalty);

where ``beta_FA`` and ``beta_NT`` are the false-alarm and new-target densities [1/m^2 per
frame]. A tentative track is confirmed once its score reaches ``confirm_score``; a track is
deleted when its score falls ``tentative_drop`` (tentative) or ``confirmed_drop``
(confirmed) below its peak (the score-drop rule of Blackman 2004), when it has gone
``max_coast`` seconds without a measurement, or when its position standard deviation
exceeds ``max_position_std``.
"""

from __future__ import annotations

import difflib
import importlib
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.stats import chi2

from navkit.contract import Tracks
from navkit.sensors.detector import Detections
from navkit.tracking import kalman


class BaseTrackerConfig(BaseModel):
    """Input handling common to every tracker."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    min_measurement_std: float = Field(
        0.01, gt=0, description="smallest standard deviation a measurement covariance may "
                                "have; smaller eigenvalues are raised to it [m]")
    fallback_measurement_std: float = Field(
        0.3, gt=0, description="isotropic standard deviation used for a measurement whose "
                               "covariance is not finite [m]")


class TrackerConfig(BaseTrackerConfig):
    """Filter and track rules of the LLR-scored trackers (MHT, GNN)."""

    accel_var: float = Field(1.0, gt=0, description="white-noise acceleration variance of the "
                                                    "constant-velocity model [(m/s^2)^2]")
    init_speed_std: float = Field(1.0, gt=0, description="velocity standard deviation of a "
                                                         "new track, per axis [m/s]")
    p_detect: float = Field(0.7, gt=0, lt=1, description="detection probability inside the "
                                                          "sensor footprint")
    clutter_density: float = Field(2e-3, gt=0, description="false-alarm density beta_FA "
                                                           "[1/m^2 per frame]")
    new_track_density: float = Field(2e-4, gt=0, description="new-target density beta_NT "
                                                             "[1/m^2 per frame]")
    gate_probability: float = Field(0.999, gt=0, lt=1, description="probability that the "
                                    "true measurement falls inside the chi-square gate")
    confirm_score: float = Field(6.0, description="score at which a tentative track is "
                                                  "confirmed [LLR]")
    tentative_drop: float = Field(4.0, gt=0, description="a tentative track is deleted this "
                                                         "far below its peak score [LLR]")
    confirmed_drop: float = Field(40.0, gt=0, description="a confirmed track is deleted this "
                                                          "far below its peak score [LLR]")
    max_coast: float = Field(3.0, gt=0, description="a track is deleted after this long "
                                                    "without a measurement [s]")
    max_position_std: float = Field(1.5, gt=0, description="a track is deleted when its "
                                    "position standard deviation exceeds this [m]")


@dataclass
class TrackerStats:
    """What the input checks did since the last reset."""

    frames: int = 0
    rejected_detections: int = 0
    repaired_covariances: int = 0


def repair_covariances(cov: np.ndarray, min_var: float,
                       fallback_var: float) -> tuple[np.ndarray, np.ndarray]:
    """Make every 2x2 covariance (M, 2, 2) symmetric positive definite.

    Non-finite matrices become ``fallback_var * I``; the others are symmetrised and their
    eigenvalues raised to at least ``min_var`` [m^2]. Returns the repaired covariances and a
    (M,) mask of the invalid ones (not finite, not symmetric or not positive definite);
    raising a small positive eigenvalue to the floor is not counted.
    """
    cov = np.array(cov, dtype=float).reshape(-1, 2, 2)
    bad = ~np.isfinite(cov).all(axis=(1, 2))
    cov[bad] = fallback_var * np.eye(2)
    a, c = cov[:, 0, 0], cov[:, 1, 1]
    b = 0.5 * (cov[:, 0, 1] + cov[:, 1, 0])
    asym = np.abs(cov[:, 0, 1] - cov[:, 1, 0]) > 1e-12 * (np.abs(a) + np.abs(c) + 1.0)
    mid = 0.5 * (a + c)
    rad = np.hypot(0.5 * (a - c), b)
    lo, hi = mid - rad, mid + rad
    small = lo < min_var
    fixed = bad | asym | (lo <= 0.0)
    if small.any():
        phi = 0.5 * np.arctan2(2.0 * b[small], (a - c)[small])
        cs, sn = np.cos(phi), np.sin(phi)
        l1 = np.maximum(hi[small], min_var)
        l2 = np.maximum(lo[small], min_var)
        cov[small, 0, 0] = l1 * cs * cs + l2 * sn * sn
        cov[small, 1, 1] = l1 * sn * sn + l2 * cs * cs
        b = b.copy()
        b[small] = (l1 - l2) * cs * sn
    cov[:, 0, 1] = cov[:, 1, 0] = b
    return cov, fixed


class TrackScorer:
    """Log-likelihood-ratio track scores and the confirm/delete rules (see module docstring)."""

    def __init__(self, config: TrackerConfig):
        self.config = config
        self.log_clutter = math.log(config.clutter_density)
        self.birth = math.log(config.new_track_density) - self.log_clutter
        self.gate_threshold = float(chi2.ppf(config.gate_probability, df=2))

    def detection_probability(self, det: Detections, positions: np.ndarray) -> np.ndarray:
        """P_D (L,) of targets at ``positions`` (L, 2): ``p_detect`` inside the footprint."""
        return np.where(det.covers(positions), self.config.p_detect, 0.0)

    @staticmethod
    def miss(pd: np.ndarray) -> np.ndarray:
        """Score increment of a missed detection (L,)."""
        return np.log1p(-pd)

    def hit(self, loglik: np.ndarray) -> np.ndarray:
        """Score increments (L, M) of measurement j updating target l (``-inf`` outside gates).

        Uses ``p_detect`` even for a target predicted just outside the footprint: a
        measurement inside its gate shows that it was seen.
        """
        return math.log(self.config.p_detect) - self.log_clutter + loglik

    def deleted(self, score: np.ndarray, peak: np.ndarray, confirmed: np.ndarray,
                last_hit: np.ndarray, t: float, P: np.ndarray) -> np.ndarray:
        """Mask (L,) of tracks the rules delete at time ``t`` [s]."""
        c = self.config
        drop = np.where(confirmed, c.confirmed_drop, c.tentative_drop)
        pos_var = np.maximum(P[:, 0, 0], P[:, 1, 1])
        return ((score < peak - drop) | (t - last_hit > c.max_coast)
                | (pos_var > c.max_position_std ** 2) | ~np.isfinite(score))


def make_tracks(ids: np.ndarray, x: np.ndarray, P: np.ndarray, ages: np.ndarray,
                dt: float, accel_var: float) -> Tracks:
    """Tracks from filter states, predicted ``dt`` [s] ahead (for detections that came late)."""
    if dt > 0.0:
        x, P = kalman.predict(x, P, dt, accel_var)
    return Tracks(np.asarray(ids, dtype=np.int64), x[:, :2].copy(), x[:, 2:].copy(),
                  P.copy(), np.asarray(ages, dtype=float))


class Tracker(ABC):
    """A multi-target tracker. Subclasses implement :meth:`_reset` and :meth:`_update`.

    ``needs_truth`` trackers (ground truth) also get the true pedestrians through
    ``set_truth`` before each ``update``.
    """

    name: ClassVar[str]
    config_class: ClassVar[type[BaseTrackerConfig]] = BaseTrackerConfig
    needs_truth: ClassVar[bool] = False

    def __init__(self, config: BaseTrackerConfig | None = None, **overrides: Any):
        if config is None:
            config = self.config_class(**overrides)
        elif overrides:
            config = self.config_class(**{**config.model_dump(), **overrides})
        self.config = config
        self.stats = TrackerStats()
        self.reset()

    def reset(self) -> None:
        """Forget every track and the input statistics."""
        self.stats = TrackerStats()
        self._reset()

    def update(self, detections: Detections, t: float) -> Tracks:
        """Process one frame; returns the confirmed tracks at time ``t`` [s], odometry frame."""
        det = self._sanitize(detections, float(t))
        self.stats.frames += 1
        return self._update(det, float(t))

    def _sanitize(self, det: Detections, t: float) -> Detections:
        pos = np.asarray(det.positions, dtype=float).reshape(-1, 2)
        ok = np.isfinite(pos).all(axis=1)
        self.stats.rejected_detections += int((~ok).sum())
        cfg = self.config
        cov, fixed = repair_covariances(np.asarray(det.covariances)[ok],
                                        cfg.min_measurement_std ** 2,
                                        cfg.fallback_measurement_std ** 2)
        self.stats.repaired_covariances += int(fixed.sum())
        time = float(det.time) if math.isfinite(det.time) else t
        pose = np.asarray(det.sensor_pose, dtype=float)
        if not np.isfinite(pose).all():
            pose = np.zeros(3)
        return Detections(np.ascontiguousarray(pos[ok]), np.ascontiguousarray(cov),
                          np.asarray(det.truth_ids)[ok], time, pose, det.fov, det.range_min,
                          det.range_max)

    @abstractmethod
    def _reset(self) -> None:
        """Clear the tracker's state."""

    @abstractmethod
    def _update(self, det: Detections, t: float) -> Tracks:
        """Process clean detections; return confirmed tracks at ``t``."""


class UnknownTrackerError(ValueError):
    """A tracker name that is not registered."""


#: Registered trackers: name -> (module, class). Modules load on first use.
_REGISTRY: dict[str, tuple[str, str]] = {
    "mht": ("navkit.tracking.mht", "MHTTracker"),
    "gnn": ("navkit.tracking.gnn", "GNNTracker"),
    "ground-truth": ("navkit.tracking.ground_truth", "GroundTruthTracker"),
}


def tracker_names() -> list[str]:
    """Names of the registered trackers, sorted."""
    return sorted(_REGISTRY)


def tracker_class(name: str) -> type[Tracker]:
    """The tracker class registered as ``name``; unknown names raise with a suggestion."""
    if name not in _REGISTRY:
        close = difflib.get_close_matches(name, list(_REGISTRY), n=1, cutoff=0.5)
        hint = f" Did you mean '{close[0]}'?" if close else ""
        raise UnknownTrackerError(
            f"unknown tracker '{name}'.{hint} Known trackers: {', '.join(tracker_names())}.")
    module, cls = _REGISTRY[name]
    return getattr(importlib.import_module(module), cls)


def make_tracker(name: str, **overrides: Any) -> Tracker:
    """A new tracker by registered name, its configuration fields overridden by keyword."""
    return tracker_class(name)(**overrides)
