"""The BARN benchmark under the evaluation protocol: its worlds, its protocol, its score table.

``navkit eval --world barn --split test --planner P --trials 10`` expands to one stored run
per world of the split (``barn-300`` .. ``barn-349`` for ``test``), each with the challenge's
rules (Xiao et al., ICRA 2022 BARN Challenge): one goal, 10 m ahead; the map unknown (the
worlds' scenarios say ``navigation.map: unknown``, so the protocol maps the scans and
replans); a run ends at the first contact; 100 s to reach the goal; no pedestrians, so the
default perception is ``ground-truth`` (nothing to track). A trial is a run: trial ``i``
of every world uses the paired seed ``SeedSequence(seed, spawn_key=(i,))``, which sets the
lidar noise and the planner's randomness.

:func:`barn_rows` groups stored BARN runs by planner configuration (planner, parameters,
perception, seed and protocol) and scores each group with
:func:`navkit.eval.barn_score.score_runs`: one row per planner with ``barn_score`` and its
two-stage bootstrap interval, success, collision and timeout rates, the mean time of the
successful runs, and the numbers of worlds and runs.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from navkit.eval.barn_score import BARN_TIMEOUT_S, BarnRun, score_runs, world_optimal_time
from navkit.eval.config import EvalConfig, ProtocolConfig

#: What ``--world`` names the whole benchmark.
SUITE_NAME = "barn"
SPLITS = ("train", "test", "all")


def barn_protocol(base: ProtocolConfig | None = None, overrides: Mapping[str, Any] = ()
                  ) -> ProtocolConfig:
    """The challenge's rules on top of ``base``: a 100 s timeout whatever the path length,
    the run ends at a contact; explicit ``overrides`` (the user's flags) win."""
    base = base or ProtocolConfig()
    rules: dict[str, Any] = {"timeout_min_s": BARN_TIMEOUT_S, "timeout_factor": 0.0,
                             "on_collision": "end"}
    rules.update(dict(overrides))
    return base.model_copy(update=rules)


def split_worlds(split: str) -> list[str]:
    """The world names of a split (``train``, ``test`` or ``all``)."""
    from navkit.world.barn import barn_names

    if split not in SPLITS:
        raise ValueError(f"unknown BARN split {split!r}; choose one of {', '.join(SPLITS)}")
    return barn_names(split)  # type: ignore[arg-type]


def is_barn_run(config: EvalConfig) -> bool:
    from navkit.world.barn import is_barn_name

    return is_barn_name(config.world)


def _group_key(cfg: EvalConfig) -> str:
    """Everything of a configuration but its world: the runs one BARN row pools."""
    rest = cfg.model_dump(mode="json", exclude={"world", "world_digest"})
    return json.dumps(rest, sort_keys=True)


def barn_rows(store: Any, run_ids: Sequence[str]) -> list[dict[str, Any]]:
    """One score row per planner configuration over the stored BARN runs among ``run_ids``
    (complete trials only; other runs are ignored); ``label`` names the configuration with
    the parameters that differ from the planner's defaults (``drlvo[barn=True]``)."""
    from navkit.eval.runner import planner_label

    groups: dict[str, list[str]] = {}
    configs: dict[str, EvalConfig] = {}
    worlds: dict[str, str] = {}
    for rid in run_ids:
        cfg = store.config(rid)
        if not is_barn_run(cfg):
            continue
        key = _group_key(cfg)
        groups.setdefault(key, []).append(rid)
        configs[key] = cfg
        worlds[rid] = cfg.world
    rows = []
    optimal: dict[str, float] = {}
    for key, ids in groups.items():
        cfg = configs[key]
        runs: list[BarnRun] = []
        outcomes: list[str] = []
        success_times: list[float] = []
        for rid in ids:
            world = worlds[rid]
            if world not in optimal:
                optimal[world] = world_optimal_time(world)
            for leg in store.legs(rid):
                if leg.get("outcome") == "aborted":
                    continue
                ok = bool(leg.get("success"))
                t = leg.get("time_s")
                t = float(t) if t is not None else float("nan")
                runs.append(BarnRun(world, ok, t, optimal[world]))
                outcomes.append(str(leg.get("outcome")))
                if ok:
                    success_times.append(t)
        if not runs:
            continue
        score = score_runs(runs).overall
        n = len(outcomes)
        rows.append({
            "planner": cfg.planner, "label": planner_label(cfg), "worlds": score.worlds,
            "runs": n,
            "perception": cfg.perception,
            "barn_score": round(score.mean, 4), "barn_score_low": round(score.low, 4),
            "barn_score_high": round(score.high, 4),
            "success_rate": round(outcomes.count("success") / n, 4),
            "collision_rate": round(outcomes.count("collision") / n, 4),
            "timeout_rate": round(outcomes.count("timeout") / n, 4),
            "error_rate": round(outcomes.count("error") / n, 4),
            "avg_time_s": (round(sum(success_times) / len(success_times), 3)
                           if success_times else None),
            "run_ids": ids,
        })
    return rows


def barn_table_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """:func:`barn_rows` formatted for a text table."""
    def f(v: Any, nd: int = 3) -> str:
        return "-" if v is None else f"{float(v):.{nd}f}"

    return [{"planner": r.get("label") or r["planner"], "worlds": r["worlds"], "runs": r["runs"],
             "barn_score": f"{f(r['barn_score'], 4)} [{f(r['barn_score_low'], 4)},"
                           f"{f(r['barn_score_high'], 4)}]",
             "success": f(r["success_rate"], 2), "collision": f(r["collision_rate"], 2),
             "timeout": f(r["timeout_rate"], 2), "time_s": f(r["avg_time_s"], 2)}
            for r in rows]


__all__ = ["SPLITS", "SUITE_NAME", "barn_protocol", "barn_rows", "barn_table_rows",
           "is_barn_run", "split_worlds"]
