"""``navkit bench learned``: inference time of the networks and training-environment throughput.

Rows (printed, never asserted; measured in one run on this machine):

- ``cpu`` and ``compact`` inference, batch 1, one torch thread, batch norms folded (as the
  planner runs);
- ``paper`` inference, batch 1, two torch threads, in float32 and in bfloat16 (the planners'
  ``precision="bfloat16"``: :func:`~navkit.learning.networks.for_inference`, bfloat16 weights
  traced and frozen with TorchScript, AMX / AVX512-BF16 kernels where the CPU has them);
- the full planner decision (features from an Observation + compact network), one thread;
- a decision of each A1 planner (``a1-rd``, ``a1-rc``: the A1 observation + the 1-D CNN), one
  thread, target 1 ms;
- training-environment steps per second (protocol legs with MHT, DRL-VO observation and
  reward included, a random policy): one process, and ``workers`` processes in a
  SubprocVecEnv (all cores).

``navkit bench train`` (:func:`bench_train`) measures the training stages themselves: the
labelled collection and the fit of the imitation stages, and PPO iterations with their
updates (environment steps per second over rollout + update, ms per sample of an update) for
DRL-VO and for each A1 baseline (from scratch, decisions at 10 Hz).

Each row carries the target of issue 6 and, as a baseline measured in the same run, a plain
numpy matrix product of the same FLOP count as the network (``vs_numpy_matmul``: how many
such products fit in one forward pass; lower is better).
"""

from __future__ import annotations

import dataclasses
import json
import time
from typing import Any

import numpy as np


def _time(fn: Any, repeats: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    t = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t) / repeats


def _flops(model: Any) -> float:
    """Multiply-adds x 2 of one forward pass at batch 1 (convolutions and linear layers)."""
    import torch
    from torch import nn

    total = [0.0]

    def hook(mod: Any, inp: Any, out: Any) -> None:
        if isinstance(mod, (nn.Conv1d, nn.Conv2d)):
            k = int(np.prod(mod.kernel_size)) * mod.in_channels // mod.groups
            total[0] += 2.0 * k * out.numel()
        elif isinstance(mod, nn.Linear):
            total[0] += 2.0 * mod.in_features * mod.out_features

    hs = [m.register_forward_hook(hook) for m in model.modules()
          if isinstance(m, (nn.Conv1d, nn.Conv2d, nn.Linear))]
    with torch.no_grad():
        model(torch.zeros(1, 19202))
    for h in hs:
        h.remove()
    return total[0]


def _matmul_s(flops: float, repeats: int) -> float:
    n = max(8, int(round((flops / 2.0) ** (1.0 / 3.0))))
    a = np.random.default_rng(0).standard_normal((n, n)).astype(np.float32)
    return _time(lambda: a @ a, repeats) * flops / (2.0 * n ** 3)


def bench_inference(network: str, threads: int, repeats: int = 50,
                    precision: str = "float32") -> dict[str, Any]:
    import copy

    import torch

    from navkit.learning.networks import (
        ActorCritic,
        count_parameters,
        for_inference,
        fuse_batchnorm,
    )

    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        model = fuse_batchnorm(copy.deepcopy(ActorCritic(network).eval()))
        flops = _flops(model)
        run = for_inference(model, precision, force=True)  # measured even where emulated
        x = torch.zeros(1, 19202)
        with torch.no_grad():
            s = _time(lambda: run(x), repeats)
        base = _matmul_s(flops, repeats)
    finally:
        torch.set_num_threads(old)
    target = 25.0 if network == "paper" else 3.0
    from navkit.learning.networks import cpu_capability

    return {"what": f"{network} inference ({precision})", "cpu": cpu_capability(),
            "threads": threads, "batch": 1,
            "params": count_parameters(ActorCritic(network)),
            "mflop": round(flops / 1e6, 1), "ms": round(s * 1e3, 3),
            "target_ms": target, "meets_target": bool(s * 1e3 <= target),
            "vs_numpy_matmul": round(s / base, 2) if base > 0 else None}


def bench_planner_decision(repeats: int = 50) -> dict[str, Any]:
    import torch

    from navkit.learning.env import DRLVOEnv
    from navkit.learning.policies import DRLVOPlanner

    old = torch.get_num_threads()
    env = DRLVOEnv()
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.array([0.0, 0.0]))
    try:
        planner = DRLVOPlanner()
        planner.reset(env.spec_, env.trial_.goals[env.leg_], seed=0)
    except Exception as exc:  # no shipped weights
        torch.set_num_threads(old)
        return {"what": "planner decision", "error": str(exc)}
    obs = env.observation_
    s = _time(lambda: planner.act(obs), repeats)
    torch.set_num_threads(old)
    kind = f"drlvo ({planner.load()[3]['network']})"
    return {"what": f"{kind} planner decision (features + network)", "threads": 1, "batch": 1,
            "ms": round(s * 1e3, 3), "target_ms": 3.0, "meets_target": bool(s * 1e3 <= 3.0)}


def bench_a1_decision(kind: str, repeats: int = 50) -> dict[str, Any]:
    """One decision of the shipped ``a1-rd`` / ``a1-rc`` planner (the A1 observation of a
    protocol leg's Observation + the network), one thread, batch 1; every call a decision
    (the observation's time moves on by 0.1 s, so the planner does not hold its command)."""
    import dataclasses

    import torch

    from navkit.learning.a1_env import A1Env
    from navkit.planners.base import get_planner

    old = torch.get_num_threads()
    env = A1Env(kind=kind)
    env.reset(seed=0)
    for _ in range(10):
        env.step(env.action_space.sample())
    obs = env.observation_
    try:
        planner = get_planner(kind)()
        planner.reset(env.spec_, env.trial_.goals[env.leg_], seed=0)
    except Exception as exc:  # no shipped weights
        torch.set_num_threads(old)
        return {"what": f"{kind} planner decision", "error": str(exc)}
    seq = iter([dataclasses.replace(obs, time=obs.time + 0.1 * (k + 1))
                for k in range(repeats + 3)])
    s = _time(lambda: planner.act(next(seq)), repeats)
    torch.set_num_threads(old)
    return {"what": f"{kind} planner decision (A1 observation + network)", "threads": 1,
            "batch": 1, "ms": round(s * 1e3, 3), "target_ms": 1.0,
            "meets_target": bool(s * 1e3 <= 1.0)}


def bench_env(steps: int = 2000, workers: int = 1, peds: int = 34) -> dict[str, Any]:
    from navkit.learning.env import DRLVOEnv, make_env

    if workers <= 1:
        env = DRLVOEnv(peds=peds)
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        t = time.perf_counter()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if term or trunc:
                env.reset()
        rate = steps / (time.perf_counter() - t)
    else:
        from stable_baselines3.common.vec_env import SubprocVecEnv

        venv = SubprocVecEnv([lambda: make_env(peds=peds) for _ in range(workers)])
        venv.seed(0)
        venv.reset()
        rng = np.random.default_rng(0)
        n = max(1, steps // workers)
        for _ in range(10):
            venv.step(rng.uniform(-1, 1, (workers, 2)).astype(np.float32))
        t = time.perf_counter()
        for _ in range(n):
            venv.step(rng.uniform(-1, 1, (workers, 2)).astype(np.float32))
        rate = n * workers / (time.perf_counter() - t)
        venv.close()
    return {"what": "training env steps/s (features + reward)", "workers": workers,
            "peds": peds, "steps_per_s": round(rate, 1), "target_steps_per_s": 300.0,
            "meets_target": bool(rate >= 300.0)}


def bench_learned(repeats: int = 50, env_steps: int = 2000, workers: int = 2) -> list[dict]:
    """Every row of ``navkit bench learned``."""
    slow = max(3, repeats // 10)
    rows = [bench_inference("cpu", 1, repeats), bench_inference("compact", 1, repeats),
            bench_inference("paper", 2, slow),
            bench_inference("paper", 2, slow, "bfloat16"),
            bench_planner_decision(repeats), bench_a1_decision("a1-rd", repeats),
            bench_a1_decision("a1-rc", repeats), bench_env(env_steps, 1)]
    if workers > 1:
        rows.append(bench_env(env_steps, workers))
    return rows


__all__ = ["bench_a1_decision", "bench_env", "bench_inference", "bench_learned",
           "bench_planner_decision", "bench_train"]


def bench_train(legs: int | None = None, workers: int = 2) -> list[dict[str, Any]]:
    """Rows of ``navkit bench train``: throughput of each training stage, measured on short
    real runs in a temporary folder (the shipped drlvo weights as the learner). The PPO rows
    run the configuration of ``navkit train all``'s stages
    (:func:`~navkit.learning.pipeline.ppo_config`: its trials per iteration, legs per trial,
    epochs, minibatches and torch threads) for two iterations, the second reported;
    ``legs`` (default: the pipeline's legs per trial) shortens them."""
    import tempfile
    from pathlib import Path

    from navkit.learning.a1 import A1_KINDS
    from navkit.learning.imitation import FitConfig, collect, fit_policy, shard_files
    from navkit.learning.imitation import training_trials as trials
    from navkit.learning.pipeline import ImitationConfig, PipelineConfig, ppo_config
    from navkit.learning.policies import DRLVOPlanner
    from navkit.learning.ppo import train_ppo

    weights = DRLVOPlanner()._weights_path()
    pipeline = PipelineConfig(imitation=ImitationConfig(workers=workers))
    legs = legs or ppo_config("drlvo", pipeline).legs_per_trial
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t = time.perf_counter()
        meta = collect(root / "collect", trials(workers, 0, legs), str(weights), 0.0, workers)
        wall = time.perf_counter() - t
        rows.append({"stage": "dagger collection (learner drives, rvo labels)",
                     "workers": workers, "env_steps": meta["samples"],
                     "env_steps_per_s": round(meta["samples"] / wall, 1),
                     "update_ms_per_sample": None, "target_env_steps_per_s": None,
                     "meets_target": None})
        files = shard_files(root / "collect")
        fit = FitConfig(epochs=1, batch_size=256)
        t = time.perf_counter()
        state = fit_policy(root / "fit", files, fit, "cnn", threads=1)
        wall = time.perf_counter() - t
        rows.append({"stage": f"imitation fit ({fit.network}, one thread, batch 256)",
                     "workers": 1,
                     "env_steps": None, "env_steps_per_s": None,
                     "update_ms_per_sample": round(1e3 * wall / state["samples"], 3),
                     "target_env_steps_per_s": None, "meets_target": None})
        short = {"legs_per_trial": legs, "select_every": 10**6, "critic_warmup_iters": 0,
                 "select_trials": 1, "select_goals": 1}
        for kind in ("drlvo",) + A1_KINDS:
            cfg = dataclasses.replace(ppo_config(kind, pipeline), **short)
            # two iterations: the first also pays for starting the worker pool
            cfg.total_steps = 2 * cfg.trials_per_iter * legs * (100 if kind in A1_KINDS
                                                                else 200)
            if kind in A1_KINDS:
                train_ppo(root, kind, None, cfg)
                name = f"{kind} ppo iteration (rollout at 10 Hz + update, from scratch)"
            else:
                train_ppo(root, kind, weights, cfg)
                name = "ppo iteration (rollout + update)"
            rows.append(_ppo_row(root / kind, f"{name}, {cfg.trials_per_iter} x {legs} "
                                 f"legs, {cfg.threads} update threads", workers))
    return rows


def _ppo_row(stage: Any, name: str, workers: int) -> dict[str, Any]:
    """The last PPO iteration of a stage's log (the first also pays for starting the worker
    pool) as a row of ``navkit bench train``."""
    lines = (stage / "log.jsonl").read_text().splitlines()
    log = [r for r in map(json.loads, lines) if r["event"] == "iteration"]
    last = log[-1]
    return {"stage": name, "workers": workers,
            "env_steps": last["steps"] - (log[-2]["steps"] if len(log) > 1 else 0),
            "env_steps_per_s": round(last["env_steps_per_s"], 1),
            "update_ms_per_sample": round(last["update_ms_per_sample"], 3),
            "target_env_steps_per_s": 300.0,
            "meets_target": bool(last["env_steps_per_s"] >= 300.0)}
