"""The BARN Challenge score: per run, per world and overall, with bootstrap intervals.

The ICRA 2022 BARN Challenge (Xiao et al., "Autonomous Ground Navigation in Highly Constrained
Spaces: Lessons Learned From the BARN Challenge at ICRA 2022", IEEE RA Magazine 2022) scores
one run as

    score = success * optimal_time / clip(time, 4 * optimal_time, 8 * optimal_time)

with ``optimal_time`` the length of the world's free reference path driven at the robot's top
speed (the Jackal's 2 m/s) and ``time`` the run's traversal time; a run succeeds when the robot
reaches the goal without a collision within ``BARN_TIMEOUT_S`` = 100 s. A successful run thus
scores between 1/8 (at 8 times the optimal time or slower) and 1/4 (4 times or faster); a
failed run scores 0. A planner's score is the mean over runs: the challenge ran 10 runs in each
of 50 test worlds (DRL-VO 0.2415, first of 11 entries; the DWA baseline about 0.169).

Intervals: the percentile bootstrap (Efron 1979) with a fixed seed. Per world, the runs are
resampled; overall, a two-stage (cluster) bootstrap resamples worlds and then runs within each
resampled world, so that the interval reflects both the spread between worlds and the spread
between runs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

#: Run timeout of the challenge [s].
BARN_TIMEOUT_S = 100.0
#: The Jackal's top speed, which sets the optimal time [m/s].
BARN_TOP_SPEED = 2.0
#: The clip bounds, in multiples of the optimal time.
CLIP_LOW = 4.0
CLIP_HIGH = 8.0
DEFAULT_BOOTSTRAP = 2000
DEFAULT_SEED = 20220523  # the first day of ICRA 2022


def optimal_time(path_length_m: float, top_speed: float = BARN_TOP_SPEED) -> float:
    """The time [s] to drive the reference path's length [m] at ``top_speed`` [m/s]."""
    if path_length_m <= 0 or top_speed <= 0:
        raise ValueError("path length and top speed must be positive")
    return path_length_m / top_speed


def run_score(success: bool, time_s: float, optimal_time_s: float) -> float:
    """One run's score: ``success * T / clip(time, 4 T, 8 T)`` with T = ``optimal_time_s``.

    A run that failed, or that "succeeded" after ``BARN_TIMEOUT_S``, scores 0.
    """
    if optimal_time_s <= 0:
        raise ValueError("the optimal time must be positive [s]")
    if not success or not math.isfinite(time_s) or time_s > BARN_TIMEOUT_S:
        return 0.0
    clipped = min(max(time_s, CLIP_LOW * optimal_time_s), CLIP_HIGH * optimal_time_s)
    return optimal_time_s / clipped


@dataclass(frozen=True)
class BarnRun:
    """One run: the world's name, whether it succeeded, its time [s] and the world's optimal
    time [s]."""

    world: str
    success: bool
    time_s: float
    optimal_time_s: float

    @property
    def score(self) -> float:
        return run_score(self.success, self.time_s, self.optimal_time_s)


@dataclass(frozen=True)
class ScoreSummary:
    """A mean score with its bootstrap interval and the number of runs (and worlds)."""

    mean: float
    low: float
    high: float
    runs: int
    worlds: int
    success_rate: float

    def as_dict(self) -> dict[str, float]:
        return {"barn_score": self.mean, "barn_score_low": self.low,
                "barn_score_high": self.high, "runs": float(self.runs),
                "worlds": float(self.worlds), "success_rate": self.success_rate}


@dataclass(frozen=True)
class BarnScore:
    """The overall score (mean over all runs) and the score of each world."""

    overall: ScoreSummary
    per_world: Mapping[str, ScoreSummary]


def _interval(stats: np.ndarray, confidence: float) -> tuple[float, float]:
    lo, hi = np.quantile(stats, [(1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0])
    return float(lo), float(hi)


def score_runs(runs: Iterable[BarnRun], confidence: float = 0.95,
               n_boot: int = DEFAULT_BOOTSTRAP, seed: int = DEFAULT_SEED) -> BarnScore:
    """Scores of ``runs`` per world and overall (the mean over runs), with intervals.

    With equally many runs per world (the challenge's design) the overall mean is also the
    mean of the world means. Empty input raises ValueError.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError("confidence must lie in (0, 1)")
    by_world: dict[str, list[BarnRun]] = {}
    for r in runs:
        by_world.setdefault(r.world, []).append(r)
    if not by_world:
        raise ValueError("no runs to score")
    rng = np.random.default_rng(seed)
    names = sorted(by_world)
    scores = [np.array([r.score for r in by_world[w]]) for w in names]
    wins = [np.array([r.success for r in by_world[w]], dtype=float) for w in names]
    per_world: dict[str, ScoreSummary] = {}
    for w, s, ok in zip(names, scores, wins, strict=True):
        if len(s) > 1:
            boot = s[rng.integers(0, len(s), size=(n_boot, len(s)))].mean(axis=1)
            lo, hi = _interval(boot, confidence)
        else:
            lo = hi = float(s[0])
        per_world[w] = ScoreSummary(float(s.mean()), lo, hi, len(s), 1, float(ok.mean()))
    all_scores = np.concatenate(scores)
    all_wins = np.concatenate(wins)
    n_w = len(names)
    counts = np.array([len(x) for x in scores])
    m = int(counts.max())
    padded = np.zeros((n_w, m))
    for k, x in enumerate(scores):
        padded[k, :len(x)] = x
    if len(all_scores) > 1:
        picked = rng.integers(0, n_w, size=(n_boot, n_w))  # worlds, with replacement
        n_k = counts[picked]  # (n_boot, n_w) runs of each picked world
        draws = np.floor(rng.random((n_boot, n_w, m)) * n_k[..., None]).astype(np.int64)
        used = np.arange(m)[None, None, :] < n_k[..., None]  # a world's own run count
        vals = padded[picked[..., None], draws] * used
        totals = vals.sum(axis=(1, 2)) / n_k.sum(axis=1)
        lo, hi = _interval(totals, confidence)
    else:
        lo = hi = float(all_scores[0])
    overall = ScoreSummary(float(all_scores.mean()), lo, hi, len(all_scores), n_w,
                           float(all_wins.mean()))
    return BarnScore(overall, per_world)


def world_optimal_time(world: str, top_speed: float = BARN_TOP_SPEED) -> float:
    """The optimal time [s] of a generated BARN world ``barn-<n>``."""
    from navkit.world.barn import barn_world

    return optimal_time(barn_world(world).path_length, top_speed)


__all__ = ["BARN_TIMEOUT_S", "BARN_TOP_SPEED", "BarnRun", "BarnScore", "ScoreSummary",
           "optimal_time", "run_score", "score_runs", "world_optimal_time"]
