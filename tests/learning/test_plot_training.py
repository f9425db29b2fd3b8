"""``navkit plot training``: curves read from a run's logs."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from navkit.cli.main import app


def _fake_run(root):
    (root / "demos").mkdir(parents=True)
    (root / "demos" / "summary.json").write_text(json.dumps({"samples": 1000,
                                                             "teacher_success": 0.9}))
    (root / "cnn").mkdir()
    score = {"success": 0.5, "collision_pedestrian": 0.3, "collision_static": 0.1,
             "speed_mps": 0.4}
    (root / "cnn" / "log.jsonl").write_text(json.dumps({"event": "select", **score}) + "\n")
    (root / "dagger").mkdir()
    (root / "dagger" / "log.jsonl").write_text(json.dumps(
        {"event": "round", "samples_total": 1500, "learner_success_collecting": 0.6,
         "score": score | {"success": 0.6}}) + "\n")
    (root / "drlvo").mkdir()
    lines = [{"event": "iteration", "steps": 500 * k, "success": 0.6 + 0.01 * k,
              "collision": 0.3, "return_per_leg": 10.0 * k, "speed_mps": 0.4}
             for k in (1, 2, 3)]
    lines.append({"event": "select", "steps": 1500, **score | {"success": 0.7}})
    (root / "drlvo" / "log.jsonl").write_text("\n".join(map(json.dumps, lines)) + "\n")


def test_curves_put_the_stages_on_one_step_axis(tmp_path):
    from navkit.report.training import training_curves

    _fake_run(tmp_path)
    c = training_curves(tmp_path)
    assert c["teacher (rvo) legs"]["success"] == [(1000.0, 0.9)]
    assert c["dagger selection"]["success"] == [(1500.0, 0.6)]
    assert [x for x, _ in c["drlvo rollouts"]["return"]] == [2000.0, 2500.0, 3000.0]
    assert c["drlvo selection"]["success"] == [(3000.0, 0.7)]


def test_plot_training_cli(tmp_path):
    pytest.importorskip("matplotlib")
    _fake_run(tmp_path / "run")
    res = CliRunner().invoke(app, ["plot", "training", str(tmp_path / "run"), "--out",
                                   str(tmp_path / "curves.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    bad = CliRunner().invoke(app, ["plot", "training", str(tmp_path / "none"), "--out",
                                   str(tmp_path / "x.png")])
    assert bad.exit_code == 2 and "holds no training stage" in bad.output
