"""Training: the supervised CNN on demonstrations, then PPO for DRL-VO and DRL.

Stages (``navkit train demos|cnn|drlvo|drl|all``), each checkpointed and resumable:

1. ``demos``: expert demonstrations in the lobby with 34 pedestrians
   (:func:`navkit.learning.demos.collect_demos`).
2. ``cnn``: the supervised CNN (Xie, Xin & Dames, IROS 2021): MSE regression of the expert's
   normalised actions, Adam (lr 1e-3, weight decay 1e-3, batch 128), the learning rate divided
   by 10/3 and then by 10 after fixed shares of the epochs (the paper: after epochs 50 and 200
   of a longer run). The network is the mean-action path of the PPO policy
   (:class:`~navkit.learning.networks.ActorCritic`), so that PPO starts from exactly this
   behaviour. The epoch kept is the one with the best closed-loop success on held-aside
   evaluation seeds (validation MSE breaks ties).
   ``dagger``: rounds of DAgger (Ross, Gordon & Bagnell, AISTATS 2011) on that CNN: the CNN
   drives, the privileged expert labels the states it reaches, and the CNN is fine-tuned on
   everything collected; a round's network replaces the CNN only if it does better on the
   held-aside seeds (:func:`train_dagger`).
3. ``drlvo`` / ``drl``: stable-baselines3 PPO with the original's fine-tuning settings (one
   environment, n_steps 512, batch 128, 10 epochs, lr 5e-5 constant, gamma 0.99, GAE 0.95,
   clip 0.2, no entropy bonus, value coefficient 0.5, max grad norm 0.5), starting from the
   CNN's weights; ``drl`` drops the r_d term. Before the first update the critic, which the
   CNN lacks, is fitted to Monte-Carlo returns of the starting policy with the rest frozen, so
   that the first policy gradients do not follow a random critic.

   Two departures from the original, both against the collapse it is known for: the critic
   has its own copy of the backbone (``separate_critic``; SB3's
   ``share_features_extractor=False``), started from the CNN's weights too, so that value
   regression on returns of +-20 cannot overwrite the pre-trained features the actor relies
   on; and batch normalisation keeps the CNN's running statistics during PPO (its layers stay
   in eval mode; their affine weights still learn). With batch statistics in the update, the
   log-probabilities of the update differ from those of the rollout before any step is
   taken, which made a third of all samples clip on the first epoch.

Selection and the spinning guard: every ``eval_every`` steps the deterministic policy runs on
held-aside seeds (never used for training episodes); the checkpoint with the best success is
kept (the starting policy is evaluated first, so the result is never worse than the CNN on
those seeds). When an evaluation shows collapse (the robot turning in place: mean |w| above
``spin_w`` with mean speed below ``spin_v``, or success ``collapse_drop`` below the best), the
policy is rolled back to the best checkpoint and the learning rate halved.

Everything a stage writes lies under its output folder (default ``./navkit-train``):
``checkpoint.pt`` / ``latest.zip`` for resuming, ``best.pt`` (a weight file as shipped),
``log.jsonl`` (one line per evaluation), and SB3's ``progress.csv``. :func:`ship` copies the
best weight files into the package with their manifest entries.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navkit.learning.demos import DemoConfig, DemoSet, collect_demos, demo_files, evaluate
from navkit.learning.env import DRLVOEnv
from navkit.learning.features import FeatureConfig
from navkit.learning.policies import save_policy, write_manifest_entry

Progress = Callable[[float, float, str], None]
DEFAULT_OUT = Path("navkit-train")
EVAL_SEED = 2_000_000


def _noop(done: float, total: float, desc: str) -> None:
    pass


def _log(path: Path, record: dict[str, Any]) -> None:
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(record) + "\n")


def eval_seeds(n: int, start: int = EVAL_SEED) -> list[int]:
    """The held-aside evaluation seeds (disjoint from demonstration and PPO episodes)."""
    return list(range(start, start + n))


def evaluate_weights(path: Path | str, kind: str, seeds: list[int], env: DRLVOEnv | None = None,
                     ) -> dict[str, float]:
    """Closed-loop summary of a weight file on ``seeds`` (deterministic actions)."""
    from navkit.learning.policies import CNNPlanner, DRLPlanner, DRLVOPlanner

    cls = {"cnn": CNNPlanner, "drl": DRLPlanner, "drlvo": DRLVOPlanner}[kind]
    import torch

    threads = torch.get_num_threads()
    planner = cls(weights=str(path), threads=None)
    env = env or DRLVOEnv()
    summary, _ = evaluate(env, planner, seeds)
    torch.set_num_threads(threads)
    return summary


# --- stage 1: demonstrations -------------------------------------------------------------
def stage_demos(out: Path, episodes: int, workers: int, progress: Progress = _noop,
                seed: int = 1_000_000, task: dict[str, Any] | None = None) -> dict[str, Any]:
    cfg = DemoConfig(episodes=episodes, seed=seed, task=dict(task or {}))
    t0 = time.perf_counter()
    meta = collect_demos(out / "demos", cfg, workers=workers,
                         progress=lambda d, n: progress(d, n, "demos (episodes)"))
    eps = [e for s in meta["shards"] for e in s["episodes"]]
    clean = [e for e in eps if not e["noisy"]]
    summary = {"stage": "demos", "episodes": len(eps), "samples": meta["samples"],
               "wall_s": meta["wall_s"], "this_run_s": time.perf_counter() - t0,
               "expert_success_clean": float(np.mean([e["success"] for e in clean]))
               if clean else math.nan,
               "expert_success_all": float(np.mean([e["success"] for e in eps])) if eps
               else math.nan}
    (out / "demos" / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


# --- stage 2: supervised CNN -------------------------------------------------------------
@dataclass
class CNNConfig:
    network: str = "compact"
    epochs: int = 6
    batch_size: int = 128
    lr: float = 1e-3
    weight_decay: float = 1e-3
    drops: tuple[float, float] = (0.5, 0.85)
    """learning rate to 3e-4 after this share of the epochs, to 3e-5 after the second"""
    val_share: float = 0.1
    eval_episodes: int = 32
    """held-aside episodes per epoch evaluation (16 give a standard error of about 0.12 on a
    success rate near 0.4: too coarse to tell epochs apart)"""
    checkpoint_every: int = 200
    """batches between checkpoints"""
    seed: int = 0
    time_budget_s: float | None = None
    task: dict[str, Any] = field(default_factory=dict)
    """TaskConfig overrides of the evaluation environment"""


def _lr_at(cfg: CNNConfig, epoch: int) -> float:
    if epoch >= math.floor(cfg.drops[1] * cfg.epochs):
        return cfg.lr * 0.03
    if epoch >= math.floor(cfg.drops[0] * cfg.epochs):
        return cfg.lr * 0.3
    return cfg.lr


def train_cnn(out: Path, cfg: CNNConfig | None = None, resume: bool = True,
              progress: Progress = _noop, threads: int | None = None,
              stage: Path | None = None, demo_dirs: list[Path] | None = None,
              init: Path | None = None) -> dict[str, Any]:
    """Train the CNN on the demonstrations in ``out/demos``; writes ``out/cnn``.

    ``stage`` (folder), ``demo_dirs`` (demonstration folders) and ``init`` (a CNN weight file
    to start from instead of a fresh network) serve the DAgger rounds of
    :func:`train_dagger`."""
    import torch

    from navkit.learning.networks import ActorCritic
    from navkit.learning.policies import load_policy

    cfg = cfg or CNNConfig()
    if threads:
        torch.set_num_threads(threads)
    stage = stage or out / "cnn"
    stage.mkdir(parents=True, exist_ok=True)
    ds = DemoSet.load([f for d in (demo_dirs or [out / "demos"]) for f in demo_files(d)])
    train_idx, val_idx = ds.split(cfg.val_share, cfg.seed)
    torch.manual_seed(cfg.seed)
    model = ActorCritic(cfg.network, critic=False)
    if init is not None:
        start, _, _ = load_policy(init, network=cfg.network, check_manifest=False)
        model.load_state_dict(start.state_dict(), strict=False)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    rng = np.random.default_rng(cfg.seed)
    state: dict[str, Any] = {"epoch": 0, "batch": 0, "wall_s": 0.0, "history": [],
                             "best": None, "samples_seen": 0}
    ckpt = stage / "checkpoint.pt"
    perm = rng.permutation(train_idx)
    if resume and ckpt.exists():
        saved = torch.load(ckpt, map_location="cpu", weights_only=False)
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["opt"])
        state = saved["state"]
        perm = saved["perm"]
        rng = np.random.default_rng()
        rng.bit_generator.state = saved["rng"]
    feats = FeatureConfig()
    seeds = eval_seeds(cfg.eval_episodes)
    env = DRLVOEnv(**cfg.task)
    n_batches = int(math.ceil(len(perm) / cfg.batch_size))
    total = cfg.epochs * n_batches
    t_start = time.perf_counter()
    wall0 = state["wall_s"]

    def save_ckpt() -> None:
        state["wall_s"] = wall0 + time.perf_counter() - t_start
        tmp = ckpt.with_suffix(".tmp")
        torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "state": state,
                    "perm": perm, "rng": rng.bit_generator.state}, tmp)
        tmp.replace(ckpt)

    def val_loss() -> float:
        model.eval()
        losses = []
        with torch.no_grad():
            for k in range(0, len(val_idx), 512):
                x, y = ds.batch(val_idx[k:k + 512])
                losses.append(float(((model(torch.from_numpy(x)) - torch.from_numpy(y)) ** 2)
                                    .mean()) * len(x))
        model.train()
        return sum(losses) / max(1, len(val_idx))

    out_of_time = False
    while state["epoch"] < cfg.epochs and not out_of_time:
        epoch = state["epoch"]
        for g in opt.param_groups:
            g["lr"] = _lr_at(cfg, epoch)
        model.train()
        running = []
        while state["batch"] < n_batches:
            b = state["batch"]
            x, y = ds.batch(perm[b * cfg.batch_size:(b + 1) * cfg.batch_size])
            loss = ((model(torch.from_numpy(x)) - torch.from_numpy(y)) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            running.append(loss.item())
            state["batch"] += 1
            state["samples_seen"] += len(x)
            progress(epoch * n_batches + state["batch"], total, f"cnn epoch {epoch + 1}")
            if state["batch"] % cfg.checkpoint_every == 0:
                save_ckpt()
            if cfg.time_budget_s and wall0 + time.perf_counter() - t_start > cfg.time_budget_s:
                out_of_time = True
                break
        if out_of_time and state["batch"] < n_batches // 2 and state["history"]:
            break  # too little of this epoch to be worth an evaluation
        # end of epoch (or of the budget): evaluate, keep the best
        vl = val_loss()
        path = stage / f"epoch-{epoch + 1}.pt"
        model.eval()
        save_policy(model, path, "cnn", feats, {"epoch": epoch + 1})
        summary = evaluate_weights(path, "cnn", seeds, env)
        model.train()
        rec = {"epoch": epoch + 1, "train_mse": float(np.mean(running)) if running else None,
               "val_mse": vl, "lr": _lr_at(cfg, epoch), "samples_seen": state["samples_seen"],
               "wall_s": wall0 + time.perf_counter() - t_start, **summary}
        state["history"].append(rec)
        _log(stage / "log.jsonl", rec)
        best = state["best"]
        if best is None or (rec["success"], -rec["val_mse"]) > (best["success"],
                                                                 -best["val_mse"]):
            state["best"] = rec
            shutil.copyfile(path, stage / "best.pt")
        state["epoch"] += 1
        state["batch"] = 0
        perm = rng.permutation(train_idx)
        save_ckpt()
    state["wall_s"] = wall0 + time.perf_counter() - t_start
    save_ckpt()
    result = {"stage": "cnn", "config": asdict(cfg), "samples": len(ds),
              "train_samples": int(len(train_idx)), "best": state["best"],
              "epochs_done": state["epoch"], "wall_s": state["wall_s"],
              "samples_seen": state["samples_seen"]}
    (stage / "summary.json").write_text(json.dumps(result, indent=1))
    return result


# --- stage 2b: DAgger rounds on the CNN ----------------------------------------------------
@dataclass
class DaggerConfig:
    rounds: int = 3
    episodes: int = 40
    """learner-driven episodes per round, labelled by the privileged expert"""
    expert_share: float = 0.5
    """beta of round 1 (the probability of executing the expert's action); halved each round"""
    epochs: int = 2
    """fine-tuning epochs per round on every demonstration collected so far"""
    lr: float = 3e-4
    eval_episodes: int = 32
    seed: int = 1_500_000
    """first episode seed of round 1 (rounds use disjoint seed blocks)"""
    task: dict[str, Any] = field(default_factory=dict)
    """TaskConfig overrides of the collection and evaluation environments"""


def train_dagger(out: Path, cfg: DaggerConfig | None = None, workers: int = 1,
                 progress: Progress = _noop, threads: int | None = None) -> dict[str, Any]:
    """DAgger (Ross, Gordon & Bagnell, AISTATS 2011) on the CNN of ``out/cnn``: each round,
    the current best CNN drives ``episodes`` episodes (executing the expert's action with
    probability ``expert_share / 2**(round - 1)``), the privileged expert labels every state,
    and the CNN is fine-tuned from its current weights on all demonstrations so far. A
    round's network replaces ``out/cnn/best.pt`` only if it beats it on the held-aside seeds
    (``eval_episodes`` of them; the incumbent is re-evaluated on the same seeds first), so the
    shipped CNN and PPO's starting point are never worse there. Resumable by round (the
    collection by shard, the fine-tuning by checkpoint); writes ``out/cnn/dagger``."""
    cfg = cfg or DaggerConfig()
    root = out / "cnn" / "dagger"
    root.mkdir(parents=True, exist_ok=True)
    state_path = root / "state.json"
    state: dict[str, Any] = json.loads(state_path.read_text()) if state_path.exists() else {}
    seeds = eval_seeds(cfg.eval_episodes)
    env = DRLVOEnv(**cfg.task)
    best_file = out / "cnn" / "best.pt"
    if "incumbent" not in state:
        state["incumbent"] = evaluate_weights(best_file, "cnn", seeds, env)
        state["rounds"] = []
        state_path.write_text(json.dumps(state, indent=1))
    t0 = time.perf_counter()
    for r in range(len(state["rounds"]), cfg.rounds):
        rdir = root / f"round-{r + 1}"
        rdir.mkdir(exist_ok=True)
        learner = rdir / "learner.pt"
        if not learner.exists():
            shutil.copyfile(best_file, learner)
        share = cfg.expert_share / 2 ** r
        demo_cfg = DemoConfig(episodes=cfg.episodes, seed=cfg.seed + 100_000 * r,
                              noisy_share=0.0, learner=str(learner), expert_share=share,
                              task=dict(cfg.task))
        collected = collect_demos(rdir / "demos", demo_cfg, workers=workers,
                                  progress=lambda d, n, r=r: progress(
                                      d, n, f"dagger round {r + 1} (episodes)"))
        eps = [e for sh in collected["shards"] for e in sh["episodes"]]
        dirs = [out / "demos"] + [root / f"round-{k + 1}" / "demos" for k in range(r + 1)]
        tuned = train_cnn(out, CNNConfig(epochs=cfg.epochs, lr=cfg.lr, drops=(0.5, 1.0),
                                         eval_episodes=cfg.eval_episodes, task=cfg.task),
                          progress=progress, threads=threads, stage=rdir / "cnn",
                          demo_dirs=dirs, init=learner)
        best = tuned["best"]
        incumbent = state["incumbent"]
        better = (best["success"], -best["collision"]) > (incumbent["success"],
                                                          -incumbent["collision"])
        if better:
            shutil.copyfile(rdir / "cnn" / "best.pt", best_file)
            state["incumbent"] = {k: v for k, v in best.items() if k in incumbent}
        state["rounds"].append({
            "round": r + 1, "expert_share": share, "episodes": len(eps),
            "samples": collected["samples"],
            "learner_success_while_collecting": float(np.mean([e["success"] for e in eps])),
            "samples_total": tuned["samples"], "best": best, "replaced_best": better})
        state["wall_s"] = state.get("wall_s", 0.0) + time.perf_counter() - t0
        t0 = time.perf_counter()
        state_path.write_text(json.dumps(state, indent=1))
        _log(root / "log.jsonl", state["rounds"][-1])
    summary_path = out / "cnn" / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    summary["dagger"] = {"config": asdict(cfg), "rounds": state["rounds"],
                         "wall_s": state.get("wall_s"), "selected": state["incumbent"]}
    summary_path.write_text(json.dumps(summary, indent=1))
    return summary["dagger"]


# --- stage 3: PPO --------------------------------------------------------------------------
@dataclass
class PPOConfig:
    network: str = "compact"
    total_steps: int = 2_000_000
    n_steps: int = 512
    batch_size: int = 128
    n_epochs: int = 10
    lr: float = 5e-5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -1.0
    separate_critic: bool = True
    n_envs: int = 1
    eval_every: int = 5120
    eval_episodes: int = 32
    critic_warmup_steps: int = 2048
    spin_w: float = 1.2
    spin_v: float = 0.1
    collapse_drop: float = 0.3
    seed: int = 0
    time_budget_s: float | None = None
    task: dict[str, Any] = field(default_factory=dict)
    """TaskConfig overrides of the training and evaluation environments"""


def _sb3_policy_kwargs(cfg: PPOConfig) -> dict[str, Any]:
    from torch import nn

    return {"features_extractor_class": _extractor_class(),
            "features_extractor_kwargs": {"network": cfg.network},
            "net_arch": {"pi": [256], "vf": [128]}, "activation_fn": nn.Tanh,
            "log_std_init": cfg.log_std_init, "ortho_init": False,
            "share_features_extractor": not cfg.separate_critic}


_EXTRACTOR: Any = None


def _extractor_class() -> Any:
    """The SB3 features extractor wrapping :class:`~navkit.learning.networks.FeatureNet`."""
    global _EXTRACTOR
    if _EXTRACTOR is None:
        import torch
        from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

        from navkit.learning.networks import FeatureNet, network_spec

        class DRLVOExtractor(BaseFeaturesExtractor):
            def __init__(self, observation_space: Any, network: str = "compact"):
                spec = network_spec(network)
                super().__init__(observation_space, spec.feature_dim)
                self.net = FeatureNet(spec)

            def forward(self, obs: Any) -> Any:
                return self.net(obs)

            def train(self, mode: bool = True) -> Any:
                # batch normalisation keeps the pre-trained running statistics (see the
                # module docstring): PPO's update must see the rollout's function
                super().train(mode)
                for m in self.modules():
                    if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
                        m.eval()
                return self

        DRLVOExtractor.__module__ = __name__
        DRLVOExtractor.__qualname__ = "DRLVOExtractor"
        _EXTRACTOR = DRLVOExtractor
        globals()["DRLVOExtractor"] = DRLVOExtractor
    return _EXTRACTOR


def actor_critic_into_sb3(ac: Any, policy: Any) -> None:
    """Copy an ActorCritic's weights into an SB3 ActorCriticPolicy built with
    :func:`_sb3_policy_kwargs` (the critic only when ``ac`` has one)."""
    import torch

    policy.pi_features_extractor.net.load_state_dict(ac.features.state_dict())
    if policy.vf_features_extractor is not policy.pi_features_extractor:
        policy.vf_features_extractor.net.load_state_dict(ac.features.state_dict())
    policy.mlp_extractor.policy_net.load_state_dict(ac.pi.state_dict())
    policy.action_net.load_state_dict(ac.action.state_dict())
    with torch.no_grad():
        policy.log_std.copy_(ac.log_std)
    if ac.has_critic:
        policy.mlp_extractor.value_net.load_state_dict(ac.vf.state_dict())
        policy.value_net.load_state_dict(ac.value.state_dict())


def sb3_to_actor_critic(policy: Any, network: str) -> Any:
    """The ActorCritic holding an SB3 policy's weights (eval mode). The critic comes along
    only when it shares the actor's backbone (an ActorCritic has one backbone)."""
    from navkit.learning.networks import ActorCritic

    shared = policy.vf_features_extractor is policy.pi_features_extractor
    ac = ActorCritic(network, critic=shared)
    ac.features.load_state_dict(policy.pi_features_extractor.net.state_dict())
    ac.pi.load_state_dict(policy.mlp_extractor.policy_net.state_dict())
    ac.action.load_state_dict(policy.action_net.state_dict())
    if shared:
        ac.vf.load_state_dict(policy.mlp_extractor.value_net.state_dict())
        ac.value.load_state_dict(policy.value_net.state_dict())
    ac.log_std.data.copy_(policy.log_std.data)
    return ac.eval()


def warm_up_critic(model: Any, env: DRLVOEnv, steps: int, gamma: float, seed: int,
                   epochs: int = 30) -> dict[str, float]:
    """Fit the SB3 policy's critic head to discounted returns of the current policy,
    everything else frozen. Returns the fit's first and last MSE."""
    import torch

    policy = model.policy
    policy.set_training_mode(False)
    feats, rewards, dones = [], [], []
    obs, _ = env.reset(seed=seed)
    ep = 0
    with torch.no_grad():
        for _ in range(steps):
            t = torch.as_tensor(obs[None])
            f = policy.extract_features(t, policy.vf_features_extractor)
            feats.append(f[0].clone())
            action, _ = model.predict(obs, deterministic=False)
            obs, r, term, trunc, _ = env.step(action)
            rewards.append(r)
            dones.append(term or trunc)
            if term or trunc:
                ep += 1
                obs, _ = env.reset(seed=seed + ep)
    ret = np.zeros(len(rewards))
    g = 0.0
    for k in range(len(rewards) - 1, -1, -1):
        g = rewards[k] + gamma * g * (0.0 if dones[k] else 1.0)
        ret[k] = g
    x = torch.stack(feats)
    y = torch.as_tensor(ret, dtype=torch.float32)
    params = (list(policy.mlp_extractor.value_net.parameters())
              + list(policy.value_net.parameters()))
    opt = torch.optim.Adam(params, lr=1e-3)
    first = last = math.nan
    for e in range(epochs):
        perm = torch.randperm(len(y))
        tot = 0.0
        for k in range(0, len(y), 256):
            i = perm[k:k + 256]
            v = policy.value_net(policy.mlp_extractor.forward_critic(x[i])).squeeze(-1)
            loss = ((v - y[i]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += loss.item() * len(i)
        if e == 0:
            first = tot / len(y)
        last = tot / len(y)
    return {"steps": steps, "episodes": ep, "mse_first": first, "mse_last": last,
            "return_mean": float(ret.mean())}


def train_ppo(out: Path, kind: str, cfg: PPOConfig | None = None, resume: bool = True,
              progress: Progress = _noop, init: Path | None = None,
              threads: int | None = 1) -> dict[str, Any]:
    """PPO for ``kind`` ("drlvo" or "drl") from the CNN weights (``init``, default
    ``out/cnn/best.pt``); writes ``out/<kind>``."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import FloatSchedule
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from navkit.learning.env import make_env
    from navkit.learning.policies import load_policy

    if kind not in ("drlvo", "drl"):
        raise ValueError(f"PPO stage must be 'drlvo' or 'drl', got {kind!r}")
    cfg = cfg or PPOConfig()
    if threads:
        torch.set_num_threads(threads)
    heading = kind == "drlvo"
    stage = out / kind
    stage.mkdir(parents=True, exist_ok=True)
    latest = stage / "latest.zip"
    state_path = stage / "state.json"
    feats = FeatureConfig()
    factory = [lambda i=i: make_env(heading_reward=heading, **cfg.task)
               for i in range(cfg.n_envs)]
    venv = SubprocVecEnv(factory) if cfg.n_envs > 1 else DummyVecEnv(factory)
    eval_env = DRLVOEnv(heading_reward=heading, **cfg.task)
    seeds = eval_seeds(cfg.eval_episodes)
    t_start = time.perf_counter()
    if resume and latest.exists() and state_path.exists():
        _extractor_class()
        model = PPO.load(latest, env=venv, device="cpu")
        st = json.loads(state_path.read_text())
        model.learning_rate = st["lr"]
        model.lr_schedule = FloatSchedule(st["lr"])
    else:
        init = init or out / "cnn" / "best.pt"
        model = PPO("MlpPolicy", venv, learning_rate=cfg.lr, n_steps=cfg.n_steps,
                    batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
                    gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
                    ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef,
                    max_grad_norm=cfg.max_grad_norm, policy_kwargs=_sb3_policy_kwargs(cfg),
                    seed=cfg.seed, device="cpu", verbose=0)
        ac, _, info = load_policy(init, network=cfg.network)
        actor_critic_into_sb3(ac, model.policy)
        with torch.no_grad():
            model.policy.log_std.fill_(cfg.log_std_init)
        warm = warm_up_critic(model, DRLVOEnv(heading_reward=heading, **cfg.task),
                              cfg.critic_warmup_steps, cfg.gamma, seed=3_000_000 + cfg.seed)
        st = {"lr": cfg.lr, "best": None, "wall_s": 0.0, "history": [], "rollbacks": 0,
              "init": str(init), "init_info": info.get("extra", {}), "critic_warmup": warm,
              "last_eval": -1}
        _log(stage / "log.jsonl", {"event": "critic_warmup", **warm})
    model.set_logger(configure(str(stage), ["csv"]))
    wall0 = float(st["wall_s"])

    def elapsed() -> float:
        return wall0 + time.perf_counter() - t_start

    def save_latest() -> None:
        st["wall_s"] = elapsed()
        model.save(stage / "latest.tmp.zip")
        (stage / "latest.tmp.zip").replace(latest)
        state_path.write_text(json.dumps(st, indent=1))

    def current_file() -> Path:
        ac = sb3_to_actor_critic(model.policy, cfg.network)
        return save_policy(ac, stage / "current.pt", kind, feats,
                           {"steps": int(model.num_timesteps)})

    def do_eval() -> dict[str, Any]:
        model.policy.set_training_mode(False)
        path = current_file()
        summary = evaluate_weights(path, kind, seeds, eval_env)
        rec = {"event": "eval", "steps": int(model.num_timesteps), "wall_s": elapsed(),
               "lr": st["lr"], **summary}
        best = st["best"]
        spinning = summary["mean_abs_w"] > cfg.spin_w and summary["mean_speed_mps"] < cfg.spin_v
        dropped = best is not None and summary["success"] < best["success"] - cfg.collapse_drop
        if best is None or summary["success"] > best["success"] or (
                summary["success"] == best["success"]
                and summary["mean_return"] > best["mean_return"]):
            st["best"] = {k: rec[k] for k in rec if k != "event"}
            shutil.copyfile(path, stage / "best.pt")
            model.save(stage / "best-sb3.zip")
            rec["new_best"] = True
        elif spinning or dropped:
            # collapse guard: back to the best policy, smaller steps
            best_model = PPO.load(stage / "best-sb3.zip", device="cpu")
            model.policy.load_state_dict(best_model.policy.state_dict())
            st["lr"] = st["lr"] * 0.5
            st["rollbacks"] += 1
            model.learning_rate = st["lr"]
            model.lr_schedule = FloatSchedule(st["lr"])
            rec["rollback"] = "spinning" if spinning else "success dropped"
        st["history"].append(rec)
        st["last_eval"] = int(model.num_timesteps)
        _log(stage / "log.jsonl", rec)
        return rec

    class Guard(BaseCallback):
        def _on_step(self) -> bool:
            progress(self.num_timesteps, cfg.total_steps, f"{kind} PPO steps")
            if cfg.time_budget_s and elapsed() > cfg.time_budget_s:
                return False
            return True

        def _on_rollout_end(self) -> None:
            if self.num_timesteps - st["last_eval"] >= cfg.eval_every:
                do_eval()
            save_latest()

    if st["best"] is None:
        do_eval()  # the starting policy (the CNN with a critic) is a candidate too
        save_latest()
    remaining = cfg.total_steps - int(model.num_timesteps)
    if remaining > 0 and not (cfg.time_budget_s and elapsed() > cfg.time_budget_s):
        model.learn(total_timesteps=remaining, callback=Guard(), reset_num_timesteps=False)
    if int(model.num_timesteps) - st["last_eval"] > 0:
        do_eval()
    save_latest()
    venv.close()
    result = {"stage": kind, "config": asdict(cfg), "steps": int(model.num_timesteps),
              "wall_s": elapsed(), "best": st["best"], "rollbacks": st["rollbacks"],
              "init": st["init"], "critic_warmup": st.get("critic_warmup")}
    (stage / "summary.json").write_text(json.dumps(result, indent=1))
    return result


# --- shipping ------------------------------------------------------------------------------
def ship(out: Path, kinds: tuple[str, ...] = ("cnn", "drlvo", "drl"),
         dest: Path | None = None) -> list[Path]:
    """Copy ``out/<kind>/best.pt`` into the package weights folder as ``<kind>-<network>.pt``
    with a manifest entry (network, training configuration, steps, wall time, selecting
    evaluation). Stages without a best.pt are skipped."""
    from navkit.learning import WEIGHTS_DIR
    from navkit.learning.policies import load_policy

    dest = dest or WEIGHTS_DIR
    dest.mkdir(parents=True, exist_ok=True)
    shipped = []
    for kind in kinds:
        src = out / kind / "best.pt"
        summary_path = out / kind / "summary.json"
        if not src.exists():
            continue
        summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
        _, _, info = load_policy(src, check_manifest=False)
        target = dest / f"{kind}-{info['network']}.pt"
        shutil.copyfile(src, target)
        demos = out / "demos" / "summary.json"
        entry = {"kind": kind, "network": info["network"], "format": info["format"],
                 "features": info["features"], "training": summary.get("config", {}),
                 "wall_s": summary.get("wall_s"), "selected_by": summary.get("best"),
                 "demos": json.loads(demos.read_text()) if demos.exists() else None}
        if "reselection" in summary:  # a selection made after the stage, with its reasons
            entry["reselection"] = summary["reselection"]
        if kind == "cnn":
            entry["steps"] = {"gradient_samples": summary.get("samples_seen"),
                              "epochs_done": summary.get("epochs_done"),
                              "demo_samples": summary.get("samples")}
            dagger = summary.get("dagger")
            if dagger and any(r["replaced_best"] for r in dagger["rounds"]):
                entry["selected_by"] = dagger["selected"]
            if dagger:
                entry["dagger"] = {"config": dagger["config"], "wall_s": dagger["wall_s"],
                                   "rounds": [{k: r[k] for k in ("round", "expert_share",
                                                                 "samples", "samples_total",
                                                                 "replaced_best")}
                                              | {"success": r["best"]["success"]}
                                              for r in dagger["rounds"]]}
        else:
            best = summary.get("best") or {}
            entry["steps"] = {"ppo_env_steps_total": summary.get("steps"),
                              "ppo_env_steps_selected": best.get("steps"),
                              "rollbacks": summary.get("rollbacks")}
            state_path = out / kind / "state.json"
            state = json.loads(state_path.read_text()) if state_path.exists() else {}
            source = Path(state["init"]).name if state.get("init") else "best.pt"
            epoch = (state.get("init_info") or {}).get("epoch")
            entry["init"] = f"cnn ({source}{f', epoch {epoch}' if epoch else ''}) + critic warm-up"
            entry["critic_warmup"] = summary.get("critic_warmup")
        write_manifest_entry(target, entry)
        shipped.append(target)
    return shipped


def run_all(out: Path, demo_episodes: int, demo_workers: int, cnn: CNNConfig,
            ppo: PPOConfig, parallel_ppo: bool = True, resume: bool = True,
            progress: Progress = _noop, do_ship: bool = True,
            dagger_rounds: int = 0) -> dict[str, Any]:
    """Every stage in order: demos, cnn, ``dagger_rounds`` DAgger rounds (the CNN shipped
    then), then drlvo and drl (in two processes when ``parallel_ppo``), then shipping."""
    out.mkdir(parents=True, exist_ok=True)
    times: dict[str, Any] = {}
    t = time.perf_counter()
    stage_demos(out, demo_episodes, demo_workers, progress)
    times["demos_s"] = time.perf_counter() - t
    t = time.perf_counter()
    train_cnn(out, cnn, resume=resume, progress=progress, threads=1)
    times["cnn_s"] = time.perf_counter() - t
    if dagger_rounds:
        t = time.perf_counter()
        train_dagger(out, DaggerConfig(rounds=dagger_rounds), workers=demo_workers,
                     progress=progress, threads=1)
        times["dagger_s"] = time.perf_counter() - t
    if do_ship:
        ship(out, ("cnn",))
    t = time.perf_counter()
    if parallel_ppo:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        procs = [ctx.Process(target=_ppo_worker, args=(out, k, ppo, resume)) for k in
                 ("drlvo", "drl")]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
    else:
        for k in ("drlvo", "drl"):
            train_ppo(out, k, ppo, resume=resume, progress=progress)
    times["ppo_s"] = time.perf_counter() - t
    if do_ship:
        ship(out)
    (out / "pipeline.json").write_text(json.dumps(times, indent=1))
    return times


def _ppo_worker(out: Path, kind: str, cfg: PPOConfig, resume: bool) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    log = open(out / f"{kind}.out", "a", buffering=1)  # noqa: SIM115
    last = [0.0]

    def progress(done: float, total: float, desc: str) -> None:
        now = time.perf_counter()
        if now - last[0] > 30:
            last[0] = now
            log.write(f"{time.strftime('%H:%M:%S')} {desc}: {int(done)}/{int(total)}\n")

    train_ppo(out, kind, cfg, resume=resume, progress=progress, threads=1)


def __getattr__(name: str) -> Any:
    # lets pickle (SB3 checkpoints) find the lazily defined extractor class
    if name == "DRLVOExtractor":
        return _extractor_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CNNConfig", "DEFAULT_OUT", "DaggerConfig", "PPOConfig", "actor_critic_into_sb3",
           "eval_seeds", "evaluate_weights", "run_all", "sb3_to_actor_critic", "ship",
           "stage_demos", "train_cnn", "train_dagger", "train_ppo", "warm_up_critic"]
