"""The training pipeline: a tiny run of every stage, resume, shipping, safe checkpoints."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

pytest.importorskip("torch")


def _tiny(workers: int = 1):
    from navkit.learning.lookahead import LookaheadConfig
    from navkit.learning.pipeline import ImitationConfig, PipelineConfig

    imitation = ImitationConfig(demo_trials=2, legs_per_trial=2, cnn_epochs=1,
                                cnn_select_epochs=(1,), dagger_rounds=1, dagger_crowd_rounds=1,
                                lookahead_rounds=1,
                                lookahead=LookaheadConfig(hold_s=0.25, horizon_s=0.5),
                                dagger_trials=2,
                                dagger_epochs=1, dagger_keep="last", select_trials=1,
                                select_goals=2, workers=workers)
    ppo = {"total_steps": 200, "legs_per_trial": 1, "trials_per_iter": 1, "select_every": 1,
           "critic_warmup_iters": 1, "batch_size": 64, "select_trials": 1}
    return PipelineConfig(imitation=imitation, ppo=ppo, kinds=("drlvo",), a1_kinds=())


@pytest.mark.slow
def test_tiny_pipeline_trains_resumes_and_ships(tmp_path):
    from navkit.learning.pipeline import run_all, ship
    from navkit.learning.weight_files import load_policy, read_manifest

    out = tmp_path / "run"
    record = run_all(out, _tiny(), do_ship=False, command="navkit train all (test)")
    assert set(record["stages"]) == {"demos", "cnn", "dagger", "drlvo"}
    demos = json.loads((out / "demos" / "summary.json").read_text())
    assert demos["samples"] > 0 and 0.0 <= demos["teacher_success"] <= 1.0
    cnn = json.loads((out / "cnn" / "summary.json").read_text())
    scores = json.loads((out / "cnn" / "scores.json").read_text())
    assert cnn["scoring_wall_s"] > 0  # the selections count in the stage's wall time
    assert cnn["scoring_wall_s"] == pytest.approx(sum(s["score_s"] for s in scores.values()))
    assert cnn["wall_s"] == pytest.approx(cnn["fit_wall_s"] + cnn["scoring_wall_s"])
    dagger = json.loads((out / "dagger" / "summary.json").read_text())
    assert dagger["rounds"][0]["samples_total"] > demos["samples"]  # the learner's states
    assert [r["round"] for r in dagger["rounds"]] == [1, 2, 3]
    # the stage hands on its last round's fit, whatever the rounds scored
    assert all(r["kept"] for r in dagger["rounds"]) and dagger["best"]["round"] == 3
    assert ((out / "dagger" / "best.pt").read_bytes()
            == (out / "dagger" / "round-3" / "fit" / "epoch-1.pt").read_bytes())
    look = json.loads((out / "dagger" / "round-3" / "data" / "collect.json").read_text())
    assert look["teacher_legs"] == 0  # the lookahead round: the learner drives every leg
    counts = dagger["rounds"][2]["lookahead"]
    assert counts["branched"] >= counts["teacher_contacts"] >= counts["relabelled"] >= 0
    assert counts["branched"] == sum(s["branched"] for s in look["shards"].values())
    crowd = json.loads((out / "dagger" / "round-2" / "data" / "collect.json").read_text())
    lo, hi = _tiny().imitation.dagger_crowd
    assert all(s["world"] == "lobby" and lo <= s["peds"] <= hi
               for s in crowd["shards"].values())  # the crowd round: the lobby, 25-55
    assert crowd["teacher_legs"] == 0  # the learner drives every leg
    # the rounds refit the cnn stage's network with its loss, and the summary says so,
    # whatever the call that (re)writes it says
    from dataclasses import replace

    from navkit.learning.pipeline import stage_dagger

    (out / "dagger" / "summary.json").unlink()
    other = replace(_tiny().imitation, network="cpu", stop_weight=3.0)
    redone = stage_dagger(out, other)["config"]
    assert redone["network"] == cnn["config"]["network"] == "cpu-set"
    assert redone["stop_weight"] == cnn["config"]["stop_weight"] == 1.0
    log = [json.loads(line) for line in (out / "drlvo" / "log.jsonl").read_text().splitlines()]
    its = [r for r in log if r["event"] == "iteration"]
    assert its and its[0]["actor_trained"] is False  # the critic is warmed up first
    assert all(r["env_steps_per_s"] > 0 for r in its)
    # a second sitting finds every stage done and changes nothing
    before = (out / "drlvo" / "best.pt").read_bytes()
    again = run_all(out, _tiny(), do_ship=False)
    assert again["sittings"] == 2
    assert [s["sitting"] for s in again["sitting_log"]] == [1, 2]
    assert again["sitting_log"][0]["command"] == "navkit train all (test)"
    assert "commit" in again["sitting_log"][1] and again["sitting_log"][1]["started"]
    assert (out / "drlvo" / "best.pt").read_bytes() == before
    record_path = out / "pipeline.json"  # a note on what was done to the folder by hand
    record = json.loads(record_path.read_text())
    record_path.write_text(json.dumps(record | {"notes": ["a stage removed (test)"]}))
    dest = tmp_path / "weights"
    shipped = ship(out, ("cnn", "drlvo"), dest=dest)
    assert [p.name for p in shipped] == ["cnn-cpu-set.pt", "drlvo-cpu-set.pt"]
    manifest = read_manifest(dest)["files"]
    entry = manifest["drlvo-cpu-set.pt"]
    assert entry["command"] == "navkit train all (test)"
    assert entry["machine"]["cores"] >= 1 and entry["steps"]["ppo_env_steps_total"] >= 200
    assert entry["init"]["dagger_rounds"][0]["round"] == 1
    assert len(entry["sittings"]) == 2
    assert entry["notes"] == ["a stage removed (test)"]
    model, _, info = load_policy(dest / "drlvo-cpu-set.pt", kind="drlvo")
    assert info["network"] == "cpu-set"


def test_selection_prefers_success_then_no_walls_then_speed():
    from navkit.learning.imitation import better

    def score(success, static=0.0, speed=0.38):
        return {"success": success, "collision_static": static, "speed_mps": speed}

    assert better(score(0.80), None) and not better(None, score(0.80))
    assert better(score(0.81, speed=0.30), score(0.80, speed=0.45))
    assert better(score(0.80, static=0.0, speed=0.30), score(0.80, static=0.01, speed=0.45))
    assert better(score(0.80, speed=0.39), score(0.80, speed=0.38))
    assert not better(score(0.80), score(0.80))  # an exact tie keeps the incumbent
    assert better(score(0.80, speed=0.38), score(0.80, speed=None))


def _paired(outcomes: str) -> dict:
    return {"success": outcomes.count("1") / len(outcomes), "collision_static": 0.0,
            "speed_mps": 0.4, "outcomes": outcomes}


def test_a_lead_counts_as_resolved_only_when_the_paired_legs_resolve_it():
    from navkit.learning.imitation import resolved_worse

    start = _paired("1" * 300)
    # 20 legs lost that the start won, none won that it lost: McNemar p = 2 / 2^20
    assert resolved_worse(_paired("0" * 20 + "1" * 280), start)
    # 5 lost, none won (p = 2 / 2^5 = 0.06): a lead the legs do not resolve
    lost = _paired("0" * 5 + "1" * 295)
    assert not resolved_worse(lost, start)
    tie = _paired("0" + "1" * 299)
    assert not resolved_worse(_paired("1" * 299 + "0"), tie)  # equal success
    assert not resolved_worse(start, _paired("0" * 20 + "1" * 280))  # it is ahead
    # scores of different legs, or without outcomes, never pair
    assert not resolved_worse(_paired("0" * 20 + "1" * 180), start)
    assert not resolved_worse({"success": 0.5, "collision_static": 0.0}, start)


def test_a_selections_outcomes_follow_trial_and_leg_whatever_order_the_workers_finish(
        monkeypatch, weights_file):
    from navkit.learning import imitation

    def scored(job):
        trial = job[5]
        return [{"trial": trial, "leg": i, "outcome": "success" if (trial + i) % 2 else
                 "collision", "kind": None, "speed": 0.4, "error": None} for i in range(3)]

    def backwards(fn, jobs, workers, on_result, tasks_per_worker=8):
        for job in reversed(jobs):
            on_result(fn(job))

    monkeypatch.setattr(imitation, "_scored_trial", scored)
    monkeypatch.setattr(imitation, "pool_map", backwards)
    score = imitation.protocol_score(weights_file("drlvo", "cpu"), "drlvo", trials=2,
                                     workers=2)
    assert score["outcomes"] == "010" + "101" and score["success"] == 0.5


def test_ppo_hands_on_the_better_policy_or_its_last_unless_the_start_resolves_ahead():
    from navkit.learning.ppo import PPOConfig, hands_on

    start, collapsed = _paired("1" * 300), _paired("0" * 40 + "1" * 260)
    near = _paired("0" * 4 + "1" * 296)
    last = PPOConfig(keep="last")
    assert hands_on(start, None, None, final=False, cfg=last)  # the start, kept meanwhile
    assert not hands_on(_paired("1" * 300), start, start, final=False, cfg=last)
    assert hands_on(near, start, start, final=True, cfg=last)  # below, not resolved
    assert not hands_on(collapsed, start, start, final=True, cfg=last)
    best = PPOConfig()
    assert best.keep == "best"
    assert not hands_on(near, start, start, final=True, cfg=best)
    assert hands_on(start, near, near, final=True, cfg=best)
    with pytest.raises(ValueError, match="'last' or 'best', not 'first'"):
        PPOConfig(keep="first")


def test_training_trials_depend_on_their_index_only():
    from navkit.learning.imitation import TRAIN_WORLDS, training_trials

    a = training_trials(6, 10)
    assert training_trials(2, 12) == a[2:4]
    families = {t.world.split("-")[0] for t in a}
    assert families == set(TRAIN_WORLDS)  # six trials visit every training world
    assert not families & {"autolab", "cumberland", "freiburg", "square"}
    for t in a:
        lo, hi = TRAIN_WORLDS[t.world.split("-")[0]]
        assert lo <= t.peds <= hi
    assert [t.world for t in a if t.world.startswith("office")] == ["office-10", "office-13"]


def test_labelling_planner_records_the_teachers_label_while_the_learner_drives(observation):
    from navkit.learning.env import command_to_action
    from navkit.learning.imitation import LabellingPlanner
    from navkit.planners.base import Command, Planner
    from navkit.robot import TURTLEBOT2

    class Fixed(Planner):
        def __init__(self, v, w):
            super().__init__()
            self.cmd = Command(v, w)

        def act(self, obs):
            return self.cmd

    rec = LabellingPlanner(Fixed(0.4, 1.0), Fixed(0.1, -0.5), beta=0.0, seed=0)
    rec.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = rec.act(observation())
    assert (cmd.v, cmd.w) == (0.1, -0.5)  # the learner drives
    assert np.allclose(rec.buffer.action[0], command_to_action(0.4, 1.0, 0.5, 2.0))
    teach = LabellingPlanner(Fixed(0.4, 1.0), Fixed(0.1, -0.5), beta=1.0, seed=0)
    teach.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    assert teach.act(observation()).v == 0.4 and teach.legs_driven_by == ["teacher"]


def test_gae_without_bootstrap_at_episode_ends():
    from navkit.learning.ppo import _gae

    r = np.array([1.0, 1.0, 5.0, 2.0], np.float32)
    v = np.zeros(4, np.float32)
    d = np.array([False, False, True, True])
    adv, ret = _gae(r, v, d, gamma=0.5, lam=1.0)
    assert ret == pytest.approx([1 + 0.5 + 0.25 * 5, 1 + 0.5 * 5, 5.0, 2.0])


def test_fit_resumes_by_epoch_and_refuses_a_planted_checkpoint(tmp_path):
    from navkit.learning.demos import DemoBuffer
    from navkit.learning.features import DRLVOFeatures, FeatureConfig
    from navkit.learning.imitation import FitConfig, fit_policy, load_state
    from navkit.learning.weight_files import WeightsError

    rng = np.random.default_rng(0)
    buf = DemoBuffer()
    fc = FeatureConfig()
    for k in range(64):
        buf.current_episode = k // 8
        peds = np.zeros((2, 80, 80), np.float32)
        peds[:, rng.integers(80), rng.integers(80)] = rng.uniform(-1, 1, 2)
        buf.add(DRLVOFeatures(rng.uniform(-1, 1, (fc.lidar_rows, 80)).astype(np.float32),
                              peds, rng.uniform(-1, 1, 2).astype(np.float32)),
                rng.uniform(-1, 1, 2))
    np.savez(tmp_path / "shard.npz", **buf.arrays())
    files = [tmp_path / "shard.npz"]
    one = fit_policy(tmp_path / "fit", files, FitConfig(epochs=1, batch_size=16), "cnn")
    first = (tmp_path / "fit" / "epoch-1.pt").read_bytes()
    two = fit_policy(tmp_path / "fit", files, FitConfig(epochs=2, batch_size=16), "cnn")
    assert len(one["epochs"]) == 1 and len(two["epochs"]) == 2
    assert (tmp_path / "fit" / "epoch-1.pt").read_bytes() == first

    class Exploit:
        def __reduce__(self):
            return (print, ("planted code ran",))

    with open(tmp_path / "fit" / "optimizer.pt", "wb") as f:
        pickle.dump(Exploit(), f)
    with pytest.raises(WeightsError, match="optimizer.pt is not a weights-only"):
        load_state(tmp_path / "fit" / "optimizer.pt")
    with pytest.raises(WeightsError, match="not a weights-only"):
        fit_policy(tmp_path / "fit", files, FitConfig(epochs=3, batch_size=16), "cnn")


def test_ppo_resume_refuses_a_planted_checkpoint(tmp_path, weights_file):
    """A PPO stage folder with a pickle in place of its actor state is refused before
    anything of it runs (the checkpoints are weights-only state dicts plus JSON)."""
    from navkit.learning.ppo import PPOConfig, train_ppo
    from navkit.learning.weight_files import WeightsError

    init = weights_file("cnn", "cpu")
    stage = tmp_path / "drlvo"
    stage.mkdir()
    (stage / "state.json").write_text(json.dumps({"iteration": 1, "steps": 10, "wall_s": 0.0,
                                                  "best": None, "scores": [], "init": ""}))

    class Exploit:
        def __reduce__(self):
            return (print, ("planted code ran",))

    with open(stage / "actor.pt", "wb") as f:
        pickle.dump(Exploit(), f)
    with pytest.raises(WeightsError, match="actor.pt is not a weights-only"):
        train_ppo(tmp_path, "drlvo", init, PPOConfig(total_steps=20, workers=1))


def test_a_selection_whose_every_leg_errs_is_an_error_not_a_zero_score(monkeypatch,
                                                                        weights_file):
    from navkit.learning import imitation

    failed = {"outcome": "error", "kind": None, "speed": None,
              "error": "planner could not be constructed: network='x'"}
    monkeypatch.setattr(imitation, "_scored_trial", lambda job: [failed, failed])
    with pytest.raises(ValueError, match="every selection leg of drlvo ended in an error, "
                                         "e.g. planner could not be constructed"):
        imitation.protocol_score(weights_file("drlvo", "cpu"), "drlvo", trials=1, workers=1)
    monkeypatch.setattr(imitation, "_scored_trial",
                        lambda job: [failed, {"outcome": "success", "kind": None, "speed": 0.4,
                                              "error": None}])
    score = imitation.protocol_score(weights_file("drlvo", "cpu"), "drlvo", trials=1,
                                     workers=1)
    assert score["errors"] == 1 and score["success"] == 0.5


def test_protocol_score_runs_the_trials_of_its_seed(monkeypatch, weights_file):
    from navkit.learning import imitation

    jobs = []

    def scored(job):
        jobs.append(job)
        return [{"outcome": "success", "kind": None, "speed": 0.4, "error": None}]

    monkeypatch.setattr(imitation, "_scored_trial", scored)
    imitation.protocol_score(weights_file("drlvo", "cpu"), "drlvo", trials=2, workers=1,
                             seed=123)
    assert [(j[4], j[5]) for j in jobs] == [(123, 0), (123, 1)]
    imitation.protocol_score(weights_file("drlvo", "cpu"), "drlvo", trials=1, workers=1)
    assert jobs[-1][4] == imitation.SELECT_SEED


@pytest.mark.slow
def test_ppo_scores_its_start_on_its_own_selection_trials(monkeypatch, tmp_path, weights_file):
    """The start is scored again on PPO's selection seeds (not the imitation stages', on
    which it was chosen as the best round), and by default only the start and the last
    iteration are scored."""
    from navkit.learning import ppo
    from navkit.learning.imitation import SELECT_SEED

    calls = []

    def score(path, kind, trials, workers, goals, seed):
        calls.append(seed)
        return {"legs": 1, "success": 0.5, "collision_pedestrian": 0.5,
                "collision_static": 0.0, "timeout": 0.0, "errors": 0, "speed_mps": 0.3}

    monkeypatch.setattr(ppo, "protocol_score", score)
    cfg = ppo.PPOConfig(total_steps=700, legs_per_trial=1, trials_per_iter=1, workers=1,
                        critic_warmup_iters=1, batch_size=64, select_trials=1, select_goals=1)
    summary = ppo.train_ppo(tmp_path, "drlvo", weights_file("cnn", "cpu"), cfg)
    assert summary["iterations"] >= 2
    assert calls == [ppo.PPO_SELECT_SEED] * 2 and ppo.PPO_SELECT_SEED > SELECT_SEED + 1000
    log = [json.loads(r) for r in (tmp_path / "drlvo" / "log.jsonl").read_text().splitlines()]
    assert [r["steps"] for r in log if r["event"] == "select"] == [0, summary["steps"]]
