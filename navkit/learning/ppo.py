"""PPO for DRL-VO, DRL and the A1 baselines on the protocol's own legs.

Proximal policy optimisation (Schulman, Wolski, Dhariwal, Radford & Klimov, "Proximal Policy
Optimization Algorithms", 2017) with generalised advantage estimation (Schulman et al.,
ICLR 2016) on the paper's reward (Xie & Dames, T-RO 2023, Sec. IV-C;
:mod:`navkit.learning.rewards`): r_g + r_c + r_w + r_d for ``drlvo``, without r_d for ``drl``.

Rollouts are protocol trials (:mod:`navkit.learning.rollouts`): each leg is an episode,
ending on contact (r = -20), at the goal (+20) or at the protocol's timeout (-20).
The per-step terms are the paper's: 3.2 x progress to the goal [m], -0.2 (1.2 - d) within
1.2 m of the nearest scan return, -0.1 |w| above 1 rad/s and r_d. The paper's "collision"
(a return within 0.3 m) is the protocol's contact here, so the task trained is the task
judged. Workers (``workers`` processes) run one trial each with the current policy and a
seed of their own; the update (this module) runs in the main process.

Against the collapse PPO fine-tuning is known for (the original's users report spinning in
place; three runs from a cloned policy collapsed within 5,000 steps here, docs/learning.md):

- the policy starts from the DAgger policy, with a small state-independent standard
  deviation (``log_std_init``);
- the critic is an MLP head (FC 128 + tanh -> 1, the original's ``vf`` net) on the policy's
  features with the gradient stopped, so value regression on returns of +-20 cannot move the
  features the actor relies on, and one forward pass of the encoder serves both (half the
  update's cost of a critic with its own encoder); it is trained alone for
  ``critic_warmup_iters`` iterations before the policy moves;
- an imitation term ``bc_coef * |mu(s) - a_teacher(s)|^2`` toward the teacher's label of every
  visited state (the teacher labels while the learner drives, as in DAgger) decays
  geometrically from ``bc_coef`` to ``bc_final`` over the run;
- an epoch stops early once the approximate KL divergence passes ``target_kl``;
- the start and the last iteration are scored on protocol trials of the lobby with seeds of
  their own (``select_seed``: disjoint from training, from the reported seed 0 and from the
  imitation stages' selection, which chose the start; reusing the start's DAgger score
  biased it upward, docs/learning.md, "Session 21"), 1,200 legs each, and the stage hands
  on the better of the two (``keep="best"``; with ``keep="last"`` the last iteration unless
  the start beats it by a margin those paired legs resolve, :func:`hands_on`). Until
  session 27 the scores had 300 legs, which chose between near-equal policies by chance
  (docs/learning.md, "Session 26").

The A1 baselines (``a1-rd``, ``a1-rc``; :mod:`navkit.learning.a1`) run the same loop from
scratch: a freshly initialised :class:`~navkit.learning.a1_networks.A1Network`, decisions at
10 Hz (the trials' ``control_hz``), the A1 reward, the teacher's command as the nearest A1
action for the imitation term (a cross-entropy for the discrete A1-RD), an entropy bonus
(``ent_coef``) and no selection of the untrained start
(:class:`~navkit.learning.rollouts.A1RolloutPlanner`).

Everything is resumable: ``state.json`` and weights-only torch state dicts per iteration.
"""

from __future__ import annotations

import json
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navkit.learning.a1 import A1_KINDS, A1ObservationConfig
from navkit.learning.features import FeatureConfig
from navkit.learning.imitation import (
    append_log,
    better,
    load_state,
    no_progress,
    protocol_score,
    resolved_worse,
    training_trials,
)
from navkit.learning.rollouts import rollout_batches, run_rollout_trial

Progress = Callable[[float, float, str], None]
#: first training-trial index of the PPO rollouts (the imitation stages use lower ones)
ROLLOUT_TRIAL0 = 1_000_000
#: offset of each kind's rollout trials from ROLLOUT_TRIAL0 (disjoint training trials)
ROLLOUT_OFFSETS = {"drlvo": 0, "drl": 500_000, "a1-rd": 1_000_000, "a1-rc": 1_500_000}
PPO_KINDS = tuple(ROLLOUT_OFFSETS)
#: first trial seed of the PPO stages' selections: disjoint from the imitation stages'
#: (``SELECT_SEED``, 20,000,000 on), whose best round is PPO's start
PPO_SELECT_SEED = 21_000_000


@dataclass
class PPOConfig:
    """PPO settings (defaults: what ``navkit train all`` runs)."""

    total_steps: int = 300_000
    legs_per_trial: int = 10
    trials_per_iter: int = 2
    n_epochs: int = 3
    batch_size: int = 512
    lr: float = 1e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float = 0.03
    log_std_init: float = -1.6
    bc_coef: float = 1.0
    bc_final: float = 0.05
    critic_warmup_iters: int = 2
    ent_coef: float = 0.0
    """weight of the policy's entropy in the actor's loss [-]"""
    noise_tau_s: float = 0.0
    """correlation time of DRL-VO's exploration noise [s]; 0: a fresh draw at every decision
    (:class:`~navkit.learning.rollouts.RolloutPlanner`)"""
    teacher_view: str = "mht"
    """what the teacher of the imitation term reads: ``mht`` (the learner's Observation) or
    ``ground-truth`` (the true pedestrians; :class:`~navkit.learning.imitation.TeacherLabels`)"""
    select_every: int = 0
    """iterations between selections; 0: the start and the last iteration only (two
    selections a stage; the 12 of sessions 14-16 and the 3 of sessions 17-20 spent 4 min
    each on selections none of which resolved from the start's score, docs/learning.md,
    "Session 17" and "Session 21")"""
    select_seed: int = PPO_SELECT_SEED
    """first trial seed of the selections (:func:`~navkit.learning.imitation.protocol_score`)"""
    keep: str = "best"
    """which policy the stage hands on: ``best`` (the higher of the scored policies,
    :func:`~navkit.learning.imitation.better`: PPO's output only where it beats the start on
    the selection legs) or ``last`` (the last iteration, PPO's output, unless the start beats
    it by a margin the selection legs resolve: McNemar's exact test, p < ``keep_p``; a guard
    against collapse only)"""
    keep_p: float = 0.05
    """the p-value below which the start's lead over the last iteration counts as resolved"""
    select_trials: int = 48
    """protocol trials of 25 lobby legs a selection scores: 1,200 legs, about 6 min of the two
    cores. The 300 legs of sessions 14-26 (the imitation stages' and the A1 stages' size)
    kept PPO's output or its start by chance: in session 26 they preferred the output by
    +0.013 and 2,400 held-out legs put it 0.019 below the start (docs/learning.md)"""
    select_goals: int = 25
    workers: int = 2
    threads: int = 2
    """torch threads of the update, which runs while the rollout workers are idle: on two
    cores 0.335 ms a sample against 0.459 with one (the ``cpu-set`` network, 3 epochs;
    docs/learning.md, Benchmarks)"""
    seed: int = 0
    time_budget_s: float | None = None

    def __post_init__(self) -> None:
        if self.keep not in ("last", "best"):
            raise ValueError(f"the PPO policy to keep is 'last' or 'best', not {self.keep!r}")


def _new_actor(kind: str, init: Path | None, cfg: PPOConfig) -> tuple[Any, Any]:
    """(the policy PPO starts from, its observation configuration): the weight file ``init``
    for DRL-VO and DRL, a seeded fresh A1 network for the A1 kinds (``init`` None)."""
    import torch

    if kind in A1_KINDS:
        from navkit.learning.a1_networks import A1Network

        if init is not None:
            raise ValueError(f"{kind} trains from scratch; got init={init}")
        torch.manual_seed(cfg.seed)
        return A1Network(kind, critic=True, log_std_init=cfg.log_std_init), \
            A1ObservationConfig()
    from navkit.learning.networks import ActorCritic
    from navkit.learning.weight_files import load_policy

    if init is None:
        raise ValueError(f"{kind} starts from a weight file (the DAgger policy)")
    start, _, info = load_policy(init, check_manifest=False)
    actor = ActorCritic(info["network"], critic=True)
    actor.load_state_dict(start.state_dict(), strict=False)
    with torch.no_grad():
        actor.log_std.fill_(cfg.log_std_init)
    return actor, FeatureConfig()


def _gae(rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, gamma: float,
         lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns; every episode ends with ``done`` (no bootstrap)."""
    adv = np.zeros_like(rewards)
    last = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        nxt = 0.0 if dones[t] else values[t + 1]
        delta = rewards[t] + gamma * nxt - values[t]
        last = delta + gamma * lam * (0.0 if dones[t] else last)
        adv[t] = last
    return adv, adv + values


def train_ppo(out: Path, kind: str, init: Path | None, cfg: PPOConfig | None = None,
              progress: Progress = no_progress) -> dict[str, Any]:
    """PPO for ``kind`` (``drlvo`` with r_d, ``drl`` without, from the weight file ``init``;
    ``a1-rd`` / ``a1-rc`` from scratch, ``init`` None); writes ``out/<kind>``: ``best.pt``,
    ``log.jsonl``, ``state.json``, ``summary.json``."""
    import torch

    from navkit.learning.networks import set_encoder_points
    from navkit.learning.weight_files import save_policy

    if kind not in PPO_KINDS:
        raise ValueError(f"PPO stage must be one of {', '.join(PPO_KINDS)}, got {kind!r}")
    cfg = cfg or PPOConfig()
    torch.set_num_threads(cfg.threads)
    stage = out / kind
    stage.mkdir(parents=True, exist_ok=True)
    state_path = stage / "state.json"
    actor, feats = _new_actor(kind, init, cfg)
    if state_path.exists():
        state = json.loads(state_path.read_text())
        actor.load_state_dict(load_state(stage / "actor.pt"))
    else:
        state = {"iteration": 0, "steps": 0, "wall_s": 0.0, "best": None, "scores": [],
                 "init": str(init) if init is not None else "scratch"}
    head = actor.critic_parameters()
    head_ids = {id(p) for p in head}
    opt_pi = torch.optim.Adam([p for p in actor.parameters() if id(p) not in head_ids],
                              lr=cfg.lr)
    opt_vf = torch.optim.Adam(head, lr=1e-3)
    if (stage / "opt.pt").exists():
        saved = load_state(stage / "opt.pt")
        opt_pi.load_state_dict(saved["pi"])
        opt_vf.load_state_dict(saved["vf"])
    t0 = time.perf_counter()
    wall0 = float(state["wall_s"])
    current = stage / "current.pt"

    def elapsed() -> float:
        return wall0 + time.perf_counter() - t0

    def select(final: bool) -> None:
        actor.eval()
        path = save_policy(actor, current, kind, feats, {"ppo_steps": state["steps"]})
        s = protocol_score(path, kind, trials=cfg.select_trials, workers=cfg.workers,
                           goals=cfg.select_goals, seed=cfg.select_seed)
        rec = {"event": "select", "iteration": state["iteration"], "steps": state["steps"],
               "wall_s": elapsed(), **s}
        if hands_on(rec, state["best"], state["scores"][0] if state["scores"] else None,
                    final, cfg):
            shutil.copyfile(path, stage / "best.pt")
            state["best"] = rec
            rec["new_best"] = True
        state["scores"].append(rec)
        append_log(stage / "log.jsonl", rec)

    def save() -> None:
        state["wall_s"] = elapsed()
        for name, obj in (("actor.pt", actor.state_dict()),
                          ("opt.pt", {"pi": opt_pi.state_dict(), "vf": opt_vf.state_dict()})):
            torch.save(obj, stage / (name + ".tmp"))
            (stage / (name + ".tmp")).replace(stage / name)
        state_path.write_text(json.dumps(state, indent=1))

    if state["best"] is None and init is not None:  # the start is a policy worth keeping
        select(final=False)
        save()
    pool = None
    if cfg.workers > 1:
        import multiprocessing as mp

        pool = mp.get_context("spawn").Pool(cfg.workers)  # kept: spawning costs seconds
    while state["steps"] < cfg.total_steps:
        if cfg.time_budget_s and elapsed() > cfg.time_budget_s:
            break
        it = state["iteration"]
        tic = time.perf_counter()
        actor.eval()
        save_policy(actor, current, kind, feats, {"ppo_steps": state["steps"]})
        first = ROLLOUT_TRIAL0 + it * cfg.trials_per_iter + ROLLOUT_OFFSETS[kind]
        specs = training_trials(cfg.trials_per_iter, first, cfg.legs_per_trial)
        roll_dir = stage / "rollouts"
        roll_dir.mkdir(exist_ok=True)
        jobs = [(str(current), s, kind, str(roll_dir / f"{s.seed}.npz"), cfg.noise_tau_s,
                 cfg.teacher_view) for s in specs]
        results = (pool.map(run_rollout_trial, jobs) if pool is not None
                   else [run_rollout_trial(j) for j in jobs])
        results.sort(key=lambda r: r["seed"])
        rollout_s = time.perf_counter() - tic
        files = [r["file"] for r in results]
        parts = [dict(np.load(f)) for f in files]
        batch, labels = rollout_batches(kind, parts, set_encoder_points(actor))
        taken = np.concatenate([p["taken"] for p in parts])
        old_logp = np.concatenate([p["logp"] for p in parts])
        rewards = np.concatenate([p["reward"] for p in parts])
        dones = np.concatenate([p["done"] for p in parts])
        speeds = np.concatenate([p["v"] for p in parts])
        n = len(rewards)
        tic = time.perf_counter()
        with torch.no_grad():
            values = np.concatenate([
                actor.act_value(batch(np.arange(k, min(n, k + 1024))))
                [1].numpy() for k in range(0, n, 1024)])
        adv, ret = _gae(rewards, values, dones, cfg.gamma, cfg.gae_lambda)
        frac = min(1.0, state["steps"] / max(1, cfg.total_steps))
        bc = cfg.bc_coef * (cfg.bc_final / cfg.bc_coef) ** frac if cfg.bc_coef > 0 else 0.0
        train_actor = it >= cfg.critic_warmup_iters
        stats = _update(actor, opt_pi, opt_vf, batch, labels if bc > 0 else None, taken,
                        old_logp, adv, ret, cfg, bc, train_actor,
                        np.random.default_rng([cfg.seed, it]))
        update_s = time.perf_counter() - tic
        outcomes = [o for r in results for o in r["legs"]]
        rec = {"event": "iteration", "iteration": it, "steps": state["steps"] + n,
               "wall_s": elapsed(), "rollout_s": rollout_s, "update_s": update_s,
               "env_steps_per_s": n / (rollout_s + update_s),
               "update_ms_per_sample": 1e3 * update_s / max(1, n * cfg.n_epochs),
               "legs": len(outcomes),
               "success": float(np.mean([o == "success" for o in outcomes])) if outcomes
               else None,
               "collision": float(np.mean([o == "collision" for o in outcomes])) if outcomes
               else None,
               "return_per_leg": float(rewards.sum() / max(1, int(dones.sum()))),
               "speed_mps": float(np.mean(speeds)) if n else None,
               "bc_coef": bc, "actor_trained": train_actor, **stats}
        append_log(stage / "log.jsonl", rec)
        state["iteration"] = it + 1
        state["steps"] += n
        for f in files:
            Path(f).unlink(missing_ok=True)
        progress(min(state["steps"], cfg.total_steps), cfg.total_steps, f"{kind} PPO steps")
        if cfg.select_every and (it + 1) % cfg.select_every == 0:
            select(final=state["steps"] >= cfg.total_steps)
        save()
    if pool is not None:
        pool.close()
        pool.join()
    if not state["scores"] or state["scores"][-1]["steps"] != state["steps"]:
        select(final=True)
        save()
    summary = {"stage": kind, "config": asdict(cfg), "steps": state["steps"],
               "iterations": state["iteration"], "wall_s": state["wall_s"],
               "best": state["best"], "init": state["init"]}
    (stage / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def hands_on(score: dict[str, Any], kept: dict[str, Any] | None,
             start: dict[str, Any] | None, final: bool, cfg: PPOConfig) -> bool:
    """Whether the policy just scored (``score``) becomes the stage's file, given the score
    of the file kept so far (``kept``) and the stage's first score (``start``; None when the
    stage scored nothing yet). With ``keep="best"``: when it beats ``kept``
    (:func:`~navkit.learning.imitation.better`). With ``keep="last"``: the first score
    (the start, a policy worth keeping if the stage is interrupted) and the final one unless
    the start beats it by a resolved margin (:func:`~navkit.learning.imitation.resolved_worse`);
    scores in between are logged only."""
    if cfg.keep == "best" or kept is None:
        return better(score, kept)
    if not final:
        return False
    return start is None or not resolved_worse(score, start, cfg.keep_p)


def _update(actor: Any, opt_pi: Any, opt_vf: Any, batch: Callable[[np.ndarray], Any],
            labels: np.ndarray | None, taken: np.ndarray, old_logp: np.ndarray,
            adv: np.ndarray, ret: np.ndarray, cfg: PPOConfig, bc: float, train_actor: bool,
            rng: np.random.Generator) -> dict[str, float]:
    """The PPO epochs over one rollout: clipped surrogate (+ the imitation term toward
    ``labels``, + the entropy bonus) for the actor, value regression for the critic (the
    policy's :meth:`critic_value`: a head on the detached features for DRL-VO, its own
    network for A1); the actor's epochs stop early past ``target_kl``."""
    import torch

    actor.train()
    n = len(adv)
    a_t = torch.from_numpy(taken)
    lp_t = torch.from_numpy(old_logp)
    adv_t = torch.from_numpy(((adv - adv.mean()) / (adv.std() + 1e-8)).astype(np.float32))
    ret_t = torch.from_numpy(ret.astype(np.float32))
    labels_t = torch.from_numpy(labels) if labels is not None else None
    kls, clips, vfs, bcs = [], [], [], []
    stop = False
    for _ in range(cfg.n_epochs):
        perm = rng.permutation(n)
        for k in range(0, n, cfg.batch_size):
            idx = perm[k:k + cfg.batch_size]
            x = batch(idx)
            it = torch.from_numpy(idx)
            feats = actor.features(x)
            value = actor.critic_value(x, feats)
            vf_loss = ((value - ret_t[it]) ** 2).mean()
            opt_vf.zero_grad()
            (cfg.vf_coef * vf_loss).backward()
            opt_vf.step()
            vfs.append(vf_loss.item())
            if not train_actor or stop:
                continue
            out = actor.policy_head(feats)
            logp, entropy = actor.log_prob(out, a_t[it])
            ratio = (logp - lp_t[it]).exp()
            a = adv_t[it]
            pg = -torch.min(ratio * a, ratio.clamp(1 - cfg.clip_range,
                                                   1 + cfg.clip_range) * a).mean()
            loss = pg
            if labels_t is not None:
                bc_loss = actor.imitation_loss(out, labels_t[it])
                loss = pg + bc * bc_loss
                bcs.append(bc_loss.item())
            if cfg.ent_coef > 0:
                loss = loss - cfg.ent_coef * entropy.mean()
            opt_pi.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(opt_pi.param_groups[0]["params"], cfg.max_grad_norm)
            opt_pi.step()
            with torch.no_grad():
                kl = float(((ratio - 1) - (logp - lp_t[it])).mean())
            kls.append(kl)
            clips.append(float(((ratio - 1).abs() > cfg.clip_range).float().mean()))
            if kl > cfg.target_kl:
                stop = True
    return {"approx_kl": float(np.mean(kls)) if kls else 0.0,
            "clip_fraction": float(np.mean(clips)) if clips else 0.0,
            "value_loss": float(np.mean(vfs)) if vfs else 0.0,
            "bc_loss": float(np.mean(bcs)) if bcs else 0.0,
            "early_stop": stop}


__all__ = ["PPOConfig", "PPO_KINDS", "PPO_SELECT_SEED", "ROLLOUT_OFFSETS", "hands_on",
           "train_ppo"]
