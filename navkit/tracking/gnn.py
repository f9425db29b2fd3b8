"""Global nearest neighbour tracker: one best assignment per frame, decided at once.

Each frame the tracks are predicted, gated against the detections (chi-square gate on the
innovation), and the single assignment that maximises the summed track-score gain is
solved as a linear assignment problem (Blackman & Popoli, "Design and Analysis of Modern
Tracking Systems", 1999, sec. 6.4; solved with :func:`scipy.optimize.linear_sum_assignment`).
Assigned tracks are updated, the others coast with a miss, unassigned detections start
tentative tracks. It uses the same constant-velocity filter and the same score, confirm
and delete rules (:class:`navkit.tracking.base.TrackScorer`) as the MHT, so the two differ
only in deferring the decision: GNN is what the MHT becomes with one hypothesis and no
look-back (``n_hypotheses=1, n_scan=0``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import linear_sum_assignment

from navkit.contract import Tracks
from navkit.sensors.detector import Detections
from navkit.tracking import kalman
from navkit.tracking.base import Tracker, TrackerConfig, TrackScorer, make_tracks


def best_assignment(gain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the matching that maximises the sum of ``gain`` (T, M).

    Pairs with ``-inf`` gain are forbidden; a row or column may stay unmatched (worth 0), so
    only pairs with a positive gain are ever matched.
    """
    rows = np.flatnonzero(np.isfinite(gain).any(axis=1))
    cols = np.flatnonzero(np.isfinite(gain).any(axis=0))
    if rows.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    sub = gain[np.ix_(rows, cols)]
    # Detections are rows of the LAP; each may take a track column or its own "unmatched"
    # column at cost 0.
    n_det, n_trk = cols.size, rows.size
    cost = np.full((n_det, n_trk + n_det), math.inf)
    cost[:, :n_trk] = np.where(sub.T > 0.0, -sub.T, math.inf)
    cost[np.arange(n_det), n_trk + np.arange(n_det)] = 0.0
    r, c = linear_sum_assignment(cost)
    matched = c < n_trk
    return rows[c[matched]], cols[r[matched]]


class GNNTracker(Tracker):
    """Global nearest neighbour data association with LLR track management."""

    name = "gnn"
    config_class = TrackerConfig

    def _reset(self) -> None:
        self.scorer = TrackScorer(self.config)
        self._x = np.zeros((0, 4))
        self._P = np.zeros((0, 4, 4))
        self._ids = np.zeros(0, dtype=np.int64)
        self._score = np.zeros(0)
        self._peak = np.zeros(0)
        self._confirmed = np.zeros(0, dtype=bool)
        self._last_hit = np.zeros(0)
        self._born = np.zeros(0)
        self._time: float | None = None
        self._next_id = 0

    def _update(self, det: Detections, t: float) -> Tracks:
        cfg, sc = self.config, self.scorer
        dt = 0.0 if self._time is None else max(det.time - self._time, 0.0)
        now = det.time if self._time is None else self._time + dt
        self._time = now
        x, P = kalman.predict(self._x, self._P, dt, cfg.accel_var)
        miss = sc.miss(sc.detection_probability(det, x[:, :2]))
        _, ll = kalman.gate(x, P, det.positions, det.covariances, sc.gate_threshold)
        hit = sc.hit(ll)
        trk, mea = best_assignment(hit - miss[:, None] - sc.birth)

        score = self._score + miss
        score[trk] = self._score[trk] + hit[trk, mea]
        x[trk], P[trk] = kalman.update(x[trk], P[trk], det.positions[mea],
                                       det.covariances[mea])
        last_hit = self._last_hit.copy()
        last_hit[trk] = now

        new = np.setdiff1d(np.arange(len(det)), mea)
        bx, bP = kalman.initial_states(det.positions[new], det.covariances[new],
                                       cfg.init_speed_std)
        ids = np.concatenate([self._ids, self._next_id + np.arange(new.size)])
        self._next_id += new.size
        x, P = np.concatenate([x, bx]), np.concatenate([P, bP])
        score = np.concatenate([score, np.full(new.size, sc.birth)])
        peak = np.maximum(np.concatenate([self._peak, np.full(new.size, sc.birth)]), score)
        confirmed = np.concatenate([self._confirmed, np.zeros(new.size, dtype=bool)])
        confirmed |= score >= cfg.confirm_score
        last_hit = np.concatenate([last_hit, np.full(new.size, now)])
        born = np.concatenate([self._born, np.full(new.size, now)])

        keep = ~sc.deleted(score, peak, confirmed, last_hit, now, P)
        self._x, self._P, self._ids = x[keep], P[keep], ids[keep]
        self._score, self._peak, self._confirmed = score[keep], peak[keep], confirmed[keep]
        self._last_hit, self._born = last_hit[keep], born[keep]

        out = self._confirmed
        return make_tracks(self._ids[out], self._x[out], self._P[out],
                           t - self._born[out], t - now, cfg.accel_var)
