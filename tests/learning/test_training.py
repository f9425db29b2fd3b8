"""A tiny end-to-end training run: demonstrations, CNN, PPO; weights really change, and both
stages resume from their checkpoints."""

from __future__ import annotations

import dataclasses
import json

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

TASK = {"peds": 3, "max_steps": 30, "warmup_steps": 2}


def _state(path):
    return torch.load(path, weights_only=True)["state_dict"]


@pytest.mark.slow
def test_tiny_pipeline_trains_and_resumes(tmp_path):
    from navkit.learning.networks import ActorCritic
    from navkit.learning.policies import load_policy, read_manifest
    from navkit.learning.train import CNNConfig, PPOConfig, ship, stage_demos, train_cnn, train_ppo

    out = tmp_path / "run"
    demos = stage_demos(out, 2, 1, task=TASK)
    assert demos["episodes"] == 2 and demos["samples"] > 0

    cnn_cfg = CNNConfig(epochs=1, eval_episodes=1, task=TASK, checkpoint_every=1)
    first = train_cnn(out, cnn_cfg)
    assert first["epochs_done"] == 1 and (out / "cnn" / "best.pt").exists()
    torch.manual_seed(cnn_cfg.seed)
    init = ActorCritic("compact", critic=False).state_dict()
    trained = _state(out / "cnn" / "best.pt")
    assert any(not torch.equal(init[k], trained[k]) for k in init if "weight" in k)
    # resume: one more epoch continues the same run
    second = train_cnn(out, dataclasses.replace(cnn_cfg, epochs=2))
    assert second["epochs_done"] == 2
    assert second["samples_seen"] == 2 * first["samples_seen"]

    ppo_cfg = PPOConfig(total_steps=128, n_steps=64, batch_size=32, n_epochs=1, eval_every=64,
                        eval_episodes=1, critic_warmup_steps=32, task=TASK)
    r1 = train_ppo(out, "drlvo", ppo_cfg)
    assert r1["steps"] >= 128
    cur = _state(out / "drlvo" / "current.pt")
    cnn = _state(out / "cnn" / "best.pt")
    assert not torch.equal(cur["action.weight"], cnn["action.weight"])  # PPO updated it
    assert (out / "drlvo" / "latest.zip").exists()
    r2 = train_ppo(out, "drlvo", dataclasses.replace(ppo_cfg, total_steps=256))
    assert r2["steps"] >= 256 and r2["wall_s"] > r1["wall_s"]
    log = [json.loads(line) for line in (out / "drlvo" / "log.jsonl").read_text().splitlines()]
    assert sum(e.get("event") == "critic_warmup" for e in log) == 1  # resumed, not restarted
    evals = [e for e in log if e.get("event") == "eval"]
    assert evals[0]["steps"] == 0  # the starting policy was a candidate
    assert all("success" in e for e in evals)

    shipped = ship(out, ("cnn", "drlvo"), dest=tmp_path / "ship")
    assert sorted(p.name for p in shipped) == ["cnn-compact.pt", "drlvo-compact.pt"]
    man = read_manifest(tmp_path / "ship")
    assert man["files"]["drlvo-compact.pt"]["steps"]["ppo_env_steps_total"] >= 256
    for p in shipped:
        load_policy(p)  # hash and architecture check out


@pytest.mark.slow
def test_dagger_rounds_label_the_learners_states_and_resume(tmp_path):
    from navkit.learning.demos import DemoSet, demo_files
    from navkit.learning.train import CNNConfig, DaggerConfig, stage_demos, train_cnn, train_dagger

    out = tmp_path / "run"
    stage_demos(out, 2, 1, task=TASK)
    train_cnn(out, CNNConfig(epochs=1, eval_episodes=1, task=TASK))
    cfg = DaggerConfig(rounds=1, episodes=2, epochs=1, eval_episodes=1, task=TASK)
    first = train_dagger(out, cfg)
    assert [r["round"] for r in first["rounds"]] == [1]
    r1 = first["rounds"][0]
    assert r1["episodes"] == 2 and r1["samples"] > 0 and r1["expert_share"] == 0.5
    base = len(DemoSet.load(demo_files(out / "demos")))
    assert r1["samples_total"] == base + r1["samples"]  # fine-tuned on everything so far
    second = train_dagger(out, dataclasses.replace(cfg, rounds=2))  # resumes: one more round
    assert [r["round"] for r in second["rounds"]] == [1, 2]
    assert second["rounds"][1]["expert_share"] == 0.25
    assert second["rounds"][1]["samples_total"] == base + r1["samples"] + \
        second["rounds"][1]["samples"]
    summary = json.loads((out / "cnn" / "summary.json").read_text())
    assert [(r["round"], r["samples"]) for r in summary["dagger"]["rounds"]] == \
        [(r["round"], r["samples"]) for r in second["rounds"]]
