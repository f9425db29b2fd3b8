"""Imitation in BARN's training worlds (navkit.learning.barn_training, issue 19): the
student view (features_of / action_of of the barn deployment), the world split, the default
weights of barn=true, and a tiny real run of the stages."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from navkit.learning.barn_training import (  # noqa: E402
    BARN_FEATURES,
    BarnTrainingConfig,
    barn_trials,
    barn_worlds,
    train_barn,
)
from navkit.learning.imitation import LabellingPlanner  # noqa: E402
from navkit.learning.policies import DRLPlanner, DRLVOPlanner  # noqa: E402
from navkit.planners.base import Command, Planner  # noqa: E402
from navkit.robot import JACKAL  # noqa: E402


def test_the_split_holds_out_every_tenth_training_world_and_never_the_test_split():
    from navkit.world.barn import barn_index, split_of

    train, held = barn_worlds(holdout=False), barn_worlds(holdout=True)
    assert len(train) == 270 and len(held) == 30
    assert not set(train) & set(held)
    assert all(split_of(barn_index(w)) == "train" for w in train + held)
    assert all(barn_index(w) % 10 == 0 for w in held)
    seeds = [t.seed for r in range(3) for t in barn_trials(train, r)]
    assert len(set(seeds)) == len(seeds)  # every run of every round its own seed


@pytest.mark.parametrize("front", [None, 1.5])  # a clear front (2 m/s scale), a wall (0.5)
def test_action_of_inverts_the_barn_speed_switch(weights_file, observation, front):
    planner = DRLVOPlanner(weights=str(weights_file()), barn=True)
    planner.reset(JACKAL, np.array([5.0, 0.0]), seed=0)
    segs = None if front is None else np.array([[front, -2.0, front, 2.0]])
    obs = observation(robot=JACKAL, segments=segs)
    cmd = planner.act(obs)
    a = planner.action_of(obs, cmd.v, cmd.w)
    np.testing.assert_allclose(a, cmd.debug.sample, atol=1e-6)
    scale = planner.speed_scale(obs)
    assert scale == (2.0 if front is None else 0.5)
    # a command beyond the policy's reach at this scale is clipped to its largest action
    assert planner.action_of(obs, scale + 1.0, 9.0).tolist() == [1.0, 1.0]


def test_the_student_view_hides_pedestrians_and_reads_the_whole_scan(weights_file,
                                                                      observation):
    planner = DRLVOPlanner(weights=str(weights_file()), barn=True)
    planner.reset(JACKAL, np.array([5.0, 0.0]), seed=0)
    crowd = observation(robot=JACKAL, pedestrians=np.array([[2.0, 0.5, -1.0, 0.0]]))
    f = planner.features_of(crowd)
    assert not f.peds.any()
    crowd_view = DRLVOPlanner(weights=str(weights_file()))
    crowd_view.reset(JACKAL, np.array([5.0, 0.0]), seed=0)
    assert crowd_view.features_of(crowd).peds.any()
    # a wall behind the robot: in the whole 270 deg scan, not in the front 180 deg
    behind = observation(robot=JACKAL, segments=np.array([[-1.0, -3.0, -1.0, 3.0]]))
    assert not np.array_equal(planner.features_of(behind).lidar,
                              planner.features_of(observation(robot=JACKAL)).lidar)
    assert np.array_equal(crowd_view.features_of(behind).lidar,
                          crowd_view.features_of(observation(robot=JACKAL)).lidar)


class _Constant(Planner):
    def act(self, obs):
        return Command(0.3, 0.5)


def test_a_labelling_planner_with_a_student_records_its_view_and_its_action(weights_file,
                                                                            observation):
    student = DRLVOPlanner(weights=str(weights_file()), barn=True)
    rec = LabellingPlanner(_Constant(), None, 1.0, seed=0, student=student)
    rec.reset(JACKAL, np.array([5.0, 0.0]), seed=0)
    obs = observation(robot=JACKAL, segments=np.array([[1.5, -2.0, 1.5, 2.0]]))
    cmd = rec.act(obs)
    assert (cmd.v, cmd.w) == (0.3, 0.5)  # the teacher drives
    arrays = rec.buffer.arrays()
    np.testing.assert_allclose(arrays["action"][0], [2 * 0.3 / 0.5 - 1, 0.25], atol=1e-6)
    np.testing.assert_array_equal(arrays["lidar"][0],
                                  student.features_of(obs).lidar.astype(np.float16))


def test_barn_true_reads_the_barn_trained_file_where_one_is_shipped(tmp_path, monkeypatch,
                                                                    weights_file):
    import shutil

    from navkit.learning import weight_files

    shipped = tmp_path / "weights"
    shipped.mkdir()
    net = weight_files.DEFAULT_NETWORK
    for kind in ("drlvo", "drl"):
        shutil.copyfile(weights_file(kind, net), shipped / f"{kind}-{net}.pt")
    shutil.copyfile(weights_file("drlvo", net, seed=1, name="b.pt"),
                    shipped / f"drlvo-barn-{net}.pt")
    monkeypatch.setattr(weight_files, "WEIGHTS_DIR", shipped)
    assert DRLVOPlanner(barn=True)._weights_path().name == f"drlvo-barn-{net}.pt"
    assert DRLVOPlanner(barn=True, barn_policy="crowd")._weights_path().name == \
        f"drlvo-{net}.pt"
    assert DRLVOPlanner()._weights_path().name == f"drlvo-{net}.pt"  # crowds: the crowd file
    assert DRLPlanner(barn=True)._weights_path().name == f"drl-{net}.pt"  # none shipped for drl
    assert weight_files.shipped_networks("drlvo") == [net]  # the BARN file is not a network


@pytest.mark.slow
def test_a_tiny_run_of_every_stage_keeps_its_best_and_resumes(tmp_path):
    from navkit.learning.weight_files import DEFAULT_NETWORK, default_weights, load_policy

    cfg = BarnTrainingConfig(fit_epochs=1, dagger_rounds=1, dagger_epochs=1, select_runs=1,
                             train_worlds=2, select_worlds=1, workers=1, threads=1)
    out = tmp_path / "barn"
    res = train_barn(out, default_weights("drlvo", DEFAULT_NETWORK), cfg)
    assert set(res["scores"]) == {"init", "fit", "round-1"}
    assert res["demos"]["samples"] > 0 and res["rounds"][0]["samples_total"] > \
        res["demos"]["samples"]
    best = res["best"]
    assert best["barn_score"] == max(s["barn_score"] for s in res["scores"].values())
    assert (out / "best.pt").is_file()
    _, feats, info = load_policy(out / "round-1" / "fit" / "epoch-1.pt", check_manifest=False)
    assert info["kind"] == "drlvo" and feats == BARN_FEATURES
    again = train_barn(out, default_weights("drlvo", DEFAULT_NETWORK), cfg)  # everything is stored
    assert again["best"] == best and again["rounds"] == res["rounds"]
