"""Tracking metrics, accumulated frame by frame: CLEAR MOT, OSPA, velocity RMSE.

* CLEAR MOT (K. Bernardin & R. Stiefelhagen, "Evaluating multiple object tracking
  performance: the CLEAR MOT metrics", EURASIP J. Image and Video Processing, 2008). Each
  frame, a ground-truth object keeps its hypothesis of the previous frame while both exist
  and lie closer than the threshold; the remaining objects and hypotheses are matched by
  minimum total distance (Hungarian algorithm) among pairs closer than the threshold. A
  match that gives an object another hypothesis than the one it was last matched to is an
  identity switch. ``MOTP`` is the mean distance [m] of the matches, ``MOTA = 1 - (misses +
  false positives + switches) / ground-truth objects``.
* Fragmentations (Y. Li, C. Huang & R. Nevatia, "Learning to associate: HybridBoosted
  multi-target tracker for crowded scene", CVPR 2009): how often a ground-truth trajectory
  is interrupted, counted when an object matched in the previous frame is present but
  unmatched in this one.
* OSPA (D. Schuhmacher, B.-T. Vo & B.-N. Vo, "A consistent metric for performance
  evaluation of multi-object filters", IEEE Trans. Signal Processing 56(8), 2008): per
  frame, with cut-off ``c`` [m] and order ``p``,
  ``(1/n (min_pi sum_i min(c, d(x_i, y_pi(i)))^p + c^p (n - m)))^(1/p)`` for ``m <= n``
  points; 0 when both sets are empty. Reported as the mean over frames.
* Velocity RMSE [m/s] over all CLEAR MOT matches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distances (len(a), len(b)) between point sets (·, 2) [m]."""
    return np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])


def gated_assignment(a: np.ndarray, b: np.ndarray, gate: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The one-to-one pairing of point sets ``a`` (m, 2) and ``b`` (n, 2) [m] with the least
    total distance (Hungarian method), keeping only pairs closer than ``gate`` [m]: (rows of
    ``a``, rows of ``b``), in the order of ``a``'s rows."""
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    dist = _distances(a, b)
    r, c = linear_sum_assignment(np.where(dist < gate, dist, 1e6 * max(gate, 1.0)))
    keep = dist[r, c] < gate
    return r[keep].astype(np.int64), c[keep].astype(np.int64)


def ospa(x: np.ndarray, y: np.ndarray, cutoff: float = 1.0, order: float = 1.0) -> float:
    """OSPA distance [m] between point sets x (m, 2) and y (n, 2) (Schuhmacher et al. 2008)."""
    if cutoff <= 0 or order < 1:
        raise ValueError("OSPA needs cutoff > 0 and order >= 1")
    x = np.asarray(x, dtype=float).reshape(-1, 2)
    y = np.asarray(y, dtype=float).reshape(-1, 2)
    if len(x) > len(y):
        x, y = y, x
    m, n = len(x), len(y)
    if n == 0:
        return 0.0
    total = cutoff ** order * (n - m)
    if m:
        cost = np.minimum(_distances(x, y), cutoff) ** order
        r, c = linear_sum_assignment(cost)
        total += float(cost[r, c].sum())
    return (total / n) ** (1.0 / order)


@dataclass
class ClearMot:
    """CLEAR MOT accumulator (Bernardin & Stiefelhagen 2008); ``threshold`` [m]."""

    threshold: float = 1.0
    gt_count: int = 0
    matches: int = 0
    misses: int = 0
    false_positives: int = 0
    id_switches: int = 0
    fragmentations: int = 0
    distance_sum: float = 0.0
    _current: dict[int, int] = field(default_factory=dict)
    _last_match: dict[int, int] = field(default_factory=dict)

    def update(self, gt_ids: np.ndarray, gt_pos: np.ndarray, tr_ids: np.ndarray,
               tr_pos: np.ndarray) -> list[tuple[int, int]]:
        """Add one frame; returns the matches as (gt row, track row) pairs."""
        gt_ids = [int(i) for i in np.asarray(gt_ids).ravel()]
        tr_ids = [int(i) for i in np.asarray(tr_ids).ravel()]
        gt_pos = np.asarray(gt_pos, dtype=float).reshape(-1, 2)
        tr_pos = np.asarray(tr_pos, dtype=float).reshape(-1, 2)
        dist = _distances(gt_pos, tr_pos)
        gt_row = {o: i for i, o in enumerate(gt_ids)}
        tr_row = {h: j for j, h in enumerate(tr_ids)}
        pairs: list[tuple[int, int]] = []
        used_gt, used_tr = set(), set()
        for o, h in self._current.items():
            i, j = gt_row.get(o), tr_row.get(h)
            if i is not None and j is not None and dist[i, j] < self.threshold:
                pairs.append((i, j))
                used_gt.add(i)
                used_tr.add(j)
        free_gt = [i for i in range(len(gt_ids)) if i not in used_gt]
        free_tr = [j for j in range(len(tr_ids)) if j not in used_tr]
        if free_gt and free_tr:
            sub = dist[np.ix_(free_gt, free_tr)]
            big = 1e6 * self.threshold
            r, c = linear_sum_assignment(np.where(sub < self.threshold, sub, big))
            for a, b in zip(r.tolist(), c.tolist(), strict=True):
                if sub[a, b] < self.threshold:
                    i, j = free_gt[a], free_tr[b]
                    o, h = gt_ids[i], tr_ids[j]
                    last = self._last_match.get(o)
                    if last is not None and last != h:
                        self.id_switches += 1
                    pairs.append((i, j))
        matched_gt = {gt_ids[i] for i, _ in pairs}
        self.fragmentations += sum(1 for o in self._current
                                   if o in gt_row and o not in matched_gt)
        self._current = {gt_ids[i]: tr_ids[j] for i, j in pairs}
        self._last_match.update(self._current)
        self.gt_count += len(gt_ids)
        self.matches += len(pairs)
        self.misses += len(gt_ids) - len(pairs)
        self.false_positives += len(tr_ids) - len(pairs)
        self.distance_sum += float(sum(dist[i, j] for i, j in pairs))
        return pairs

    @property
    def mota(self) -> float:
        """Multiple object tracking accuracy (1 when there was nothing to track and nothing
        was reported; nan when there was nothing to track but false positives)."""
        if self.gt_count == 0:
            return 1.0 if self.false_positives == 0 else math.nan
        return 1.0 - (self.misses + self.false_positives + self.id_switches) / self.gt_count

    @property
    def motp(self) -> float:
        """Multiple object tracking precision: mean match distance [m] (nan without matches)."""
        return self.distance_sum / self.matches if self.matches else math.nan


@dataclass
class TrackingMetrics:
    """CLEAR MOT, OSPA and velocity RMSE over a run, fed one frame at a time.

    ``match_threshold`` [m] for CLEAR MOT; ``ospa_cutoff`` [m] and ``ospa_order`` for OSPA.
    """

    match_threshold: float = 1.0
    ospa_cutoff: float = 1.0
    ospa_order: float = 1.0
    frames: int = 0
    ospa_sum: float = 0.0
    velocity_sq_sum: float = 0.0
    clear: ClearMot = field(init=False)

    def __post_init__(self) -> None:
        self.clear = ClearMot(self.match_threshold)

    def update(self, gt_ids: np.ndarray, gt_pos: np.ndarray, gt_vel: np.ndarray,
               tr_ids: np.ndarray, tr_pos: np.ndarray, tr_vel: np.ndarray) -> None:
        """Add one frame of ground truth and tracks (positions [m], velocities [m/s])."""
        gt_vel = np.asarray(gt_vel, dtype=float).reshape(-1, 2)
        tr_vel = np.asarray(tr_vel, dtype=float).reshape(-1, 2)
        pairs = self.clear.update(gt_ids, gt_pos, tr_ids, tr_pos)
        for i, j in pairs:
            self.velocity_sq_sum += float(((tr_vel[j] - gt_vel[i]) ** 2).sum())
        self.ospa_sum += ospa(gt_pos, tr_pos, self.ospa_cutoff, self.ospa_order)
        self.frames += 1

    def summary(self) -> dict[str, float | int]:
        """The metrics so far: mota, motp [m], id_switches, fragmentations, misses,
        false_positives, matches, gt_count, ospa [m] (mean per frame), velocity_rmse [m/s]."""
        c = self.clear
        return {
            "mota": c.mota,
            "motp": c.motp,
            "id_switches": c.id_switches,
            "fragmentations": c.fragmentations,
            "misses": c.misses,
            "false_positives": c.false_positives,
            "matches": c.matches,
            "gt_count": c.gt_count,
            "ospa": self.ospa_sum / self.frames if self.frames else 0.0,
            "velocity_rmse": (math.sqrt(self.velocity_sq_sum / c.matches) if c.matches
                              else math.nan),
        }
