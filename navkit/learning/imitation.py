"""Imitation over protocol trials: a classical teacher's demonstrations and DAgger rounds.

The learned planners are taught on the evaluation's own legs: every training trial is a
protocol trial (:func:`navkit.eval.protocol.run_trial`: one continuous crowd run, a leg per
goal, a leg ends on contact, at the goal or at the protocol's timeout, MHT perception at
10 Hz), in a training world with a random goal sequence (:func:`random_goal_sequence`) and a
random crowd size. At each decision a :class:`LabellingPlanner` hands the planner's
Observation to the teacher and records the learner's DRL-VO features of that same
Observation with the teacher's command as the label; the leg is driven by the teacher or by
the learner.

The teacher (``rvo``, :mod:`navkit.planners.rvo`) is a strong classical planner under the
protocol (0.83 success with MHT at lobby 35, docs/evaluation.md); it decides in ~0.2 ms and is
a deterministic function of the Observation, so a regression can fit it without averaging
modes. What it reads (``teacher_view``, :data:`TEACHER_VIEWS`):

- ``mht``: the learner's own Observation;
- ``ground-truth``: the same Observation with every true pedestrian as a track (privileged
  pedestrians as in Chen, Zhou, Koltun & Kraehenbuehl, "Learning by Cheating", CoRL 2019);
- ``tracked-truth``: the learner's MHT tracks, each one paired with a true pedestrian
  (:func:`~navkit.tracking.metrics.gated_assignment` within :data:`TRACK_GATE_M`) carrying
  that pedestrian's true position and velocity; tracks without a pedestrian are dropped and
  pedestrians the tracker missed are not added, so the teacher knows exactly the pedestrians
  the learner knows of, without the tracker's errors;
- ``sensed-truth``: the true pedestrians the learner's sensors show at this decision, with
  their true states: those of ``tracked-truth``, and every pedestrian that a return of the
  newest scan lies on (within :data:`SCAN_HIT_M` of its centre), tracked or not. The camera
  sees 90 deg ahead, the lidar much more; a pedestrian that walks at the robot from the side
  is in the learner's lidar history but often not in its tracks, and this view lets the
  teacher avoid exactly those.

- demonstrations: the teacher drives every leg (the supervised CNN's data);
- DAgger (Ross, Gordon & Bagnell, "A Reduction of Imitation Learning and Structured
  Prediction to No-Regret Online Learning", AISTATS 2011): the learner drives a leg with
  probability ``1 - beta`` (the teacher otherwise, per leg), the teacher labels every state,
  all rounds' data are aggregated and the learner is refitted.

Training trials use seeds from ``TRAIN_SEED`` on and random goal sequences, the reported
evaluation uses the worlds' fixed sequences with seed 0, and checkpoints are selected on
protocol trials of the lobby's fixed sequence with seeds from ``SELECT_SEED`` on
(:func:`protocol_score`): three disjoint sets. The four unseen worlds (autolab, cumberland,
freiburg, square) are never used.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from navkit.contract import Tracks
from navkit.learning.demos import DemoBuffer, DemoSet
from navkit.learning.env import command_to_action
from navkit.learning.features import FeatureConfig, drlvo_features
from navkit.planners.base import Command, Planner
from navkit.tracking.metrics import gated_assignment

TEACHER = "rvo"
#: what the teacher reads (see the module's docstring)
TEACHER_VIEWS = ("mht", "ground-truth", "tracked-truth", "sensed-truth")
#: the largest distance at which a track and a true pedestrian are the same person [m] (the
#: protocol's CLEAR MOT match threshold)
TRACK_GATE_M = 1.0
#: a scan return this close to a true pedestrian's centre [m] shows that pedestrian (its
#: 0.35 m radius, plus range noise and odometry drift)
SCAN_HIT_M = 0.45
#: Training worlds and their crowd-size ranges; ``office`` is the family of generated office
#: floors (``office-<k>`` for trial k, :mod:`navkit.world.offices`). The unseen test worlds
#: are never used.
TRAIN_WORLDS: dict[str, tuple[int, int]] = {"lobby": (5, 55), "office": (5, 35),
                                            "hallway": (5, 35), "open": (5, 30)}
#: the network the training stages fit unless told otherwise: the set encoder of the
#: pedestrians (docs/learning.md, "Session 16" and "Session 17")
TRAIN_NETWORK = "cpu-set"
TRAIN_SEED = 10_000_000
SELECT_SEED = 20_000_000
Progress = Callable[[float, float, str], None]


def no_progress(done: float, total: float, desc: str) -> None:
    """The default progress callback: reports nothing."""


def append_log(path: Path, record: dict[str, Any]) -> None:
    """Append one JSON line to a stage's ``log.jsonl``."""
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(record) + "\n")


# --------------------------------------------------------------------------- trials


@dataclass(frozen=True)
class TrialSpec:
    """One training trial: a world, a crowd size, the number of legs and a seed (which also
    draws the random goal sequence)."""

    world: str
    peds: int
    goals: int
    seed: int


def training_trials(count: int, first: int, goals: int = 10,
                    worlds: dict[str, tuple[int, int]] | None = None) -> list[TrialSpec]:
    """Trials ``first .. first + count - 1`` of the training distribution: a third in the
    lobby, a third on generated office floors (a new floor each trial), the rest in the other
    worlds in turn; crowd sizes uniform in each world's range. Trial ``k`` depends on ``k``
    only."""
    worlds = worlds or TRAIN_WORLDS
    main = [n for n in ("lobby", "office") if n in worlds]
    others = [n for n in sorted(worlds) if n not in main] or main
    out = []
    for k in range(first, first + count):
        rng = np.random.default_rng([TRAIN_SEED, k])
        slot = k % 3
        name = main[slot] if slot < len(main) else others[(k // 3) % len(others)]
        lo, hi = worlds[name]
        world = f"office-{k}" if name == "office" else name
        out.append(TrialSpec(world, int(rng.integers(lo, hi + 1)), goals, TRAIN_SEED + k))
    return out


def random_goal_sequence(scenario: Any, rng: np.random.Generator, count: int,
                         step_min: float = 4.2, step_max: float = 7.0,
                         clearance: float = 0.8, margin: float = 1.0) -> list[tuple[float, float]]:
    """``count`` goals in free space (``clearance`` [m] from the static map) inside the box
    of the world's own goals grown by ``margin`` [m], each ``step_min``-``step_max`` [m] from
    the one before (the original's 4.2-7 m training goals) and reachable from it."""
    from navkit.world.static_world import static_world

    _, grid, _ = static_world(scenario)
    goals = np.asarray(scenario.goals, dtype=float)
    lo, hi = goals.min(axis=0) - margin, goals.max(axis=0) + margin
    ii, jj = np.nonzero(grid.clearance >= clearance)
    xs = grid.origin[0] + (jj + 0.5) * grid.resolution
    ys = grid.origin[1] + (ii + 0.5) * grid.resolution
    keep = (xs >= lo[0]) & (xs <= hi[0]) & (ys >= lo[1]) & (ys <= hi[1])
    free = np.stack([xs[keep], ys[keep]], axis=1)
    if len(free) == 0:
        raise ValueError(f"world {scenario.name!r} has no free cell with {clearance} m "
                         "clearance near its goals")
    start = np.asarray(scenario.robot.start[:2], dtype=float)
    seq: list[tuple[float, float]] = []
    prev = start
    inflation = 0.35
    while len(seq) < count:
        d = np.hypot(*(free - prev).T)
        cand = np.flatnonzero((d >= step_min) & (d <= step_max))
        if len(cand) == 0:
            cand = np.arange(len(free))
        for _ in range(20):
            g = free[cand[rng.integers(len(cand))]]
            if grid.plan((prev[0], prev[1]), (g[0], g[1]), inflation) is not None:
                break
        seq.append((float(g[0]), float(g[1])))
        prev = g
    return seq


def trial_task(spec: TrialSpec, planner: str = TEACHER, params: dict[str, Any] | None = None,
               random_goals: bool = True, perception: str = "mht") -> Any:
    """The protocol TrialTask of a training trial (MHT perception by default, the protocol's
    definitions); with ``random_goals`` the world's goals are replaced by a random sequence
    drawn from the trial's seed."""
    from navkit.eval.config import EvalConfig, scenario_digest
    from navkit.eval.task import TrialTask
    from navkit.world.catalog import load_world

    scenario = load_world(spec.world)
    if random_goals:
        rng = np.random.default_rng([spec.seed, 1])
        goals = random_goal_sequence(scenario, rng, spec.goals)
        scenario = scenario.model_copy(update={"goals": goals})
    sj = scenario.model_dump_json()
    cfg = EvalConfig(planner=planner, planner_params=dict(params or {}), world=spec.world,
                     world_digest=scenario_digest(scenario), peds=spec.peds, perception=perception,
                     goals=spec.goals, seed=spec.seed)
    return TrialTask(cfg, sj, 0)


# --------------------------------------------------------------------------- labelling


class TeacherLabels:
    """The teacher's command at each decision, on what ``view`` (:data:`TEACHER_VIEWS`)
    shows it; the privileged views read the ground-truth Observation that :meth:`see_truth`
    received for the same decision (``run_trial(..., truth_to=labels.truth_to)``)."""

    def __init__(self, teacher: Planner, view: str = "mht"):
        self.teacher, self.view = teacher, view
        self.privileged = check_teacher_view(view)
        self.truth_obs_: Any = None

    def see_truth(self, obs: Any) -> None:
        """The ground-truth Observation of the coming decision."""
        self.truth_obs_ = obs

    @property
    def truth_to(self) -> Callable[[Any], None] | None:
        """What ``run_trial`` hands the ground truth to (None: not privileged)."""
        return self.see_truth if self.privileged else None

    def label(self, obs: Any, truth: Any = None) -> Command:
        """The teacher's command at ``obs``; a privileged view reads ``truth`` (default: the
        ground truth :meth:`see_truth` received for this decision)."""
        if not self.privileged:
            return self.teacher.act(obs)
        truth = truth if truth is not None else self.truth_obs_
        if truth is None or truth.step != obs.step:
            raise RuntimeError("privileged teacher without the decision's ground truth: run "
                               "the trial with truth_to=see_truth")
        if self.view == "tracked-truth":
            truth = dataclasses.replace(obs, tracks=tracked_truth(obs.tracks, truth.tracks))
        elif self.view == "sensed-truth":
            truth = dataclasses.replace(obs, tracks=sensed_truth(obs, truth.tracks))
        return self.teacher.act(truth)


def tracked_truth(tracks: Tracks, truth: Tracks, gate: float = TRACK_GATE_M) -> Tracks:
    """The ``tracks`` that have a true pedestrian within ``gate`` [m] (one-to-one), each with
    that pedestrian's true position and velocity and its own id, covariance and age; both in
    the same frame."""
    rows, cols = gated_assignment(tracks.positions, truth.positions, gate)
    return Tracks(tracks.ids[rows], truth.positions[cols], truth.velocities[cols],
                  tracks.covariances[rows], tracks.ages[rows])


def sensed_truth(obs: Any, truth: Tracks, gate: float = TRACK_GATE_M,
                 hit: float = SCAN_HIT_M) -> Tracks:
    """The true pedestrians ``truth`` (robot frame) that ``obs`` shows: paired with one of its
    tracks within ``gate`` [m], or with a return of its newest scan within ``hit`` [m] of
    their centre; their own ids and true states, in ``truth``'s order."""
    shown = np.zeros(len(truth), dtype=bool)
    shown[gated_assignment(obs.tracks.positions, truth.positions, gate)[1]] = True
    points = obs.scan.points()
    if len(points) and len(truth):
        shown |= cKDTree(points).query(truth.positions, distance_upper_bound=hit)[0] < hit
    return Tracks(truth.ids[shown], truth.positions[shown], truth.velocities[shown],
                  truth.covariances[shown], truth.ages[shown])


class LabellingPlanner(Planner):
    """Drives a leg with the teacher or the learner and records, at every decision, the
    learner's features of the Observation and the teacher's command on it (normalised as the
    policy's action, :func:`~navkit.learning.env.command_to_action`). The teacher reads
    ``teacher_view`` (:class:`TeacherLabels`; a privileged view needs the trial run with
    ``truth_to=rec.labels.truth_to``). Not registered."""

    def __init__(self, teacher: Planner, learner: Planner | None, beta: float, seed: int,
                 features: FeatureConfig | None = None, v_scale: float = 0.5,
                 w_scale: float = 2.0, student: Any = None, teacher_view: str = "mht",
                 crossings: float = 0.0):
        super().__init__()
        #: synthetic samples per decision: with this probability a decision also records
        #: the teacher's label of its Observation with a crossing pedestrian added
        #: (:mod:`navkit.learning.augment`); the leg is driven on the recorded Observation
        self.crossings = float(crossings)
        self.crossing_rng = np.random.default_rng([seed, 2])
        self.teacher, self.learner, self.beta = teacher, learner, float(beta)
        self.labels = TeacherLabels(teacher, teacher_view)
        #: a learned planner configured as it will be deployed (e.g. ``barn=True``): when
        #: given, its ``features_of`` and ``action_of`` record the sample instead of
        #: ``features``, ``v_scale`` and ``w_scale``
        self.student = student
        self.features = features or FeatureConfig()
        self.v_scale, self.w_scale = v_scale, w_scale
        self.buffer = DemoBuffer()
        self.driver_rng = np.random.default_rng(seed)
        self.legs_driven_by: list[str] = []

    def reset(self, robot: Any, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        self.teacher.reset(robot, goal, seed=seed)
        if self.learner is not None:
            self.learner.reset(robot, goal, seed=seed)
        if self.student is not None and self.student is not self.learner:
            self.student.reset(robot, goal, seed=seed)
        teach = self.learner is None or self.driver_rng.random() < self.beta
        self.drive_teacher_ = teach
        self.legs_driven_by.append("teacher" if teach else "learner")
        self.buffer.current_episode = len(self.legs_driven_by) - 1

    def act(self, obs: Any) -> Command:
        label = self.labels.label(obs)
        self._record(obs, label)
        if self.crossings > 0 and self.crossing_rng.random() < self.crossings:
            self._record_crossing(obs)
        if self.drive_teacher_ or self.learner is None:
            return label
        return self.learner.act(obs)

    def _record(self, obs: Any, label: Command) -> None:
        if self.student is None:
            self.buffer.add(drlvo_features(obs, self.features),
                            command_to_action(label.v, label.w, self.v_scale, self.w_scale))
        else:
            self.buffer.add(self.student.features_of(obs),
                            self.student.action_of(obs, label.v, label.w))

    def _record_crossing(self, obs: Any) -> None:
        """One synthetic sample: ``obs`` (and its ground truth, for a privileged teacher)
        with a crossing pedestrian, labelled by the teacher."""
        from navkit.learning.augment import augmented

        truth = self.labels.truth_obs_ if self.labels.privileged else None
        made = augmented(obs, truth, self.crossing_rng)
        if made is not None:
            seen, seen_truth = made
            self._record(seen, self.labels.label(seen, seen_truth))


def learner_planner(weights: str | None) -> Planner | None:
    """The learned planner of a weight file (of the kind the file was trained as)."""
    if weights is None:
        return None
    from navkit.learning.weight_files import load_policy
    from navkit.planners.base import get_planner

    _, _, info = load_policy(weights, check_manifest=False)
    return get_planner(info["kind"])(weights=weights, network=info["network"], threads=1)


def labelled_trial(job: tuple[TrialSpec, str | None, float, str],
                   teacher_view: str = "mht", crossings: float = 0.0) -> dict[str, Any]:
    """Worker: one labelled training trial -> a shard file and its legs' outcomes; the
    teacher reads ``teacher_view`` (:data:`TEACHER_VIEWS`); ``crossings``: synthetic
    crossing-pedestrian samples per decision (:class:`LabellingPlanner`)."""
    from navkit.eval.protocol import resolve_planner, run_trial

    spec, learner_weights, beta, out = job
    rec = LabellingPlanner(resolve_planner(TEACHER)(), learner_planner(learner_weights), beta,
                           seed=spec.seed, teacher_view=teacher_view, crossings=crossings)
    result = run_trial(trial_task(spec), planner=rec, truth_to=rec.labels.truth_to)
    return write_shard(rec, result, spec, out)


def check_teacher_view(view: str) -> bool:
    """Whether ``view`` (one of :data:`TEACHER_VIEWS`) needs the true pedestrians; an unknown
    view is a ValueError naming the choices."""
    if view not in TEACHER_VIEWS:
        raise ValueError(f"unknown teacher view {view!r}: choose one of "
                         f"{', '.join(TEACHER_VIEWS)}")
    return view != "mht"


def write_shard(rec: LabellingPlanner, result: Any, spec: TrialSpec, out: str
                ) -> dict[str, Any]:
    """Store a labelled trial's samples in the shard ``out`` (written whole, then renamed)
    and return its record for ``collect.json``: samples, and each leg's outcome and driver."""
    arrays = rec.buffer.arrays()
    tmp = out + ".tmp.npz"
    np.savez(tmp, **arrays)
    Path(tmp).replace(out)
    legs = [{"outcome": leg.outcome, "driver": rec.legs_driven_by[i]
             if i < len(rec.legs_driven_by) else None,
             "static": bool(leg.metrics.get("collision_kind") == "static")}
            for i, leg in enumerate(result.legs)]
    return {"file": out, "samples": len(rec.buffer), "world": spec.world, "peds": spec.peds,
            "seed": spec.seed, "legs": legs, "error": result.error}


def pool_map(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int,
             on_result: Callable[[Any], None], tasks_per_worker: int = 8) -> None:
    """``fn`` over ``jobs`` in ``workers`` spawned processes (in order of completion), each
    process replaced after ``tasks_per_worker`` jobs (a fresh one costs a few seconds of
    imports: short jobs take more)."""
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers, maxtasksperchild=tasks_per_worker) as pool:
            for res in pool.imap_unordered(fn, jobs):
                on_result(res)
    else:
        for job in jobs:
            on_result(fn(job))


def collect(out_dir: Path, trials: Sequence[TrialSpec], learner: str | None, beta: float,
            workers: int = 2, progress: Progress = no_progress, desc: str = "collect",
            worker: Callable[[Any], dict[str, Any]] = labelled_trial,
            tasks_per_worker: int = 8) -> dict[str, Any]:
    """Labelled trials into ``out_dir`` (one shard a trial, ``collect.json``); shards already
    there are kept, so an interrupted collection resumes. ``worker`` runs one job
    ``(spec, learner, beta, shard)`` (picklable: the pool sends it to its processes).
    Returns the meta data."""
    out_dir.mkdir(parents=True, exist_ok=True)
    meta_path = out_dir / "collect.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"shards": {}}
    t0 = time.perf_counter()
    wall0 = float(meta.get("wall_s", 0.0))
    jobs = []
    for spec in trials:
        f = str(out_dir / f"trial-{spec.seed}.npz")
        if f in meta["shards"] and Path(f).exists():
            continue
        jobs.append((spec, learner, beta, f))
    total = len(trials)

    def done(res: dict[str, Any]) -> None:
        meta["shards"][res["file"]] = res
        meta["wall_s"] = wall0 + time.perf_counter() - t0
        meta_path.write_text(json.dumps(meta, indent=1))
        progress(len(meta["shards"]), total, desc)

    progress(total - len(jobs), total, desc)
    pool_map(worker, jobs, workers, done, tasks_per_worker)
    meta["wall_s"] = wall0 + time.perf_counter() - t0
    legs = [leg for s in meta["shards"].values() for leg in s["legs"]]
    meta["samples"] = sum(s["samples"] for s in meta["shards"].values())
    for who in ("teacher", "learner"):
        mine = [leg for leg in legs if leg["driver"] == who]
        meta[f"{who}_legs"] = len(mine)
        meta[f"{who}_success"] = (float(np.mean([leg["outcome"] == "success" for leg in mine]))
                                  if mine else None)
    meta_path.write_text(json.dumps(meta, indent=1))
    return meta


def shard_files(out_dir: Path) -> list[Path]:
    """The shards recorded in ``out_dir/collect.json``, in trial order."""
    meta = json.loads((out_dir / "collect.json").read_text())
    return sorted((Path(f) for f in meta["shards"]), key=lambda p: p.name)


# --------------------------------------------------------------------------- fitting


def load_state(path: Path) -> Any:
    """A training checkpoint written by this module or :mod:`navkit.learning.ppo` (tensors in
    plain containers), read with ``torch.load(weights_only=True)``: nothing in it can run
    code. Raises :class:`~navkit.learning.weight_files.WeightsError` naming the file otherwise."""
    import torch

    from navkit.learning.weight_files import WeightsError

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for foreign or damaged files
        raise WeightsError(f"training checkpoint {path} is not a weights-only state dict "
                           f"(refused, nothing of it was run): {type(exc).__name__}: "
                           f"{str(exc).splitlines()[0][:160]}") from exc



@dataclass
class FitConfig:
    """Supervised regression of the teacher's normalised actions (MSE)."""

    network: str = TRAIN_NETWORK
    epochs: int = 4
    batch_size: int = 256
    lr: float = 1e-3
    lr_final: float = 1e-4
    """cosine decay of the learning rate to this value over the epochs"""
    weight_decay: float = 1e-4
    val_share: float = 0.05
    seed: int = 0
    stop_weight: float = 1.0
    """weight of a sample whose label stops the robot (normalised speed below
    ``STOP_LABEL``, i.e. under 0.125 m/s) against 1 for every other sample; 1 is the plain
    MSE, 3 the default of sessions 5-16 (docs/learning.md, "The brake-weighted imitation
    loss")"""


#: Normalised speed labels below this (a0 = -0.5, v < 0.125 m/s at v_scale 0.5) are "stop".
STOP_LABEL = -0.5


def label_weights(labels: Any, stop_weight: float) -> Any:
    """Per-sample weights (B,) of the imitation loss for normalised labels (B, 2): a label
    with speed below :data:`STOP_LABEL` weighs ``stop_weight``, every other 1. The teacher
    stops in about 13 % of its decisions and drives at full speed in about 60 %; with equal
    weights the regression of that two-peaked speed kept the learner rolling at 0.17 m/s on
    average where the teacher stopped."""
    return 1.0 + (stop_weight - 1.0) * (labels[:, 0] < STOP_LABEL).to(labels.dtype)


def weighted_mse(pred: Any, labels: Any, stop_weight: float) -> Any:
    """The imitation loss: the mean over samples of ``label_weights * |pred - labels|^2 / 2``
    (``stop_weight`` 1: the plain MSE over both action components)."""
    w = label_weights(labels, stop_weight)
    return (w * ((pred - labels) ** 2).sum(dim=1)).mean() / 2


def fit_policy(stage: Path, files: Sequence[Path], cfg: FitConfig, kind: str,
               init: Path | None = None, threads: int = 2, progress: Progress = no_progress,
               desc: str = "fit", features: FeatureConfig | None = None) -> dict[str, Any]:
    """Fit an ActorCritic's mean action to the labels in ``files``; writes
    ``stage/epoch-<k>.pt`` weight files (recording ``features``, how the samples were built;
    default the paper's :class:`FeatureConfig`) and ``stage/fit.json``. Resumable by epoch
    (state dicts loaded with ``weights_only=True``, the rest as JSON)."""
    import torch

    from navkit.learning.networks import ActorCritic, set_encoder_points
    from navkit.learning.weight_files import load_policy, save_policy

    torch.set_num_threads(threads)
    stage.mkdir(parents=True, exist_ok=True)
    state_path = stage / "fit.json"
    state: dict[str, Any] = (json.loads(state_path.read_text()) if state_path.exists()
                             else {"epochs": [], "wall_s": 0.0})
    ds = DemoSet.load([str(f) for f in files])
    train_idx, val_idx = ds.split(cfg.val_share, cfg.seed)
    torch.manual_seed(cfg.seed)
    model = ActorCritic(cfg.network, critic=True)
    points = set_encoder_points(model)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    done_epochs = len(state["epochs"])
    if done_epochs:
        last, _, _ = load_policy(stage / f"epoch-{done_epochs}.pt", check_manifest=False)
        model.load_state_dict(last.state_dict())
        opt_path = stage / "optimizer.pt"
        if opt_path.exists():
            opt.load_state_dict(load_state(opt_path))
    elif init is not None:
        start, _, _ = load_policy(init, check_manifest=False)
        model.load_state_dict(start.state_dict(), strict=False)
    feats = features or FeatureConfig()
    t0 = time.perf_counter()
    wall0 = float(state["wall_s"])
    n_batches = int(math.ceil(len(train_idx) / cfg.batch_size))
    for epoch in range(done_epochs, cfg.epochs):
        rng = np.random.default_rng([cfg.seed, epoch])
        perm = rng.permutation(train_idx)
        model.train()
        losses = []
        for b in range(n_batches):
            step = epoch * n_batches + b
            frac = step / max(1, cfg.epochs * n_batches)
            lr = cfg.lr_final + 0.5 * (cfg.lr - cfg.lr_final) * (1 + math.cos(math.pi * frac))
            for g in opt.param_groups:
                g["lr"] = lr
            idx = perm[b * cfg.batch_size:(b + 1) * cfg.batch_size]
            loss = weighted_mse(model(ds.network_input(idx, points)),
                                torch.from_numpy(ds.action[idx]), cfg.stop_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
            progress(step + 1, cfg.epochs * n_batches, desc)
        model.eval()
        with torch.no_grad():
            vl = []
            for k in range(0, len(val_idx), 1024):
                idx = val_idx[k:k + 1024]
                vl.append(float(((model(ds.network_input(idx, points))
                                  - torch.from_numpy(ds.action[idx])) ** 2).sum()) / 2)
        path = save_policy(model, stage / f"epoch-{epoch + 1}.pt", kind, feats,
                           {"epoch": epoch + 1, "samples": len(ds)})
        tmp = stage / "optimizer.tmp"
        torch.save(opt.state_dict(), tmp)
        tmp.replace(stage / "optimizer.pt")
        state["epochs"].append({"epoch": epoch + 1, "file": str(path),
                                "train_mse": float(np.mean(losses)),
                                "val_mse": sum(vl) / max(1, len(val_idx))})
        state["wall_s"] = wall0 + time.perf_counter() - t0
        state["samples"] = len(ds)
        state_path.write_text(json.dumps(state, indent=1))
    return state


# --------------------------------------------------------------------------- selection


def _scored_trial(job: tuple[str, dict[str, Any], int, int, int, int]
                  ) -> list[dict[str, Any]]:
    from navkit.eval.protocol import run_trial

    kind, params, peds, goals, seed, trial = job
    spec = TrialSpec("lobby", peds, goals, seed + trial)
    res = run_trial(trial_task(spec, planner=kind, params=params, random_goals=False))
    return [{"trial": trial, "leg": i, "outcome": leg.outcome,
             "kind": leg.metrics.get("collision_kind"),
             "speed": leg.metrics.get("avg_speed_mps"), "error": leg.metrics.get("error")}
            for i, leg in enumerate(res.legs)]


def protocol_score(weights: Path, kind: str, trials: int = 2, peds: int = 35,
                   workers: int = 2, goals: int = 25, seed: int = SELECT_SEED
                   ) -> dict[str, Any]:
    """Success, collision (pedestrian, static) and timeout rates of a weight file on protocol
    trials of the lobby's goal sequence (its first ``goals``) at ``peds`` pedestrians, MHT,
    trial seeds ``seed``, ``seed + 1``, ... (default ``SELECT_SEED``: the imitation stages';
    disjoint from training and from the reported seed 0). ``outcomes`` holds each leg's
    success as ``1`` or ``0`` in the order of trial and leg, so that two files' scores on the
    same trials pair leg for leg (:func:`resolved_worse`)."""
    from navkit.learning.weight_files import load_policy

    _, _, info = load_policy(weights, check_manifest=False)
    params = {"weights": str(weights), "network": info["network"], "threads": 1}
    legs: list[dict[str, Any]] = []
    pool_map(_scored_trial, [(kind, params, peds, goals, seed, t) for t in range(trials)],
             workers, legs.extend)
    legs.sort(key=lambda leg: (leg.get("trial", 0), leg.get("leg", 0)))
    errors = [leg["error"] for leg in legs if leg["outcome"] == "error"]
    if legs and len(errors) == len(legs):  # a file the planner cannot drive: no score at all
        raise ValueError(f"{weights}: every selection leg of {kind} ended in an error, "
                         f"e.g. {errors[0]}")
    n = max(1, len(legs))
    speeds = [leg["speed"] for leg in legs if leg["speed"] is not None]
    return {"legs": len(legs),
            "success": sum(leg["outcome"] == "success" for leg in legs) / n,
            "collision_pedestrian": sum(leg["kind"] == "pedestrian" for leg in legs) / n,
            "collision_static": sum(leg["kind"] == "static" for leg in legs) / n,
            "timeout": sum(leg["outcome"] == "timeout" for leg in legs) / n,
            "errors": len(errors), "speed_mps": float(np.mean(speeds)) if speeds else None,
            "outcomes": "".join("1" if leg["outcome"] == "success" else "0" for leg in legs)}


def better(a: dict[str, Any] | None, b: dict[str, Any] | None) -> bool:
    """Whether score ``a`` beats ``b``: higher success, then fewer static collisions, then a
    higher mean speed (the protocol's secondary metric; scores on the same 300 legs tie in
    success often, and a tie kept the earlier candidate before session 17)."""
    if b is None:
        return a is not None
    if a is None:
        return False

    def key(s: dict[str, Any]) -> tuple[float, float, float]:
        return s["success"], -s["collision_static"], s.get("speed_mps") or 0.0

    return key(a) > key(b)


def resolved_worse(a: dict[str, Any], b: dict[str, Any], p_max: float = 0.05) -> bool:
    """Whether score ``a`` is below ``b`` by a margin their paired legs resolve: lower
    success, and McNemar's exact test (:func:`navkit.eval.stats.mcnemar_exact`) over the legs
    both scored (``outcomes`` of :func:`protocol_score`, the same trials) with p < ``p_max``.
    Scores without paired outcomes (or of different legs) are never resolved."""
    from navkit.eval.stats import mcnemar_exact

    xa, xb = a.get("outcomes") or "", b.get("outcomes") or ""
    if not xa or len(xa) != len(xb) or a["success"] >= b["success"]:
        return False
    test = mcnemar_exact([c == "1" for c in xa], [c == "1" for c in xb])
    return test["p_value"] < p_max


__all__ = ["FitConfig", "LabellingPlanner", "SCAN_HIT_M", "SELECT_SEED", "STOP_LABEL",
           "TEACHER", "TEACHER_VIEWS", "TRACK_GATE_M", "TRAIN_NETWORK", "TRAIN_SEED",
           "TRAIN_WORLDS",
           "TeacherLabels", "TrialSpec", "append_log", "better", "check_teacher_view",
           "collect", "fit_policy", "label_weights", "labelled_trial", "learner_planner",
           "load_state",
           "no_progress", "pool_map", "protocol_score", "random_goal_sequence",
           "resolved_worse",
           "sensed_truth", "shard_files", "tracked_truth", "training_trials", "trial_task",
           "weighted_mse", "write_shard"]
