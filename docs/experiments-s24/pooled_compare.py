"""Paired differences B - A over several stored evaluations pooled into one set of legs.

``python docs/experiments-s24/pooled_compare.py STORE A1,A2 B1,B2``: run ids of planner A
and planner B, one pair per seed set in the same order (A1 and B1 share their crowds, A2 and
B2 theirs). The legs of the k-th pair are keyed (k, trial, leg), so that the McNemar exact
test and the paired bootstrap of ``navkit compare`` run over all of them at once.
"""

from __future__ import annotations

import sys

from navkit.eval.compare import compare_legs, pairing_problems
from navkit.eval.store import Store


def pooled_legs(store: Store, run_ids: list[str]) -> list[dict]:
    """The legs of ``run_ids``, their trials renumbered so that the runs' legs stay apart."""
    legs = []
    for k, run_id in enumerate(run_ids):
        for leg in store.legs(run_id):
            legs.append({**leg, "trial": (k, leg["trial"])})
    return legs


def main(store_path: str, a_ids: str, b_ids: str) -> None:
    a, b = a_ids.split(","), b_ids.split(",")
    if len(a) != len(b):
        sys.exit("give as many runs of A as of B, one per seed set")
    with Store(store_path, create=False) as store:
        for ra, rb in zip(a, b, strict=True):
            problems = pairing_problems(store.config(ra), store.config(rb))
            if problems:
                sys.exit(f"{ra} and {rb} are not paired: {'; '.join(problems)}")
        rows = compare_legs(pooled_legs(store, a), pooled_legs(store, b))
    for r in rows:
        if r["metric"] == "success_rate":
            print(f"success: n {r['n']}, A {r['a']:.3f}, B {r['b']:.3f}, B - A {r['diff']:+.3f} "
                  f"[{r['ci_low']:+.3f}, {r['ci_high']:+.3f}], McNemar p {r['p_value']:.4f}")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
