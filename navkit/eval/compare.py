"""Paired comparison of two stored runs (``navkit compare RUN_A RUN_B``).

Legs are paired by (trial, leg): with the same world, crowd size, goals and seed, leg k of
trial i starts the same crowd run for both planners. For each metric the report gives A's and
B's mean over the pairs, the difference B - A with a paired bootstrap 95% interval, and a
p-value: McNemar's exact test for the rates (success, collision and its pedestrian, static
and struck parts, timeout), the paired bootstrap for the continuous metrics. The paper's
averages (time, length, speed) are compared on the legs that both runs completed
successfully.

``decision_ms_mean`` is, as in ``navkit eval`` and ``navkit report``, the mean over every
decision (pooled: each leg weighted by its number of decisions), not the mean of the legs'
means; its interval resamples the pairs of legs as well.

Runs are named by id, label or planner (:func:`select_runs`): ``navkit compare dwa drlvo
--world lobby --peds 35``.

Several seed sets pool into one comparison (:func:`select_pairs`, :func:`compare_pooled`):
``navkit compare A1,A2 B1,B2`` pairs A1 with B1 and A2 with B2, and ``--pool`` pairs every
stored run of planner A with the run of B that shares its crowds. The legs of the k-th pair
are keyed (k, trial, leg), so that McNemar's test and the bootstrap run over all of them at
once. In a crowd, two planners that differ a little still lose different legs (a small
change of one command changes every encounter after it), so a difference of 0.02-0.04 in
success needs more legs than one seed set of the protocol's size holds: pooling is how the
development sets of docs/learning.md (sessions 24 and 25) are compared.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from navkit.eval.aggregate import COUNTED, LEG_RATES
from navkit.eval.stats import mcnemar_exact, paired_bootstrap
from navkit.eval.store import StoreError

MEAN_METRICS = (("avg_time_s", "time_s", True), ("avg_length_m", "path_length_m", True),
                ("avg_speed_mps", "avg_speed_mps", True),
                ("min_ped_dist_m", "min_ped_dist_m", False),
                ("time_personal_s", "time_personal_s", False),
                ("min_ttc_s", "min_ttc_s", False),
                ("path_irregularity_radpm", "path_irregularity_radpm", True),
                ("linear_jerk_mps3", "linear_jerk_mps3", True),
                ("angular_jerk_radps3", "angular_jerk_radps3", True))


def pairing_problems(a: Any, b: Any) -> list[str]:
    """Why two configurations are not a paired design (empty when they are)."""
    out = []
    for key in ("world", "world_digest", "peds", "goals", "seed"):
        if getattr(a, key) != getattr(b, key):
            out.append(f"{key} differs ({getattr(a, key)} vs {getattr(b, key)})")
    return out


def _r(x: float, nd: int = 4) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), nd)


def compare_legs(legs_a: list[dict[str, Any]], legs_b: list[dict[str, Any]]
                 ) -> list[dict[str, Any]]:
    """Rows: metric, n (pairs), a, b, diff (b - a), ci_low, ci_high, p_value, test."""
    ia = {(lg["trial"], lg["leg"]): lg for lg in legs_a if lg.get("outcome") in COUNTED}
    ib = {(lg["trial"], lg["leg"]): lg for lg in legs_b if lg.get("outcome") in COUNTED}
    keys = sorted(set(ia) & set(ib))
    rows = []
    for name, counts in LEG_RATES.items():
        xa = np.array([counts(ia[k]) for k in keys], dtype=bool)
        xb = np.array([counts(ib[k]) for k in keys], dtype=bool)
        boot = paired_bootstrap(xa.astype(float), xb.astype(float))
        mc = mcnemar_exact(xa, xb)
        rows.append({"metric": name, "n": len(keys), "a": _r(xa.mean()) if keys else None,
                     "b": _r(xb.mean()) if keys else None, "diff": _r(boot["diff"]),
                     "ci_low": _r(boot["ci_low"]), "ci_high": _r(boot["ci_high"]),
                     "p_value": _r(mc["p_value"], 6), "test": "McNemar exact"})
    for name, key, success_only in MEAN_METRICS:
        pairs = [(ia[k].get(key), ib[k].get(key)) for k in keys
                 if not success_only or (ia[k]["outcome"] == "success"
                                         and ib[k]["outcome"] == "success")]
        pairs = [(x, y) for x, y in pairs if x is not None and y is not None]
        xa = np.array([p[0] for p in pairs], dtype=float)
        xb = np.array([p[1] for p in pairs], dtype=float)
        boot = paired_bootstrap(xa, xb)
        rows.append({"metric": name, "n": len(pairs), "a": _r(xa.mean()) if pairs else None,
                     "b": _r(xb.mean()) if pairs else None, "diff": _r(boot["diff"]),
                     "ci_low": _r(boot["ci_low"]), "ci_high": _r(boot["ci_high"]),
                     "p_value": _r(boot["p_value"], 6), "test": "paired bootstrap"})
    rows.append(_decision_row(keys, ia, ib))
    return rows


def _decision_row(keys: list[tuple], ia: dict, ib: dict,
                  n_boot: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Pooled mean decision time of A and B over the paired legs (each leg's mean weighted by
    its decision count), the difference and a paired bootstrap over legs."""
    def sums(leg: dict[str, Any]) -> tuple[float, float] | None:
        m, n = leg.get("decision_ms_mean"), leg.get("decisions")
        if m is None or not n or not np.isfinite(float(m)):
            return None
        return float(m) * float(n), float(n)

    pairs = [(sums(ia[k]), sums(ib[k])) for k in keys]
    pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
    row: dict[str, Any] = {"metric": "decision_ms_mean", "n": len(pairs), "a": None,
                           "b": None, "diff": None, "ci_low": None, "ci_high": None,
                           "p_value": None, "test": "paired bootstrap (pooled)"}
    if not pairs:
        return row
    arr = np.array([[a[0], a[1], b[0], b[1]] for a, b in pairs], dtype=float)

    def diff(x: np.ndarray) -> np.ndarray:
        return x[..., 2].sum(-1) / x[..., 3].sum(-1) - x[..., 0].sum(-1) / x[..., 1].sum(-1)

    rng = np.random.default_rng(seed)
    boots = diff(arr[rng.integers(0, len(arr), size=(n_boot, len(arr)))])
    d = float(diff(arr))
    lo, hi = np.quantile(boots, [0.025, 0.975])
    share = min(float((boots <= 0).mean()), float((boots >= 0).mean()))
    row.update(a=_r(arr[:, 0].sum() / arr[:, 1].sum()), b=_r(arr[:, 2].sum() / arr[:, 3].sum()),
               diff=_r(d), ci_low=_r(lo), ci_high=_r(hi),
               p_value=_r(1.0 if d == 0 and np.all(boots == 0)
                          else min(1.0, max(2.0 * share, 1.0 / n_boot)), 6))
    return row


def select_runs(runs: Sequence[Any], refs: Sequence[str], resolve: Any, world: str | None = None,
                peds: int | None = None, perception: str | None = None) -> list[str]:
    """Run ids for ``refs``, each a run id, id prefix or label (``resolve``, the store's), or a
    planner name (its label with parameters, ``mpc[solver=osqp]``, works too; case does not
    matter) narrowed by ``world``, ``peds`` and ``perception``. When a planner name still
    matches several runs, the ones paired with the other references' runs are preferred;
    what remains ambiguous raises ``LookupError`` with the candidates."""
    picked = [_matching(runs, ref, resolve, world, peds, perception) for ref in refs]
    if len(picked) == 2 and (len(picked[0]) > 1 or len(picked[1]) > 1):
        paired = _couples(picked[0], picked[1])
        if len(paired) == 1:
            picked = [[paired[0][0]], [paired[0][1]]]
    for ref, hits in zip(refs, picked, strict=True):
        if len(hits) > 1:
            raise LookupError(f"{ref!r} matches {len(hits)} runs: {_listed(hits)}; narrow it "
                              "with --world, --peds or --perception, give a run id, or pool "
                              "every seed set both sides were run on with --pool")
    return [hits[0].run_id for hits in picked]


def select_pairs(runs: Sequence[Any], ref_a: str, ref_b: str, resolve: Any,
                 world: str | None = None, peds: int | None = None,
                 perception: str | None = None, pool: bool = False) -> list[tuple[str, str]]:
    """The (A, B) run-id pairs to pool: ``ref_a`` and ``ref_b`` are comma-separated lists
    of the same length (each item as in :func:`select_runs`, the k-th of A paired with the
    k-th of B), or with ``pool`` one planner name or label a side, whose every stored run is
    paired with the run of the other side that shares its crowds (the same world, crowd
    size, goals, seed and perception). Raises ``LookupError`` when the lists differ in
    length, when ``pool`` finds no pair or a run with two partners, and when two pairs
    share their crowds (their legs would count twice)."""
    refs_a, refs_b = ref_a.split(","), ref_b.split(",")
    if pool:
        if len(refs_a) > 1 or len(refs_b) > 1:
            raise LookupError("--pool takes one planner name or label a side, not a list")
        hits_a = _matching(runs, ref_a, resolve, world, peds, perception)
        hits_b = _matching(runs, ref_b, resolve, world, peds, perception)
        couples = _couples(hits_a, hits_b)
        if not couples:
            raise LookupError(f"no run of {ref_a!r} shares its crowds with a run of {ref_b!r}"
                              + _narrowing(world, peds, perception) + " (see `navkit runs`)")
        for side in (0, 1):
            ids = [c[side].run_id for c in couples]
            twice = sorted({i for i in ids if ids.count(i) > 1})
            if twice:
                partners = [c[1 - side] for c in couples if c[side].run_id == twice[0]]
                raise LookupError(f"run {twice[0]} shares its crowds with {len(partners)} runs "
                                  f"of the other side: {_listed(partners)}; narrow it with "
                                  "--world, --peds or --perception, or give run ids")
        couples.sort(key=lambda c: (c[0].config.world, c[0].config.peds, c[0].config.seed))
        pairs = [(a.run_id, b.run_id) for a, b in couples]
    else:
        if len(refs_a) != len(refs_b):
            raise LookupError(f"give as many runs of A as of B, one pair per seed set "
                              f"({len(refs_a)} and {len(refs_b)} given)")
        pairs = [tuple(select_runs(runs, [a, b], resolve, world, peds, perception))
                 for a, b in zip(refs_a, refs_b, strict=True)]
    configs = {r.run_id: r.config for r in runs}
    for side in (0, 1):
        seen: dict[tuple, str] = {}
        for pair in pairs:
            c = configs[pair[side]]
            crowds = (c.world, c.world_digest, c.peds, c.goals, c.seed)
            if crowds in seen:
                raise LookupError(f"runs {seen[crowds]} and {pair[side]} run the same crowds "
                                  f"(world {c.world}, {c.peds} peds, seed {c.seed}): pooling "
                                  "them would count their legs twice")
            seen[crowds] = pair[side]
    return pairs


def _matching(runs: Sequence[Any], ref: str, resolve: Any, world: str | None,
              peds: int | None, perception: str | None) -> list[Any]:
    """The stored runs ``ref`` names: the one run of an id, id prefix or label, or every run
    with legs of a planner label (``mpc[solver=osqp]``; a bare name is the label of the
    default parameters) or, when there is none, of the planner name with any parameters,
    narrowed by ``world``, ``peds`` and ``perception``; ``LookupError`` when there is none."""
    from navkit.eval.runner import planner_label

    try:
        by_id = {r.run_id: r for r in runs}
        return [by_id[i] for i in resolve([ref])]
    except StoreError as exc:
        if "matches several runs" in str(exc):
            raise LookupError(str(exc)) from None
    low = ref.lower()
    hits = [r for r in runs if r.legs and low in (r.config.planner.lower(),
                                                   planner_label(r.config).lower())]
    if world is not None:
        hits = [r for r in hits if r.config.world == world]
    if peds is not None:
        hits = [r for r in hits if r.config.peds == peds]
    if perception is not None:
        hits = [r for r in hits if r.config.perception == perception]
    # a planner's name is also the label of its default parameters: prefer those runs
    hits = [r for r in hits if planner_label(r.config).lower() == low] or hits
    if not hits:
        raise LookupError(f"no stored run matches {ref!r}: not a run id, label or planner "
                          "with stored legs" + _narrowing(world, peds, perception)
                          + " (see `navkit runs`)")
    return hits


def _couples(runs_a: Sequence[Any], runs_b: Sequence[Any]) -> list[tuple[Any, Any]]:
    """Every (a, b) of two different runs that share their crowds and their perception."""
    return [(a, b) for a in runs_a for b in runs_b
            if a.run_id != b.run_id and a.config.perception == b.config.perception
            and not pairing_problems(a.config, b.config)]


def _listed(runs: Sequence[Any]) -> str:
    from navkit.eval.runner import planner_label

    return "; ".join(f"{r.run_id} ({planner_label(r.config)}, {r.config.world}, "
                     f"{r.config.peds} peds, seed {r.config.seed}, {r.config.perception})"
                     for r in runs)


def _narrowing(world: str | None, peds: int | None, perception: str | None) -> str:
    parts = [f"{k} {v}" for k, v in (("world", world), ("peds", peds),
                                      ("perception", perception)) if v is not None]
    return f" ({', '.join(parts)})" if parts else ""


def compare_pooled(store: Any, pairs: Sequence[tuple[str, str]]
                   ) -> tuple[list[dict[str, Any]], list[str]]:
    """The comparison rows over the legs of every (A, B) run pair pooled, and the pairing
    warnings (prefixed with the pair's ids when there are several pairs). One pair is the
    plain comparison of two runs."""
    legs_a: list[dict[str, Any]] = []
    legs_b: list[dict[str, Any]] = []
    problems: list[str] = []
    for k, (a, b) in enumerate(pairs):
        legs_a += [{**lg, "trial": (k, lg["trial"])} for lg in store.legs(a)]
        legs_b += [{**lg, "trial": (k, lg["trial"])} for lg in store.legs(b)]
        found = pairing_problems(store.config(a), store.config(b))
        problems += found if len(pairs) == 1 else [f"{a} vs {b}: {p}" for p in found]
    return compare_legs(legs_a, legs_b), problems


__all__ = ["compare_legs", "compare_pooled", "pairing_problems", "select_pairs", "select_runs"]
