"""The training pipeline behind the shipped weights: ``navkit train all``.

Stages, each in its own folder under ``--out``, resumable at any point (a stage that finished
is skipped, one that was interrupted continues from its files):

1. ``demos``: the teacher (``rvo``) drives labelled protocol trials in the training worlds
   (:mod:`navkit.learning.imitation`);
2. ``cnn``: the supervised CNN baseline (Xie, Xin & Dames, IROS 2021), the network regressed on
   the demonstrations; the epoch kept is the best on the selection trials;
3. ``dagger``: DAgger rounds from the CNN: the learner drives, the teacher labels, the
   learner is refitted on everything; then rounds whose labels at the learner's critical
   decisions come from lookahead in the simulation (:mod:`navkit.learning.lookahead`); the
   round kept is the best on the selection trials;
4. ``drlvo`` / ``drl``: PPO on the paper's reward (with / without r_d) from the DAgger policy
   (:mod:`navkit.learning.ppo`), with a decaying imitation term toward the teacher's labels;
5. ``a1-rd`` / ``a1-rc``: PPO from scratch for the A1 baselines (:mod:`navkit.learning.a1`),
   with :data:`A1_PPO` (they need none of the earlier stages);
6. shipping: the kept weight files into the package with their manifest entries.

Every stage writes ``summary.json``; :mod:`navkit.report.training` draws the curves from the
logs (``navkit plot training DIR``).
"""

from __future__ import annotations

import functools
import json
import os
import platform
import shutil
import subprocess
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from navkit.learning.a1 import A1_KINDS
from navkit.learning.imitation import (
    SELECT_SEED,
    TRAIN_NETWORK,
    FitConfig,
    append_log,
    better,
    check_teacher_view,
    collect,
    fit_policy,
    labelled_trial,
    no_progress,
    protocol_score,
    shard_files,
    training_trials,
)
from navkit.learning.lookahead import LookaheadConfig, lookahead_trial

if TYPE_CHECKING:
    from navkit.learning.ppo import PPOConfig

Progress = Callable[[float, float, str], None]
DEFAULT_OUT = Path("navkit-train")



@dataclass
class ImitationConfig:
    """Sizes of the imitation stages (defaults: what ``navkit train all`` runs)."""

    network: str = TRAIN_NETWORK
    demo_trials: int = 96
    """teacher trials of the demonstrations (24 until session 26; four times as many were
    measured in sessions 24 and 26, docs/learning.md)"""
    legs_per_trial: int = 10
    cnn_epochs: int = 6
    cnn_select_epochs: tuple[int, ...] = (2, 4, 6)
    dagger_rounds: int = 3
    """plain DAgger rounds (4 until session 26)"""
    dagger_trials: int = 48
    """learner-driven trials a round (16 until session 26)"""
    dagger_betas: tuple[float, ...] = (0.5, 0.25)
    """the teacher's share of the legs in the first rounds; 0 after them"""
    dagger_crowd_rounds: int = 0
    """rounds after those, every trial in the lobby with a crowd drawn from ``dagger_crowd``
    (where the learner's collisions are), the learner driving every leg"""
    dagger_crowd: tuple[int, int] = (25, 55)
    lookahead_rounds: int = 0
    """rounds after those, in the training worlds with the learner driving every leg, whose
    labels at the learner's critical decisions come from lookahead in the simulation
    (:mod:`navkit.learning.lookahead`)"""
    lookahead: LookaheadConfig = field(default_factory=LookaheadConfig)
    """how the lookahead rounds label"""
    dagger_epochs: int = 1
    dagger_lr: float = 5e-4
    dagger_keep: str = "last"
    """which DAgger policy the stage hands on: ``last`` (the last round's fit, on all the
    data) or ``best`` (the round, or the cnn stage's file, with the best selection score;
    the default until session 26). The rounds' 300-leg scores scatter by about +-0.03 while
    the rounds differ by less; in the three runs measured on held-out legs the last round
    scored at least as well as the one ``best`` kept (docs/learning.md, "Session 26")"""
    teacher_view: str = "mht"
    """what the teacher reads in the demonstrations and DAgger rounds: the learner's
    Observation (``mht``) or the true pedestrians (``ground-truth``; see
    :mod:`navkit.learning.imitation`)"""
    crossings: float = 0.0
    """synthetic samples per decision in the demonstrations and DAgger rounds: the
    decision's Observation with a pedestrian on a collision course added, labelled by the
    teacher (:mod:`navkit.learning.augment`); 0: none"""
    stop_weight: float = FitConfig.stop_weight
    """weight of a stop label in the fits' loss (:func:`~navkit.learning.imitation.weighted_mse`;
    1: the plain MSE; 3 in sessions 5-16); the DAgger rounds refit with the cnn stage's"""
    select_trials: int = 12
    """selection trials at lobby 35, also of the A1 stages (300 legs: a paired difference of
    two near-identical policies has a 95 % interval of about +-0.055 there, +-0.10 on the
    100 legs of the earlier default; docs/learning.md, "Session 13"); the DRL-VO and DRL
    stages select on four times as many (:class:`~navkit.learning.ppo.PPOConfig`)"""
    select_goals: int = 25
    """legs of a selection trial (the lobby's goal sequence)"""
    workers: int = 2
    threads: int = 1
    """torch threads of the fits (2 threads were 5x slower than 1 when the other core was
    busy)"""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.dagger_keep not in ("last", "best"):
            raise ValueError(f"the DAgger policy to keep is 'last' or 'best', not "
                             f"{self.dagger_keep!r}")


def _summary(stage: Path) -> dict[str, Any] | None:
    p = stage / "summary.json"
    return json.loads(p.read_text()) if p.exists() else None


def _write_summary(stage: Path, data: dict[str, Any]) -> dict[str, Any]:
    (stage / "summary.json").write_text(json.dumps(data, indent=1))
    return data


def _score(stage: Path, weights: Path, kind: str, cfg: ImitationConfig,
           cache: dict[str, Any], label: str) -> dict[str, Any]:
    """Protocol score of a weight file, cached in ``cache`` under ``label``."""
    if label not in cache:
        t = time.perf_counter()
        cache[label] = protocol_score(weights, kind, trials=cfg.select_trials,
                                      workers=cfg.workers, goals=cfg.select_goals) | {
            "file": str(weights), "score_s": time.perf_counter() - t}
        append_log(stage / "log.jsonl", {"event": "select", "label": label, **cache[label]})
    return cache[label]


def _labeller(cfg: ImitationConfig, lookahead: bool = False
              ) -> Callable[[Any], dict[str, Any]]:
    """The collection worker of the imitation stages (of a lookahead round with
    ``lookahead``), its teacher reading ``cfg.teacher_view`` (checked here, before any
    worker starts)."""
    check_teacher_view(cfg.teacher_view)
    if lookahead:
        return functools.partial(lookahead_trial, cfg=cfg.lookahead,
                                 teacher_view=cfg.teacher_view)
    return functools.partial(labelled_trial, teacher_view=cfg.teacher_view,
                             crossings=cfg.crossings)


def stage_demos(out: Path, cfg: ImitationConfig,
                progress: Progress = no_progress) -> dict[str, Any]:
    stage = out / "demos"
    done = _summary(stage)
    if done:
        return done
    trials = training_trials(cfg.demo_trials, 0, cfg.legs_per_trial)
    meta = collect(stage, trials, None, 1.0, cfg.workers, progress, "demos (trials)",
                   worker=_labeller(cfg))
    return _write_summary(stage, {"stage": "demos", "trials": len(trials),
                                  "teacher_view": cfg.teacher_view,
                                  "crossings": cfg.crossings,
                                  "samples": meta["samples"], "wall_s": meta["wall_s"],
                                  "teacher_success": meta["teacher_success"]})


def stage_cnn(out: Path, cfg: ImitationConfig, progress: Progress = no_progress) -> dict[str, Any]:
    stage = out / "cnn"
    done = _summary(stage)
    if done:
        return done
    stage.mkdir(parents=True, exist_ok=True)
    fit = FitConfig(network=cfg.network, epochs=cfg.cnn_epochs, seed=cfg.seed,
                    stop_weight=cfg.stop_weight)
    state = fit_policy(stage, shard_files(out / "demos"), fit, "cnn", threads=cfg.threads,
                       progress=progress, desc="cnn (batches)")
    scores_path = stage / "scores.json"
    scores = json.loads(scores_path.read_text()) if scores_path.exists() else {}
    best = None
    scoring_s = 0.0
    for e in cfg.cnn_select_epochs:
        if e > len(state["epochs"]):
            continue
        s = _score(stage, stage / f"epoch-{e}.pt", "cnn", cfg, scores, f"epoch-{e}")
        scores_path.write_text(json.dumps(scores, indent=1))
        scoring_s += float(s["score_s"])
        if better(s, best):
            best = s | {"epoch": e}
    assert best is not None
    shutil.copyfile(best["file"], stage / "best.pt")
    return _write_summary(stage, {"stage": "cnn", "config": asdict(fit), "best": best,
                                  "epochs": state["epochs"],
                                  "wall_s": state["wall_s"] + scoring_s,
                                  "fit_wall_s": state["wall_s"], "scoring_wall_s": scoring_s,
                                  "samples": state["samples"]})


def stage_dagger(out: Path, cfg: ImitationConfig, progress: Progress = no_progress
                 ) -> dict[str, Any]:
    stage = out / "dagger"
    done = _summary(stage)
    if done:
        return done
    demos = _summary(out / "demos") or {}
    demos_view = demos.get("teacher_view", "mht")
    if demos_view != cfg.teacher_view:
        raise ValueError(f"{out / 'demos'}: its teacher read {demos_view!r}, these DAgger "
                         f"rounds would read {cfg.teacher_view!r}: pass --teacher-view "
                         f"{demos_view} or start a new --out folder")
    stage.mkdir(parents=True, exist_ok=True)
    state_path = stage / "state.json"
    state = json.loads(state_path.read_text()) if state_path.exists() else {
        "rounds": [], "scores": {}, "wall_s": 0.0}
    t0 = time.perf_counter()
    wall0 = state["wall_s"]
    if "best" not in state:
        cnn = _summary(out / "cnn")
        assert cnn is not None
        state["best"] = cnn["best"] | {"round": 0}
        shutil.copyfile(out / "cnn" / "best.pt", stage / "best.pt")
    files = shard_files(out / "demos")
    # the rounds' trials follow the demonstrations that were recorded, whatever cfg says
    first = int(demos.get("trials", cfg.demo_trials))
    # the rounds refit the cnn stage's network with its loss, whatever this call's cfg says
    cnn_fit = (_summary(out / "cnn") or {}).get("config", {})
    network = cnn_fit.get("network", cfg.network)
    stop_weight = cnn_fit.get("stop_weight", cfg.stop_weight)
    plain = cfg.dagger_rounds + cfg.dagger_crowd_rounds
    for r in range(1, plain + cfg.lookahead_rounds + 1):
        rdir = stage / f"round-{r}"
        lookahead = r > plain
        crowd = ({"lobby": cfg.dagger_crowd} if cfg.dagger_rounds < r <= plain else None)
        trials = training_trials(cfg.dagger_trials, first + (r - 1) * cfg.dagger_trials,
                                 cfg.legs_per_trial, worlds=crowd)
        beta = (cfg.dagger_betas[r - 1] if r - 1 < len(cfg.dagger_betas) and crowd is None
                and not lookahead else 0.0)
        if len(state["rounds"]) >= r:
            files += shard_files(rdir / "data")
            continue
        learner = rdir / "learner.pt"
        rdir.mkdir(exist_ok=True)
        if not learner.exists():
            shutil.copyfile(stage / "best.pt", learner)
        meta = collect(rdir / "data", trials, str(learner), beta, cfg.workers, progress,
                       f"dagger round {r}{' (lookahead)' if lookahead else ''} (trials)",
                       worker=_labeller(cfg, lookahead))
        files += shard_files(rdir / "data")
        fit = FitConfig(network=network, epochs=cfg.dagger_epochs, lr=cfg.dagger_lr,
                        lr_final=cfg.dagger_lr * 0.1, seed=cfg.seed + r,
                        stop_weight=stop_weight)
        fitted = fit_policy(rdir / "fit", files, fit, "cnn", init=learner,
                            threads=cfg.threads, progress=progress,
                            desc=f"dagger round {r} fit (batches)")
        last = rdir / "fit" / f"epoch-{cfg.dagger_epochs}.pt"
        s = _score(stage, last, "cnn", cfg, state["scores"], f"round-{r}")
        kept = cfg.dagger_keep == "last" or better(s, state["best"])
        if kept:
            state["best"] = s | {"round": r}
            shutil.copyfile(last, stage / "best.pt")
        rec = {"round": r, "beta": beta, "samples": meta["samples"],
               "samples_total": fitted["samples"],
               "learner_success_collecting": meta["learner_success"],
               "teacher_success_collecting": meta["teacher_success"],
               "val_mse": fitted["epochs"][-1]["val_mse"], "score": s, "kept": kept,
               "wall_s": wall0 + time.perf_counter() - t0}
        if lookahead:
            rec["lookahead"] = {k: sum(sh.get(k, 0) for sh in meta["shards"].values())
                                for k in ("branched", "teacher_contacts", "relabelled")}
        state["rounds"].append(rec)
        state["wall_s"] = rec["wall_s"]
        state_path.write_text(json.dumps(state, indent=1))
        append_log(stage / "log.jsonl", {"event": "round", **rec})
    return _write_summary(stage, {"stage": "dagger",
                                  "config": asdict(cfg) | {"network": network,
                                                           "stop_weight": stop_weight},
                                  "rounds": state["rounds"], "best": state["best"],
                                  "wall_s": state["wall_s"]})


def machine_info() -> dict[str, Any]:
    """The CPU, core count, torch version and commit that a training run ran on."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    import torch

    return {"cpu": cpu, "cores": os.cpu_count(), "torch": torch.__version__,
            "cpu_capability": torch.backends.cpu.get_cpu_capability(), "commit": commit}


@dataclass
class PipelineConfig:
    """Everything ``navkit train all`` runs."""

    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    ppo: dict[str, Any] = field(default_factory=dict)
    """PPOConfig overrides (see :mod:`navkit.learning.ppo`)"""
    kinds: tuple[str, ...] = ("drlvo", "drl")
    a1_ppo: dict[str, Any] = field(default_factory=dict)
    """PPOConfig overrides of the A1 stages, over :data:`A1_PPO`"""
    a1_kinds: tuple[str, ...] = ("a1-rd", "a1-rc")


#: PPO settings of the A1 stages (over PPOConfig's): from scratch, so no critic warm-up and a
#: larger learning rate than the fine-tuning of DRL-VO; the imitation term toward the rvo
#: teacher's nearest A1 action decays from 1 to 0.01 over the run (pure PPO stayed at no
#: success for its first 30k steps, docs/learning.md); the reference's entropy bonus (0.003)
#: and 4 epochs; smaller minibatches for the small network; the KL stop at 0.5 only (at 0.03
#: it ended every epoch of the first iterations, where the imitation term moves an untrained
#: policy far); the Gaussian of A1-RC starts at a standard deviation of 0.6 (of the action
#: range [-1, 1]); a selection every 60 iterations (at 10 Hz about 150,000 steps) and one at
#: the end, on the imitation stages' selection trials (``SELECT_SEED``: no imitation stage
#: chose an A1 start, so their scores are not biased by it), the better of the two kept
#: (``keep="best"``: the stage has no start worth guarding).
A1_PPO: dict[str, Any] = {"total_steps": 300_000, "lr": 3e-4, "n_epochs": 4,
                          "batch_size": 256, "bc_coef": 1.0, "bc_final": 0.01,
                          "critic_warmup_iters": 0, "ent_coef": 0.003, "log_std_init": -0.5,
                          "target_kl": 0.5, "select_every": 60, "select_seed": SELECT_SEED,
                          "keep": "best"}


def ppo_config(kind: str, cfg: PipelineConfig) -> PPOConfig:
    """The :class:`~navkit.learning.ppo.PPOConfig` of the PPO stage ``kind``: PPOConfig's
    defaults (the A1 kinds over :data:`A1_PPO`, with the imitation stages' selection size;
    DRL-VO and DRL select on PPOConfig's larger one), the workers and the selection legs of
    the imitation stages, then ``cfg.ppo`` / ``cfg.a1_ppo``. The update keeps PPOConfig's
    own torch threads (2: it runs while the rollout workers wait), not the imitation fits'
    (1: they run beside busy workers). ``navkit bench train`` measures this configuration."""
    from navkit.learning.ppo import PPOConfig

    shared = {"workers": cfg.imitation.workers, "select_goals": cfg.imitation.select_goals}
    if kind in A1_KINDS:
        return PPOConfig(**{**shared, "select_trials": cfg.imitation.select_trials, **A1_PPO,
                            **cfg.a1_ppo})
    return PPOConfig(**{**shared, "teacher_view": cfg.imitation.teacher_view, **cfg.ppo})


def stage_a1(out: Path, kind: str, cfg: PipelineConfig, progress: Progress = no_progress,
             command: str = "") -> dict[str, Any]:
    """PPO for the A1 baseline ``kind`` (``a1-rd`` or ``a1-rc``) from scratch; its summary
    also records the machine and ``command`` (shipping reads them when the stage ran
    outside ``navkit train all``)."""
    from navkit.learning.ppo import train_ppo

    done = _summary(out / kind)
    if done:
        return done
    summary = train_ppo(out, kind, None, ppo_config(kind, cfg), progress)
    return _write_summary(out / kind, summary | {"command": command,
                                                 "machine": machine_info()})


def stage_ppo(out: Path, kind: str, cfg: PipelineConfig, progress: Progress = no_progress
              ) -> dict[str, Any]:
    """PPO for ``kind`` from the DAgger policy (scored again on PPO's own selection trials
    as its step 0)."""
    from navkit.learning.ppo import train_ppo

    done = _summary(out / kind)
    if done:
        return done
    assert _summary(out / "dagger") is not None
    return train_ppo(out, kind, out / "dagger" / "best.pt", ppo_config(kind, cfg), progress)


def run_all(out: Path, cfg: PipelineConfig | None = None, progress: Progress = no_progress,
            do_ship: bool = True, command: str = "") -> dict[str, Any]:
    """Every stage in order (each skipped when its summary exists), then shipping;
    ``pipeline.json`` records the command, the machine and each stage's wall time, and each
    sitting's start (UTC), command, commit and machine."""
    cfg = cfg or PipelineConfig()
    out.mkdir(parents=True, exist_ok=True)
    record_path = out / "pipeline.json"
    machine = machine_info()
    record = json.loads(record_path.read_text()) if record_path.exists() else {
        "command": command, "config": asdict(cfg), "machine": machine, "sittings": 0,
        "stages": {}}
    record["sittings"] += 1
    # a run may span sittings on other commits or machines: each one is recorded
    record.setdefault("sitting_log", []).append(
        {"sitting": record["sittings"], "started": time.strftime("%Y-%m-%dT%H:%M:%SZ",
                                                                  time.gmtime()),
         "command": command, **machine})
    record_path.write_text(json.dumps(record, indent=1))
    stages: list[tuple[str, Callable[[], dict[str, Any]]]] = [
        ("demos", lambda: stage_demos(out, cfg.imitation, progress)),
        ("cnn", lambda: stage_cnn(out, cfg.imitation, progress)),
        ("dagger", lambda: stage_dagger(out, cfg.imitation, progress))]
    stages += [(k, lambda k=k: stage_ppo(out, k, cfg, progress)) for k in cfg.kinds]
    stages += [(k, lambda k=k: stage_a1(out, k, cfg, progress, command))
               for k in cfg.a1_kinds]
    for name, run in stages:
        summary = run()
        record["stages"][name] = {"wall_s": summary.get("wall_s"),
                                  "steps": summary.get("steps"),
                                  "best": summary.get("best")}
        record_path.write_text(json.dumps(record, indent=1))
    record["wall_s"] = sum(float(s["wall_s"] or 0.0) for s in record["stages"].values())
    record_path.write_text(json.dumps(record, indent=1))
    if do_ship:
        record["shipped"] = [str(p) for p in ship(out, ("cnn",) + tuple(cfg.kinds)
                                                  + tuple(cfg.a1_kinds))]
    return record


#: The stages whose kept files ``ship`` copies into the package.
SHIPPED_KINDS: tuple[str, ...] = ("cnn", "drlvo", "drl", "a1-rd", "a1-rc")


def ship(out: Path, kinds: tuple[str, ...] = SHIPPED_KINDS,
         dest: Path | None = None) -> list[Path]:
    """Copy ``out/<kind>/best.pt`` into the package weights folder as ``<kind>-<network>.pt``
    with a manifest entry: the pipeline's command, commit, machine and wall time, the stage's
    configuration, environment steps, the selection that kept the file and the record's
    ``notes`` (what was done to the run folder by hand, if anything)."""
    from navkit.learning import WEIGHTS_DIR
    from navkit.learning.weight_files import load_policy, write_manifest_entry

    dest = dest or WEIGHTS_DIR
    dest.mkdir(parents=True, exist_ok=True)
    record_path = out / "pipeline.json"
    record = json.loads(record_path.read_text()) if record_path.exists() else {}
    demos = _summary(out / "demos") or {}
    dagger = _summary(out / "dagger") or {}
    shipped = []
    for kind in kinds:
        src = out / kind / "best.pt"
        if not src.exists():
            continue
        summary = _summary(out / kind) or {}
        _, _, info = load_policy(src, check_manifest=False)
        target = dest / f"{kind}-{info['network']}.pt"
        shutil.copyfile(src, target)
        entry = {"kind": kind, "network": info["network"], "format": info["format"],
                 "features": info["features"],
                 "command": record.get("command") or summary.get("command"),
                 "machine": record.get("machine") or summary.get("machine"),
                 "sittings": record.get("sitting_log"),
                 "pipeline_wall_s": record.get("wall_s"),
                 "wall_s": summary.get("wall_s"), "training": summary.get("config"),
                 "selected_by": summary.get("best")}
        if record.get("notes"):  # what was done to the run folder by hand, if anything
            entry["notes"] = record["notes"]
        if kind in A1_KINDS:
            entry["steps"] = {"ppo_env_steps_total": summary.get("steps"),
                              "ppo_env_steps_selected": (summary.get("best") or {}).get(
                                  "steps")}
            entry["init"] = summary.get("init")
            write_manifest_entry(target, entry)
            shipped.append(target)
            continue
        entry["demos"] = {k: demos.get(k) for k in ("trials", "samples", "teacher_success")}
        if kind == "cnn":
            entry["steps"] = {"demo_samples": summary.get("samples"),
                              "epochs": len(summary.get("epochs", []))}
        else:
            entry["steps"] = {"ppo_env_steps_total": summary.get("steps"),
                              "ppo_env_steps_selected": (summary.get("best") or {}).get(
                                  "steps")}
            entry["init"] = {"dagger_best": dagger.get("best"),
                             "dagger_rounds": [{k: r.get(k) for k in (
                                 "round", "beta", "samples", "samples_total", "kept")}
                                 | {"success": r["score"]["success"]}
                                 for r in dagger.get("rounds", [])]}
        write_manifest_entry(target, entry)
        shipped.append(target)
    return shipped


__all__ = ["A1_PPO", "DEFAULT_OUT", "ImitationConfig", "PipelineConfig", "machine_info",
           "ppo_config", "run_all", "ship", "stage_a1", "stage_cnn", "stage_dagger",
           "stage_demos", "stage_ppo"]
