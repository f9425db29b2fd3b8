"""Expert demonstrations for the supervised CNN, and the episode loop shared with evaluation.

:func:`run_episode` drives one episode of :class:`~navkit.learning.env.DRLVOEnv` with any
navkit Planner (the planner sees ``env.observation_``, or the privileged
``env.privileged_observation()``). :func:`collect_demos` runs the
:class:`~navkit.learning.expert.ExpertPlanner` with the true pedestrians in the training task
(lobby, 34 pedestrians) and records, at every step, the learner's DRL-VO observation (built
from the camera-limited view the learned planner will have) and the expert's command as a
normalised action.

To cover the states a learner drifts into (Laskey et al., "DART: Noise Injection for Robust
Imitation Learning", CoRL 2017), a share of the episodes executes the expert's action plus
temporally correlated noise (an Ornstein-Uhlenbeck process) while the label stays the
expert's clean action.

Storage is compact (:class:`DemoSet`): the lidar rows (20 x 80, float16), the sub-goal, the
occupied pedestrian cells as a sparse list, and the action; :meth:`DemoSet.batch` rebuilds the
flat network input.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navkit.learning.env import DRLVOEnv, command_to_action
from navkit.learning.features import DRLVOFeatures, drlvo_features, flat_from_parts
from navkit.planners.base import Planner


@dataclass
class EpisodeResult:
    """Outcome of one episode."""

    seed: int
    success: bool
    collision: bool
    timeout: bool
    steps: int
    time_s: float
    path_length_m: float
    mean_speed_mps: float
    mean_abs_w: float
    ret: float
    fallbacks: int = 0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def run_episode(env: DRLVOEnv, planner: Planner, seed: int, *, privileged: bool = False,
                noise: tuple[float, float] = (0.0, 0.0), noise_tau: float = 0.5,
                record: Callable[[DRLVOFeatures, np.ndarray], None] | None = None,
                labeller: Planner | None = None, labeller_share: float = 0.0
                ) -> EpisodeResult:
    """One episode of ``env`` (reset with ``seed``) driven by ``planner``.

    ``noise`` (std of a0, std of a1, normalised units) perturbs the executed action with an
    Ornstein-Uhlenbeck process of time constant ``noise_tau`` [s]; ``record(features,
    clean_action)`` is called before each step with the learner's features.

    With a ``labeller`` (DAgger: Ross, Gordon & Bagnell, "A Reduction of Imitation Learning
    and Structured Prediction to No-Regret Online Learning", AISTATS 2011), the labeller acts
    at every step on the privileged observation and ``record`` receives its action, while the
    action executed is the planner's, or the labeller's with probability ``labeller_share``
    (the mixture's beta), so that the labels cover the states the planner itself drives into.
    """
    env.reset(seed=seed)
    spec = env.robot_spec
    planner.reset(spec, env.goal_, seed=seed)
    if labeller is not None:
        labeller.reset(spec, env.goal_, seed=seed)
    rng = np.random.default_rng([seed, 7])
    ou = np.zeros(2)
    alpha = math.exp(-env.sim.dt / noise_tau)
    sigma = np.asarray(noise, dtype=float)
    noisy = bool((sigma > 0).any())
    ret = 0.0
    length = 0.0
    speeds: list[float] = []
    turns: list[float] = []
    fallbacks = 0
    prev = env.snapshot_.robot_pose[:2].copy()  # type: ignore[union-attr]
    info: dict[str, Any] = {}
    steps = 0
    while True:
        obs = env.privileged_observation() if privileged else env.observation_
        assert obs is not None
        cmd = planner.act(obs)
        if cmd.debug is not None and cmd.debug.fallback:
            fallbacks += 1
        action = command_to_action(cmd.v, cmd.w, spec.v_max, spec.w_max)
        label = action
        if labeller is not None:
            told = labeller.act(env.privileged_observation())
            label = command_to_action(told.v, told.w, spec.v_max, spec.w_max)
            if rng.random() < labeller_share:
                action = label
        if record is not None:
            record(drlvo_features(env.observation_, env.feature_config), label)
        if noisy:
            ou = alpha * ou + math.sqrt(1.0 - alpha * alpha) * sigma * rng.standard_normal(2)
            action = np.clip(action + ou, -1.0, 1.0).astype(np.float32)
        _, r, term, trunc, info = env.step(action)
        steps += 1
        ret += r
        pose = env.snapshot_.robot_pose  # type: ignore[union-attr]
        length += float(np.hypot(*(pose[:2] - prev)))
        prev = pose[:2].copy()
        speeds.append(info["v"])
        turns.append(abs(info["w"]))
        if term or trunc:
            break
    dt = env.sim.dt
    return EpisodeResult(seed=seed, success=bool(info["is_success"]),
                         collision=bool(info["collision"]), timeout=bool(info["timeout"]),
                         steps=steps, time_s=steps * dt, path_length_m=length,
                         mean_speed_mps=float(np.mean(speeds)), mean_abs_w=float(np.mean(turns)),
                         ret=ret, fallbacks=fallbacks)


def summarize(results: Sequence[EpisodeResult]) -> dict[str, float]:
    """Success, collision and timeout rates, mean speed and |w| over episodes."""
    if not results:
        return {"episodes": 0}
    r = results
    ok = [e for e in r if e.success]
    return {"episodes": len(r), "success": float(np.mean([e.success for e in r])),
            "collision": float(np.mean([e.collision for e in r])),
            "timeout": float(np.mean([e.timeout for e in r])),
            "mean_speed_mps": float(np.mean([e.mean_speed_mps for e in r])),
            "mean_abs_w": float(np.mean([e.mean_abs_w for e in r])),
            "mean_time_success_s": float(np.mean([e.time_s for e in ok])) if ok else math.nan,
            "mean_return": float(np.mean([e.ret for e in r]))}


def evaluate(env: DRLVOEnv, planner: Planner, seeds: Sequence[int],
             privileged: bool = False) -> tuple[dict[str, float], list[EpisodeResult]]:
    """Run ``planner`` on each seed; (summary, per-episode results)."""
    results = [run_episode(env, planner, int(s), privileged=privileged) for s in seeds]
    return summarize(results), results


@dataclass
class DemoConfig:
    """How demonstrations are collected."""

    episodes: int = 300
    seed: int = 1_000_000
    """first episode seed (evaluation seeds lie elsewhere)"""
    noise: tuple[float, float] = (0.15, 0.3)
    """OU noise std of the executed (a0, a1) in the noisy episodes"""
    noisy_share: float = 0.5
    """share of episodes with noise"""
    task: dict[str, Any] = field(default_factory=dict)
    """TaskConfig overrides (world, peds, max_steps...; default: lobby, 34 pedestrians)"""
    expert: dict[str, Any] = field(default_factory=dict)
    learner: str | None = None
    """DAgger: a CNN weight file that drives the episodes while the expert labels them"""
    expert_share: float = 0.0
    """DAgger: probability that a step executes the expert's action instead of the learner's"""


class DemoBuffer:
    """Accumulates (features, action) pairs compactly."""

    def __init__(self) -> None:
        self.lidar: list[np.ndarray] = []
        self.goal: list[np.ndarray] = []
        self.action: list[np.ndarray] = []
        self.episode: list[int] = []
        self.ped_counts: list[int] = []
        self.ped_rc: list[np.ndarray] = []
        self.ped_v: list[np.ndarray] = []
        self.current_episode = 0

    def __len__(self) -> int:
        return len(self.action)

    def add(self, f: DRLVOFeatures, action: np.ndarray) -> None:
        self.lidar.append(f.lidar.astype(np.float16))
        self.goal.append(np.asarray(f.goal, dtype=np.float32))
        self.action.append(np.asarray(action, dtype=np.float32))
        self.episode.append(self.current_episode)
        occ = np.argwhere((f.peds[0] != 0) | (f.peds[1] != 0))
        self.ped_counts.append(occ.shape[0])
        self.ped_rc.append(occ.astype(np.int16))
        self.ped_v.append(f.peds[:, occ[:, 0], occ[:, 1]].T.astype(np.float32))

    def arrays(self) -> dict[str, np.ndarray]:
        offsets = np.zeros(len(self.ped_counts) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum(self.ped_counts)
        return {"lidar": np.stack(self.lidar) if self.lidar else np.zeros((0, 20, 80),
                                                                           np.float16),
                "goal": np.asarray(self.goal, dtype=np.float32).reshape(-1, 2),
                "action": np.asarray(self.action, dtype=np.float32).reshape(-1, 2),
                "episode": np.asarray(self.episode, dtype=np.int32),
                "ped_offsets": offsets,
                "ped_rc": (np.concatenate(self.ped_rc) if self.ped_rc
                           else np.zeros((0, 2), np.int16)).reshape(-1, 2),
                "ped_v": (np.concatenate(self.ped_v) if self.ped_v
                          else np.zeros((0, 2), np.float32)).reshape(-1, 2)}


class DemoSet:
    """Demonstrations loaded from one or more ``.npz`` shards (see :func:`collect_demos`)."""

    def __init__(self, arrays: dict[str, np.ndarray], grid_cells: int = 80):
        self.lidar = arrays["lidar"]
        self.goal = arrays["goal"]
        self.action = arrays["action"]
        self.episode = arrays["episode"]
        self.ped_offsets = arrays["ped_offsets"]
        self.ped_rc = arrays["ped_rc"]
        self.ped_v = arrays["ped_v"]
        self.grid_cells = grid_cells

    @classmethod
    def load(cls, paths: Sequence[Path | str]) -> DemoSet:
        parts = [dict(np.load(p)) for p in paths]
        if not parts:
            raise ValueError("no demonstration files given")
        if len(parts) == 1:
            return cls(parts[0])
        out: dict[str, np.ndarray] = {}
        ep_base = 0
        ped_base = 0
        offs = [np.zeros(1, dtype=np.int64)]
        for p in parts:
            p = dict(p)
            p["episode"] = p["episode"] + ep_base
            ep_base = int(p["episode"].max()) + 1 if len(p["episode"]) else ep_base
            offs.append(p["ped_offsets"][1:] + ped_base)
            ped_base += int(p["ped_offsets"][-1])
            for k in ("lidar", "goal", "action", "episode", "ped_rc", "ped_v"):
                out.setdefault(k, []).append(p[k])  # type: ignore[arg-type]
        merged = {k: np.concatenate(v) for k, v in out.items()}  # type: ignore[arg-type]
        merged["ped_offsets"] = np.concatenate(offs)
        return cls(merged)

    def __len__(self) -> int:
        return int(self.action.shape[0])

    def split(self, val_share: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Train and validation sample indices, split by whole episodes."""
        eps = np.unique(self.episode)
        rng = np.random.default_rng(seed)
        rng.shuffle(eps)
        n_val = max(1, int(round(val_share * len(eps)))) if len(eps) > 1 else 0
        val_eps = set(eps[:n_val].tolist())
        is_val = np.array([e in val_eps for e in self.episode.tolist()], dtype=bool)
        return np.flatnonzero(~is_val), np.flatnonzero(is_val)

    def peds(self, idx: np.ndarray) -> np.ndarray:
        """The pedestrian grids (B, 2, n, n) of samples ``idx``, rebuilt from the sparse
        cells."""
        n = self.grid_cells
        idx = np.asarray(idx, dtype=np.int64)
        out = np.zeros((len(idx), 2, n, n), dtype=np.float32)
        lo, hi = self.ped_offsets[idx], self.ped_offsets[idx + 1]
        counts = hi - lo
        total = int(counts.sum())
        if total:
            row = np.repeat(np.arange(len(idx)), counts)
            src = np.repeat(lo - np.cumsum(counts) + counts, counts) + np.arange(total)
            rc = self.ped_rc[src].astype(np.int64)
            v = self.ped_v[src]
            out[row, 0, rc[:, 0], rc[:, 1]] = v[:, 0]
            out[row, 1, rc[:, 0], rc[:, 1]] = v[:, 1]
        return out

    def batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(flat observations (B, 19202) float32, actions (B, 2)) of samples ``idx``."""
        idx = np.asarray(idx)
        flat = flat_from_parts(self.lidar[idx].astype(np.float32), self.peds(idx),
                               self.goal[idx])
        return flat, self.action[idx]


def _collect_shard(args: tuple[DemoConfig, int, int, str]) -> dict[str, Any]:
    from navkit.learning.expert import ExpertPlanner

    cfg, first, count, out = args
    env = DRLVOEnv(**cfg.task)
    expert = ExpertPlanner(**cfg.expert)
    learner = None
    if cfg.learner is not None:
        from navkit.learning.policies import CNNPlanner

        learner = CNNPlanner(weights=cfg.learner)
    buf = DemoBuffer()
    results = []
    for k in range(count):
        seed = cfg.seed + first + k
        buf.current_episode = first + k
        noisy = ((first + k) * 0.618034) % 1.0 < cfg.noisy_share
        noise = cfg.noise if noisy else (0.0, 0.0)
        if learner is None:
            res = run_episode(env, expert, seed, privileged=True, noise=noise, record=buf.add)
        else:
            res = run_episode(env, learner, seed, noise=noise, record=buf.add,
                              labeller=expert, labeller_share=cfg.expert_share)
        results.append(res.as_dict() | {"noisy": noisy})
    np.savez(out, **buf.arrays())
    return {"file": out, "samples": len(buf), "episodes": results}


def collect_demos(out_dir: Path | str, config: DemoConfig | None = None, workers: int = 1,
                  progress: Callable[[int, int], None] | None = None,
                  chunk: int = 10) -> dict[str, Any]:
    """Collect ``config.episodes`` expert episodes into ``out_dir`` (shards ``demos-*.npz``
    and ``demos.json``). Shards already on disk are kept (so an interrupted collection
    resumes). ``progress(done_episodes, total)`` is called as shards finish."""
    cfg = config or DemoConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    done_meta: list[dict[str, Any]] = []
    meta_path = out / "demos.json"
    old = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    old_shards = {s["file"]: s for s in old.get("shards", [])}
    for first in range(0, cfg.episodes, chunk):
        count = min(chunk, cfg.episodes - first)
        path = out / f"demos-{first:06d}-{count:03d}.npz"
        if path.exists() and str(path) in old_shards:
            done_meta.append(old_shards[str(path)])
            continue
        jobs.append((cfg, first, count, str(path)))
    t0 = time.perf_counter()
    done = sum(len(s["episodes"]) for s in done_meta)
    if progress:
        progress(done, cfg.episodes)

    def _save() -> None:
        meta = {"config": asdict(cfg), "shards": sorted(done_meta, key=lambda s: s["file"]),
                "samples": sum(s["samples"] for s in done_meta),
                "wall_s": old.get("wall_s", 0.0) + time.perf_counter() - t0}
        meta_path.write_text(json.dumps(meta, indent=1))

    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers) as pool:
            for res in pool.imap_unordered(_collect_shard, jobs):
                done_meta.append(res)
                done += len(res["episodes"])
                _save()
                if progress:
                    progress(done, cfg.episodes)
    else:
        for job in jobs:
            res = _collect_shard(job)
            done_meta.append(res)
            done += len(res["episodes"])
            _save()
            if progress:
                progress(done, cfg.episodes)
    _save()
    meta = json.loads(meta_path.read_text())
    return meta


def demo_files(out_dir: Path | str) -> list[Path]:
    """The shard files recorded in ``out_dir/demos.json``."""
    meta = json.loads((Path(out_dir) / "demos.json").read_text())
    return [Path(s["file"]) for s in sorted(meta["shards"], key=lambda s: s["file"])]


__all__ = ["DemoBuffer", "DemoConfig", "DemoSet", "EpisodeResult", "collect_demos",
           "demo_files", "evaluate", "run_episode", "summarize"]
