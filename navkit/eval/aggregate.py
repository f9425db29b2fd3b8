"""Aggregate metrics of a run: one row per configuration, with 95% intervals.

Which legs enter which metric (``n`` legs counted; ``aborted`` legs never count):

- rates over all counted legs, Wilson intervals: ``success_rate`` (the paper's success rate:
  goals reached without collision), ``collision_rate`` (split ``collision_ped_rate`` /
  ``collision_static_rate`` by the first contact's kind; ``collision_struck_rate``: the
  pedestrian contacts in which the pedestrian walked into a robot that was not closing on
  it, :func:`~navkit.eval.outcomes.contact_geometry`), ``timeout_rate``,
  ``error_rate``
  and ``errors`` (the number of legs that ended in error: a planner that raised, returned no
  command, ran past its wall-clock limit or could not load its data);
- the paper's averages over the *successful* legs, bootstrap intervals: ``avg_time_s``,
  ``avg_length_m`` (driven path length), ``avg_speed_mps`` (mean of the legs' length / time);
  comfort over the successful legs too: ``path_irregularity_radpm``, ``linear_jerk_mps3``,
  ``angular_jerk_radps3`` (means of the leg values);
- safety over all counted legs: ``min_ped_dist_m`` (mean over legs of the leg's smallest
  body clearance to a pedestrian), ``min_ped_dist_overall_m`` (the smallest of all),
  ``time_intimate_s`` and ``time_personal_s`` (mean per leg), ``min_ttc_s`` (mean of the
  legs' smallest time to collision);
- compute: ``decision_ms_mean`` and ``decision_ms_p99`` over every decision of the run;
- tracking (MHT/GNN perception only): ``track_mota``, ``track_motp_m``, ``track_ospa_m``
  (means over legs) and ``track_id_switches`` (total).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from navkit.eval.stats import bootstrap_interval, wilson_interval

COUNTED = ("success", "collision", "timeout", "error")


def _ended_by(kind: str) -> Callable[[Mapping[str, Any]], bool]:
    """Whether a leg ended on a contact of ``kind`` ('pedestrian' or 'static')."""
    return lambda leg: leg["outcome"] == "collision" and leg.get("collision_kind") == kind


#: rate metric -> whether a counted leg counts towards it; the rates of :func:`aggregate`
#: and of the paired comparison (:mod:`navkit.eval.compare`)
LEG_RATES: dict[str, Callable[[Mapping[str, Any]], bool]] = {
    "success_rate": lambda leg: leg["outcome"] == "success",
    "collision_rate": lambda leg: leg["outcome"] == "collision",
    "collision_ped_rate": _ended_by("pedestrian"),
    "collision_static_rate": _ended_by("static"),
    "collision_struck_rate": lambda leg: (_ended_by("pedestrian")(leg)
                                          and bool(leg.get("collision_struck"))),
    "timeout_rate": lambda leg: leg["outcome"] == "timeout",
}


def _values(legs: Iterable[Mapping[str, Any]], key: str) -> np.ndarray:
    vals = [leg.get(key) for leg in legs]
    return np.array([float(v) for v in vals if v is not None and math.isfinite(float(v))])


def _mean(x: np.ndarray) -> float | None:
    return float(x.mean()) if x.size else None


def _r(x: float | None, nd: int = 4) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), nd)


def aggregate(legs: Sequence[Mapping[str, Any]], decision_ms: np.ndarray | None = None,
              confidence: float = 0.95) -> dict[str, Any]:
    """The aggregate metrics (see the module docstring) of a run's legs.

    ``decision_ms``: every decision time of the run [ms]; without it the legs' means are
    weighted by their decision counts and the p99 is the largest leg p99.
    """
    counted = [leg for leg in legs if leg.get("outcome") in COUNTED]
    n = len(counted)
    out: dict[str, Any] = {"legs": n}

    def rate(name: str, k: int) -> None:
        lo, hi = wilson_interval(k, n, confidence)
        out[f"{name}_rate"] = _r(k / n) if n else None
        out[f"{name}_ci_low"] = _r(lo) if n else None
        out[f"{name}_ci_high"] = _r(hi) if n else None

    outcomes = [leg["outcome"] for leg in counted]
    rate("success", outcomes.count("success"))
    rate("collision", outcomes.count("collision"))
    for name in ("collision_ped_rate", "collision_static_rate", "collision_struck_rate"):
        out[name] = _r(sum(map(LEG_RATES[name], counted)) / n) if n else None
    rate("timeout", outcomes.count("timeout"))
    out["error_rate"] = _r(outcomes.count("error") / n) if n else None
    out["errors"] = outcomes.count("error")

    good = [leg for leg in counted if leg["outcome"] == "success"]

    def mean(name: str, key: str, pool: Sequence[Mapping[str, Any]], ci: bool = True,
             nd: int = 4) -> None:
        x = _values(pool, key)
        out[name] = _r(_mean(x), nd)
        if ci:
            lo, hi = bootstrap_interval(x, confidence) if x.size else (math.nan, math.nan)
            out[f"{name}_ci_low"] = _r(lo, nd)
            out[f"{name}_ci_high"] = _r(hi, nd)

    mean("avg_time_s", "time_s", good)
    mean("avg_length_m", "path_length_m", good)
    mean("avg_speed_mps", "avg_speed_mps", good)
    mean("min_ped_dist_m", "min_ped_dist_m", counted)
    clear = _values(counted, "min_ped_dist_m")
    out["min_ped_dist_overall_m"] = _r(float(clear.min())) if clear.size else None
    mean("time_intimate_s", "time_intimate_s", counted, ci=False)
    mean("time_personal_s", "time_personal_s", counted, ci=False)
    mean("min_ttc_s", "min_ttc_s", counted, ci=False)
    mean("path_irregularity_radpm", "path_irregularity_radpm", good, ci=False)
    mean("linear_jerk_mps3", "linear_jerk_mps3", good, ci=False)
    mean("angular_jerk_radps3", "angular_jerk_radps3", good, ci=False)

    if decision_ms is not None:
        d = np.asarray(decision_ms, dtype=float)
        d = d[np.isfinite(d)]
        out["decision_ms_mean"] = _r(float(d.mean()), 4) if d.size else None
        out["decision_ms_p99"] = _r(float(np.percentile(d, 99)), 4) if d.size else None
    else:
        m = [(leg.get("decision_ms_mean"), leg.get("decisions") or 0) for leg in counted
             if leg.get("decision_ms_mean") is not None]
        total = sum(c for _, c in m)
        out["decision_ms_mean"] = _r(sum(a * c for a, c in m) / total) if total else None
        p99 = _values(counted, "decision_ms_p99")
        out["decision_ms_p99"] = _r(float(p99.max())) if p99.size else None
    if any("track_mota" in leg for leg in counted):
        mean("track_mota", "track_mota", counted, ci=False)
        mean("track_motp_m", "track_motp_m", counted, ci=False)
        mean("track_ospa_m", "track_ospa_m", counted, ci=False)
        sw = _values(counted, "track_id_switches")
        out["track_id_switches"] = int(sw.sum()) if sw.size else 0
    return out


__all__ = ["COUNTED", "LEG_RATES", "aggregate"]
