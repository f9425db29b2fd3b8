"""The command line: every command's output and its errors."""

from __future__ import annotations

import json

import yaml
from typer.testing import CliRunner

from navkit.cli.main import app
from navkit.world.catalog import builtin_world_names, builtin_world_path

runner = CliRunner()


def test_worlds_lists_every_builtin_world():
    res = runner.invoke(app, ["worlds", "--format", "json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["name"] for r in rows] == builtin_world_names()
    lobby = next(r for r in rows if r["name"] == "lobby")
    assert lobby["size_m"] == "31.5 x 24" and lobby["default_peds"] == 35
    assert lobby["goals"] == 25


def test_show_draws_a_png(tmp_path):
    out = tmp_path / "lobby.png"
    res = runner.invoke(app, ["show", "lobby", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_world_suggests_a_name(tmp_path):
    res = runner.invoke(app, ["show", "lobyy", "--out", str(tmp_path / "x.png")])
    assert res.exit_code == 2
    assert "lobyy: world not found. Did you mean 'lobby'?" in res.output
    assert "Traceback" not in res.output


def test_validate_reports_each_problem_and_fails(tmp_path):
    data = yaml.safe_load(builtin_world_path("lobby").read_text())
    data["crowd"]["groups"][0]["sped"] = 1
    data["robot"]["radius"] = 0
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["validate", str(bad), str(builtin_world_path("lobby"))])
    assert res.exit_code == 1
    assert f"error: {bad}: crowd.groups.0.sped: unknown key; did you mean 'speed'?" in res.output
    assert f"error: {bad}: robot.radius: Input should be greater than 0 (got 0)" in res.output
    assert "lobby.yaml: ok" in res.output


def test_schema_is_json():
    res = runner.invoke(app, ["schema"])
    assert res.exit_code == 0
    assert json.loads(res.stdout)["title"] == "Scenario"


def test_sim_writes_an_animation(tmp_path):
    out = tmp_path / "sim.gif"
    res = runner.invoke(app, ["sim", "--world", "lobby", "--peds", "5", "--steps", "20",
                              "--every", "5", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "lobby: 5 pedestrians, 20 steps" in res.output
    assert out.read_bytes()[:6] == b"GIF89a"


def test_sim_prints_progress_of_its_steps_and_frames_without_a_terminal(tmp_path, monkeypatch):
    monkeypatch.setenv("NAVKIT_PROGRESS_S", "0")
    out = tmp_path / "sim.gif"
    args = ["sim", "--world", "lobby", "--peds", "2", "--steps", "20", "--every", "5",
            "--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "progress: 20/20 steps (100%)" in res.stderr
    assert "progress: 5/5 frames (100%)" in res.stderr  # the first snapshot and every 5th step
    quiet = runner.invoke(app, args + ["--no-progress"])
    assert quiet.exit_code == 0 and "progress:" not in quiet.stderr


def test_sim_rejects_other_formats(tmp_path):
    res = runner.invoke(app, ["sim", "--steps", "2", "--peds", "1",
                              "--out", str(tmp_path / "a.txt")])
    assert res.exit_code == 2 and "expected a .gif or .mp4" in res.output


def test_bench_sim_json_is_one_object_per_row():
    res = runner.invoke(app, ["bench", "sim", "--peds", "5,10", "--steps", "20",
                              "--format", "json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["peds"] for r in rows] == [5, 10]
    assert all(r["steps_per_s"] > 0 and r["real_time_factor"] > 0 for r in rows)


def test_too_many_pedestrians_is_a_clear_error():
    res = runner.invoke(app, ["sim", "--world", "lobby", "--peds", "5000", "--steps", "1"])
    assert res.exit_code == 2
    assert "no free place to start a pedestrian" in res.output


def test_planners_lists_builtins_with_papers():
    res = runner.invoke(app, ["planners", "--format", "json"])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in json.loads(res.stdout)}
    assert {"dwa", "vo", "rvo", "orca", "mpc", "sfm", "pure-pursuit"} <= set(rows)
    assert "Fox" in rows["dwa"]["paper"]
    assert "sim_time" in rows["dwa"]["params"]


def test_bench_planners_json_and_bad_names():
    res = runner.invoke(app, ["bench", "planners", "-p", "dwa", "-p", "orca", "--steps", "6",
                              "--repeats", "1", "--peds", "5", "--format", "json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["planner"] for r in rows] == ["dwa", "orca"]
    assert all(r["decision_ms_median"] > 0 for r in rows)
    res = runner.invoke(app, ["bench", "planners", "-p", "dwaa"])
    assert res.exit_code == 2 and "Did you mean 'dwa'" in res.output


def test_bench_planners_paired_gives_ratios_to_the_first():
    res = runner.invoke(app, ["bench", "planners", "--paired", "-p", "dwa", "-p", "orca",
                              "--steps", "6", "--repeats", "1", "--peds", "5", "--format",
                              "json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["planner"] for r in rows] == ["dwa", "orca"]
    assert rows[0]["cpu_ratio_median"] == 1.0 and rows[1]["cpu_ratio_median"] > 0
