"""A drlvo policy that has also seen BARN's training worlds: ``navkit train barn`` (issue 19).

The DRL-VO paper trained its policy in crowds only and ran it in the BARN Challenge with
deployment adjustments (``-P barn=true``, :mod:`navkit.learning.policies`: the whole 270 deg
scan, no pedestrians, a sub-goal 1 m ahead, a 2 / 0.5 m/s speed switch). Deployed so, navkit's
crowd-trained policy collides in 41 % of the test-split runs (docs/barn.md). This module
teaches the same network, in that same deployment, in the benchmark's training split, with
the imitation machinery of the crowd pipeline (:mod:`navkit.learning.imitation`):

- **teacher**: ``dwa`` (the best classical planner in BARN together with ``mppi``). It reads
  what the learner reads: the scan, the scan-built map (``navigation.map: unknown``) and the
  path planned on it, so it is not privileged;
- **student view**: a ``drlvo`` planner with ``barn=True`` records each decision as it will
  be deployed (:meth:`~navkit.learning.policies._LearnedPlanner.features_of`) and turns the
  teacher's command into its own action (:meth:`~navkit.learning.policies._LearnedPlanner.
  action_of`, the inverse of the speed switch; a command beyond the policy's reach is
  clipped);
- **runs**: BARN's protocol (:func:`navkit.eval.barn_suite.barn_protocol`: one leg, 100 s,
  ground-truth perception), at the learner's control rate, seeds from :data:`BARN_SEED` on;
- **worlds**: ``barn-0`` .. ``barn-299`` only; every tenth (``barn-0``, ``barn-10``, ...)
  is held out to select, the other 270 are trained on. The test split (``barn-300`` ..
  ``barn-349``) is never used;
- **stages** (resumable, each in a folder under ``--out``): ``demos`` (the teacher drives every
  training world once), ``fit`` (the init file, the shipped crowd policy, regressed on the
  demonstrations), ``dagger`` rounds (the best file so far drives a world with probability
  ``1 - beta``, the teacher otherwise, the teacher labels every decision, and that file is
  refitted on everything so far); the runs the teacher drove and failed are left out of the
  fits (:func:`teacher_successes`); the file kept is the one with the best BARN score
  (:mod:`navkit.eval.barn_score`) on the held-out worlds, the init file included.

Imitation only, no PPO: the teacher's labels are what the crowd-trained policy lacks here,
and a BARN run is a single leg of at most 100 s, so a round of 270 runs takes minutes
(docs/barn.md gives the measured times).
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

from navkit.learning.features import FeatureConfig
from navkit.learning.imitation import (
    FitConfig,
    LabellingPlanner,
    Progress,
    TrialSpec,
    append_log,
    collect,
    fit_policy,
    no_progress,
    pool_map,
    write_shard,
)

BARN_TEACHER = "dwa"
#: Seeds of the BARN training runs (disjoint from the crowd pipeline's 10,000,000 and
#: 20,000,000 ranges and from the reported seed 0): round r, world k: BARN_SEED + 1000 r + k.
BARN_SEED = 30_000_000
#: Every this-many-th training world is held out for selection.
HOLDOUT_EVERY = 10
#: Runs a worker process takes before it is replaced (a BARN run lasts about a second; a
#: fresh process costs a few seconds of imports).
TASKS_PER_WORKER = 200
#: The deployment the weights are trained for (LearnedParams of the drlvo planner).
BARN_DEPLOYMENT: dict[str, Any] = {"barn": True}
#: How the samples are built under that deployment (what the weight files record): the whole
#: scan, the 1 m sub-goal scale, the visible sub-goal (the planners' default).
BARN_FEATURES = FeatureConfig(fov="full", lookahead=1.0, subgoal="visible")


def barn_worlds(holdout: bool) -> list[str]:
    """The training split's worlds used to train (``holdout=False``, 270) or to select
    (``holdout=True``, 30: barn-0, barn-10, ..., barn-290)."""
    from navkit.world.barn import barn_index, barn_names

    return [n for n in barn_names("train")
            if (barn_index(n) % HOLDOUT_EVERY == 0) == holdout]


def barn_trials(worlds: list[str], round_: int) -> list[TrialSpec]:
    """One run in each of ``worlds`` for round ``round_`` (0: the demonstrations)."""
    from navkit.world.barn import barn_index

    return [TrialSpec(w, 0, 1, BARN_SEED + 1000 * round_ + barn_index(w)) for w in worlds]


def barn_task(spec: TrialSpec, params: dict[str, Any]) -> Any:
    """The TrialTask of a BARN run of the drlvo planner with ``params`` (the BARN protocol,
    ground truth, the drlvo planner's control rate), as ``navkit eval --world barn`` builds
    it."""
    from navkit.eval.barn_suite import barn_protocol
    from navkit.eval.runner import prepare
    from navkit.eval.task import TrialTask

    assigned = [f"{k}={json.dumps(v) if isinstance(v, bool) else v}"
                for k, v in params.items()]
    prep = prepare("drlvo", spec.world, 0, "ground-truth", None, spec.seed, assigned,
                   barn_protocol())
    return TrialTask(prep.config, prep.scenario_json, 0)


def _drlvo(weights: str) -> Any:
    from navkit.learning.policies import DRLVOPlanner

    return DRLVOPlanner(weights=weights, threads=1, **BARN_DEPLOYMENT)


def _labelled_barn_run(job: tuple[TrialSpec, str | None, float, str], view_weights: str
                       ) -> dict[str, Any]:
    """Worker: one labelled BARN run -> a shard. ``job``: the run, the learner's weight file
    (None: the teacher drives), beta and the shard path; ``view_weights``: the student view's
    file when the teacher drives (only its feature config is read)."""
    from navkit.eval.protocol import resolve_planner, run_trial

    spec, learner_weights, beta, out = job
    learner = _drlvo(learner_weights) if learner_weights else None
    student = learner if learner is not None else _drlvo(view_weights)
    rec = LabellingPlanner(resolve_planner(BARN_TEACHER)(), learner, beta, seed=spec.seed,
                           student=student)
    result = run_trial(barn_task(spec, {"weights": view_weights, **BARN_DEPLOYMENT}),
                       planner=rec)
    return write_shard(rec, result, spec, out)


def _scored_run(job: tuple[TrialSpec, str]) -> dict[str, Any]:
    from navkit.eval.protocol import run_trial

    spec, weights = job
    leg = run_trial(barn_task(spec, {"weights": weights, **BARN_DEPLOYMENT})).legs[0]
    return {"world": spec.world, "outcome": leg.outcome, "time_s": leg.metrics.get("time_s")}


def barn_selection_score(weights: Path, runs: int = 2, workers: int = 2,
                         worlds: int = 30) -> dict[str, Any]:
    """BARN score (:func:`navkit.eval.barn_score.score_runs`) of a drlvo weight file deployed
    with ``barn=True`` over ``runs`` runs in each of the first ``worlds`` held-out training
    worlds, with success, collision and timeout rates."""
    from navkit.eval.barn_score import BarnRun, score_runs, world_optimal_time

    jobs = [(spec, str(weights)) for r in range(runs)
            for spec in barn_trials(barn_worlds(holdout=True)[:worlds], 100 + r)]
    legs: list[dict[str, Any]] = []
    pool_map(_scored_run, jobs, workers, legs.append, TASKS_PER_WORKER)
    legs.sort(key=lambda leg: leg["world"])
    opt = {w: world_optimal_time(w) for w in {leg["world"] for leg in legs}}
    score = score_runs([BarnRun(leg["world"], leg["outcome"] == "success",
                                float(leg["time_s"]) if leg["time_s"] is not None
                                else float("nan"), opt[leg["world"]]) for leg in legs]).overall
    n = len(legs)
    return {"runs": n, "barn_score": score.mean, "barn_score_low": score.low,
            "barn_score_high": score.high,
            **{f"{o}_rate": sum(leg["outcome"] == o for leg in legs) / n
               for o in ("success", "collision", "timeout")}}


@dataclass
class BarnTrainingConfig:
    """Sizes of ``navkit train barn`` (the defaults are those of docs/barn.md's run)."""

    fit_epochs: int = 2
    dagger_rounds: int = 2
    dagger_betas: tuple[float, ...] = (0.5, 0.25)
    """the teacher's share of the runs in the first rounds; 0 after them"""
    dagger_epochs: int = 2
    lr: float = 2e-4
    """fine-tuning learning rate (cosine to a tenth of it over each fit)"""
    select_runs: int = 2
    """runs in each held-out world when selecting"""
    train_worlds: int = 270
    """how many of the 270 training worlds to use (the first ones; fewer: a quick run)"""
    select_worlds: int = 30
    """how many of the 30 held-out worlds select (the first ones)"""
    workers: int = 2
    threads: int = 2
    """torch threads of the fits"""
    seed: int = 0
    stop_weight: float = 1.0
    """weight of the stop labels (:class:`~navkit.learning.imitation.FitConfig`): 1, the
    plain MSE; the crowd pipeline's 3 is about waiting for pedestrians, and there are none"""


def teacher_successes(out_dir: Path) -> list[Path]:
    """The shards of ``out_dir`` to learn from: every run the learner drove (its states are
    what DAgger is for), and the runs the teacher drove to the goal; a teacher run that
    stalled to the timeout or collided is left out (in the first sitting its 29 stalled
    runs held a fifth of the demonstrations, most of them standing still)."""
    meta = json.loads((out_dir / "collect.json").read_text())
    keep = [Path(f) for f, rec in meta["shards"].items()
            if all(leg["driver"] == "learner" or leg["outcome"] == "success"
                   for leg in rec["legs"])]
    return sorted(keep, key=lambda p: p.name)


def _write_json(path: Path, data: dict[str, Any]) -> dict[str, Any]:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)
    return data


def train_barn(out: Path, init: Path, cfg: BarnTrainingConfig | None = None,
               progress: Progress = no_progress, command: str = "") -> dict[str, Any]:
    """Every stage (each resumable); ``out/best.pt`` is the kept file and ``out/summary.json``
    records the rounds, their selection scores and what was kept."""
    from navkit.learning.pipeline import machine_info
    from navkit.learning.weight_files import load_policy

    cfg = cfg or BarnTrainingConfig()
    network = load_policy(init, check_manifest=False)[2]["network"]  # the fits refit init's
    out.mkdir(parents=True, exist_ok=True)
    state_path = out / "state.json"
    state: dict[str, Any] = (json.loads(state_path.read_text()) if state_path.exists() else
                             {"command": command, "config": asdict(cfg), "init": str(init),
                              "machine": machine_info(), "rounds": [], "scores": {},
                              "wall_s": 0.0})
    state["config"] = asdict(cfg)  # a sitting may change the sizes of the stages still to run
    t0, wall0 = time.perf_counter(), float(state["wall_s"])

    def save() -> None:
        state["wall_s"] = wall0 + time.perf_counter() - t0
        _write_json(state_path, state)

    def score(label: str, weights: Path) -> dict[str, Any]:
        if label not in state["scores"]:
            t = time.perf_counter()
            s = barn_selection_score(weights, cfg.select_runs, cfg.workers, cfg.select_worlds)
            state["scores"][label] = s | {"file": str(weights),
                                          "score_s": time.perf_counter() - t}
            append_log(out / "log.jsonl", {"event": "select", "label": label,
                                           **state["scores"][label]})
            save()
        return state["scores"][label]

    def keep(label: str, weights: Path) -> None:
        s = score(label, weights)
        best = state.get("best")
        if best is None or s["barn_score"] > best["barn_score"]:
            state["best"] = s | {"label": label}
            shutil.copyfile(weights, out / "best.pt")
        elif not (out / "best.pt").exists():  # interrupted between the score and the copy
            shutil.copyfile(best["file"], out / "best.pt")
        save()

    train = barn_worlds(holdout=False)[:cfg.train_worlds]
    label_run = partial(_labelled_barn_run, view_weights=str(init))
    keep("init", init)
    demos = collect(out / "demos", barn_trials(train, 0), None, 1.0, cfg.workers, progress,
                    "barn demos (runs)", worker=label_run,
                    tasks_per_worker=TASKS_PER_WORKER)
    state["demos"] = {k: demos.get(k) for k in ("samples", "wall_s", "teacher_success")}
    files = teacher_successes(out / "demos")
    fit = FitConfig(network=network, epochs=cfg.fit_epochs, lr=cfg.lr,
                    lr_final=cfg.lr * 0.1, seed=cfg.seed, stop_weight=cfg.stop_weight)
    fit_policy(out / "fit", files, fit, "drlvo", init=init, threads=cfg.threads,
               progress=progress, desc="barn fit (batches)", features=BARN_FEATURES)
    keep("fit", out / "fit" / f"epoch-{cfg.fit_epochs}.pt")
    for r in range(1, cfg.dagger_rounds + 1):
        rdir = out / f"round-{r}"
        rdir.mkdir(exist_ok=True)
        learner = rdir / "learner.pt"  # the best so far drives and is refitted
        if not learner.exists():
            shutil.copyfile(out / "best.pt", learner)
        beta = cfg.dagger_betas[r - 1] if r - 1 < len(cfg.dagger_betas) else 0.0
        meta = collect(rdir / "data", barn_trials(train, r), str(learner), beta, cfg.workers,
                       progress, f"barn dagger round {r} (runs)", worker=label_run,
                       tasks_per_worker=TASKS_PER_WORKER)
        files += teacher_successes(rdir / "data")
        fit = FitConfig(network=network, epochs=cfg.dagger_epochs, lr=cfg.lr,
                        lr_final=cfg.lr * 0.1, seed=cfg.seed + r, stop_weight=cfg.stop_weight)
        fitted = fit_policy(rdir / "fit", files, fit, "drlvo", init=learner,
                            threads=cfg.threads, progress=progress,
                            desc=f"barn dagger round {r} fit (batches)",
                            features=BARN_FEATURES)
        keep(f"round-{r}", rdir / "fit" / f"epoch-{cfg.dagger_epochs}.pt")
        if len(state["rounds"]) < r:
            state["rounds"].append({"round": r, "beta": beta, "samples": meta["samples"],
                                    "samples_total": fitted["samples"],
                                    "learner_success_collecting": meta["learner_success"],
                                    "teacher_success_collecting": meta["teacher_success"],
                                    "val_mse": fitted["epochs"][-1]["val_mse"]})
            save()
    save()
    return _write_json(out / "summary.json", dict(state))


def ship_barn(out: Path, dest: Path | None = None) -> Path:
    """Copy ``out/best.pt`` into the package weights folder as ``drlvo-barn-<network>.pt``
    with a manifest entry (command, machine, rounds, the selection that kept it)."""
    from navkit.learning import WEIGHTS_DIR
    from navkit.learning.weight_files import load_policy, write_manifest_entry

    if not (out / "summary.json").exists():
        raise FileNotFoundError(f"{out / 'summary.json'} not found: run `navkit train barn "
                                f"--out {out}` to the end first")
    summary = json.loads((out / "summary.json").read_text())
    dest = dest or WEIGHTS_DIR
    _, _, info = load_policy(out / "best.pt", check_manifest=False)
    target = dest / f"drlvo-barn-{info['network']}.pt"
    shutil.copyfile(out / "best.pt", target)
    write_manifest_entry(target, {
        "kind": "drlvo", "network": info["network"], "format": info["format"],
        "features": info["features"], "deployment": BARN_DEPLOYMENT,
        "command": summary.get("command"), "machine": summary.get("machine"),
        "wall_s": summary.get("wall_s"), "training": summary.get("config"),
        "init": summary.get("init"), "demos": summary.get("demos"),
        "rounds": summary.get("rounds"), "selected_by": summary.get("best")})
    return target


__all__ = ["BARN_DEPLOYMENT", "BARN_FEATURES", "BARN_SEED", "BARN_TEACHER", "BarnTrainingConfig",
           "barn_selection_score", "barn_task", "barn_trials", "barn_worlds", "ship_barn",
           "teacher_successes", "train_barn"]
