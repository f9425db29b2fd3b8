"""The BARN benchmark under the evaluation protocol: unknown-map mapping and replanning in the
loop, the challenge's protocol, score rows, and the command line."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from navkit.cli.main import app
from navkit.eval.barn_score import BarnRun, score_runs, world_optimal_time
from navkit.eval.barn_suite import barn_protocol, barn_rows, split_worlds
from navkit.eval.config import ProtocolConfig
from navkit.eval.protocol import run_trial
from navkit.eval.runner import evaluate, prepare
from navkit.eval.store import Store
from navkit.eval.task import TrialTask

runner = CliRunner()


def _world_file(tmp_path, scenario, name="room.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(scenario.model_dump(mode="json")))
    return str(path)


def _leg(world: str, planner: str = "pure-pursuit"):
    prep = prepare(planner, world, 0, "ground-truth", 1, 0, [], barn_protocol())
    res = run_trial(TrialTask(prep.config, prep.scenario_json, 0))
    assert res.error is None
    return res.legs[0]


def test_unknown_map_replans_around_an_obstacle_only_the_lidar_reveals(tmp_path, make_room):
    wall = [{"center": [5.0, 3.0], "size": [0.4, 3.0]}]  # across the straight line
    unknown = _world_file(tmp_path, make_room(boxes=wall), "unknown.yaml")
    known_scenario = make_room(boxes=wall, navigation={"map": "known"})
    known = _world_file(tmp_path, known_scenario, "known.yaml")
    leg_u, leg_k = _leg(unknown), _leg(known)
    # pure pursuit follows the global path blindly: it reaches the goal only because the
    # path bends around the wall once the scans have mapped it
    assert leg_u.outcome == "success" and leg_u.metrics["replans"] >= 1
    assert leg_k.outcome == "success" and leg_k.metrics["replans"] == 0
    # the timeout comes from the true map's path in both cases (the same 100 s here)
    assert leg_u.metrics["global_path_m"] == pytest.approx(leg_k.metrics["global_path_m"])
    # with the map known, the planned path was not the straight line through the wall
    assert leg_k.metrics["global_path_m"] > 8.0 + 0.2


def test_barn_protocol_rules_and_overrides():
    p = barn_protocol()
    assert (p.timeout_min_s, p.timeout_factor, p.on_collision) == (100.0, 0.0, "end")
    q = barn_protocol(ProtocolConfig(lookahead_m=1.0), {"timeout_min_s": 50.0})
    assert q.timeout_min_s == 50.0 and q.lookahead_m == 1.0


def test_splits():
    assert split_worlds("test") == [f"barn-{i}" for i in range(300, 350)]
    assert len(split_worlds("train")) == 300 and len(split_worlds("all")) == 350
    with pytest.raises(ValueError, match="unknown BARN split 'dev'"):
        split_worlds("dev")


def test_barn_rows_score_every_run(tmp_path):
    worlds = ["barn-300", "barn-301"]
    preps = [prepare("pure-pursuit", w, None, "ground-truth", None, 0, [], barn_protocol())
             for w in worlds]
    with Store(tmp_path / "runs") as st:
        from navkit.eval.executors import make_executor

        report = evaluate(st, preps, 2, make_executor(1, None))
        rows = barn_rows(st, report.run_ids)
        legs = {rid: st.legs(rid) for rid in report.run_ids}
    assert len(rows) == 1
    row = rows[0]
    assert row["planner"] == "pure-pursuit" and row["worlds"] == 2 and row["runs"] == 4
    runs = [BarnRun(st_w, bool(m["success"]), float(m["time_s"]), world_optimal_time(st_w))
            for rid, st_w in zip(report.run_ids, worlds, strict=True) for m in legs[rid]]
    expect = score_runs(runs).overall
    assert row["barn_score"] == pytest.approx(expect.mean, abs=1e-4)
    assert row["barn_score_low"] <= row["barn_score"] <= row["barn_score_high"]
    outcomes = [m["outcome"] for rid in report.run_ids for m in legs[rid]]
    assert row["success_rate"] == pytest.approx(outcomes.count("success") / 4)


def test_cli_rejects_an_unknown_split(tmp_path):
    res = runner.invoke(app, ["eval", "--world", "barn", "--split", "dev", "--planner", "dwa",
                              "--store", str(tmp_path / "runs")])
    assert res.exit_code != 0
    assert "--split dev: choose one of train, test, all" in res.output
    assert "Traceback" not in res.output


@pytest.mark.slow
def test_cli_runs_the_test_split_and_reports_the_score(tmp_path):
    store = str(tmp_path / "runs")
    res = runner.invoke(app, ["eval", "--world", "barn", "--split", "test", "--planner",
                              "pure-pursuit", "--trials", "1", "--workers", "2", "--store",
                              store, "--format", "json", "--no-progress"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert len(rows) == 1 and rows[0]["worlds"] == 50 and rows[0]["runs"] == 50
    assert 0.0 <= rows[0]["barn_score_low"] <= rows[0]["barn_score"] \
        <= rows[0]["barn_score_high"] <= 0.25
    rep = runner.invoke(app, ["report", "--store", store, "--format", "json"])
    assert rep.exit_code == 0, rep.output
    barn = json.loads(rep.stdout)["barn"]
    assert barn[0]["barn_score"] == rows[0]["barn_score"]
    md = runner.invoke(app, ["report", "--store", store])
    assert re.search(r"\| pure-pursuit \| 50\s+\| 50\s+\|", md.stdout), md.stdout
    assert np.isfinite(rows[0]["barn_score"])
