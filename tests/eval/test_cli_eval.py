"""The evaluation commands: eval, runs, report, compare, plot, render; formats and errors."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from evalhelpers import SMALL_WORLD
from typer.testing import CliRunner

from navkit.cli.main import app

runner = CliRunner()
REQUIRED = ["planner", "world", "peds", "perception", "trials", "legs", "success_rate",
            "success_ci_low", "success_ci_high", "collision_rate", "timeout_rate",
            "avg_time_s", "avg_length_m", "avg_speed_mps", "min_ped_dist_m",
            "decision_ms_mean", "decision_ms_p99"]


def _eval(store, *args, planner=("test-seek",), fmt="json"):
    argv = ["eval", "--world", SMALL_WORLD, "--goals", "2", "--trials", "1", "--peds", "2",
            "--perception", "ground-truth", "--store", str(store), "--format", fmt]
    for p in planner:
        argv += ["--planner", p]
    return runner.invoke(app, argv + list(args))


@pytest.fixture(scope="module")
def filled(tmp_path_factory):
    """A store with two planners at two crowd sizes."""
    store = tmp_path_factory.mktemp("cli") / "runs"
    res = _eval(store, "--peds", "0,2", planner=("test-seek", "pure-pursuit"))
    assert res.exit_code == 0, res.output
    return store, json.loads(res.stdout)


def test_eval_json_rows(filled):
    _, rows = filled
    assert [(r["planner"], r["peds"]) for r in rows] == [
        ("test-seek", 0), ("test-seek", 2), ("pure-pursuit", 0), ("pure-pursuit", 2)]
    for r in rows:
        assert set(REQUIRED) <= set(r)
        assert r["trials"] == 1 and r["legs"] == 2
        assert r["success_ci_low"] <= r["success_rate"] <= r["success_ci_high"]


def test_eval_again_is_resumed_not_recomputed(filled):
    store, rows = filled
    res = _eval(store, "--peds", "0,2", planner=("test-seek", "pure-pursuit"))
    assert res.exit_code == 0
    assert "0 trials computed, 4 already stored" in res.stderr
    again = json.loads(res.stdout)
    strip = [{k: v for k, v in r.items() if not k.startswith("decision_ms")} for r in rows]
    assert strip == [{k: v for k, v in r.items() if not k.startswith("decision_ms")}
                     for r in again]


def test_eval_table_csv_md_latex(filled):
    store, _ = filled
    table = _eval(store, "--peds", "0", fmt="table")
    assert table.exit_code == 0 and "success" in table.stdout and "test-seek" in table.stdout
    rows = list(csv.DictReader(io.StringIO(_eval(store, "--peds", "0", fmt="csv").stdout)))
    assert rows[0]["planner"] == "test-seek" and set(REQUIRED) <= set(rows[0])
    md = _eval(store, "--peds", "0", fmt="md").stdout
    assert md.startswith("| world | peds | metric | test-seek |")
    assert "| success rate |" in md
    tex = _eval(store, "--peds", "0", fmt="latex").stdout
    assert "\\begin{tabular}" in tex and "test-seek" in tex


def test_runs_lists_the_store(filled):
    store, rows = filled
    res = runner.invoke(app, ["runs", "--store", str(store), "--format", "json"])
    assert res.exit_code == 0, res.output
    listed = json.loads(res.stdout)
    assert {r["run"] for r in listed} == {r["run_id"] for r in rows}
    assert all(r["status"] == "complete" and r["trials"] == "1/1" for r in listed)


def test_report_formats(filled):
    store, rows = filled
    md = runner.invoke(app, ["report", "--store", str(store), "--format", "md"])
    assert md.exit_code == 0, md.output
    lines = md.stdout.splitlines()
    assert lines[0] == "| world | peds | metric | test-seek | pure-pursuit |"
    assert lines[2].startswith("| ") and "| trials / legs | 1 / " in lines[2]
    table = runner.invoke(app, ["report", "--store", str(store)])  # the default: aligned
    assert table.exit_code == 0
    head = table.stdout.splitlines()[0]
    assert head.startswith("| world ") and head.split() == ["|", "world", "|", "peds", "|",
                                                            "metric", "|", "test-seek", "|",
                                                            "pure-pursuit", "|"]
    assert sum("success rate" in ln for ln in lines) == 2         # two crowd sizes down
    assert "average speed [m/s]" in md.stdout
    tex = runner.invoke(app, ["report", "--store", str(store), "--format", "latex",
                              "-m", "success_rate", "-m", "min_ped_dist_m"])
    assert tex.exit_code == 0 and "\\toprule" in tex.stdout
    assert "min. pedestrian distance" in tex.stdout
    one = runner.invoke(app, ["report", rows[0]["run_id"], "--store", str(store),
                              "--format", "csv"])
    got = list(csv.DictReader(io.StringIO(one.stdout)))
    assert {g["planner"] for g in got} == {"test-seek"} and len(got) == 4
    bad = runner.invoke(app, ["report", "--store", str(store), "--format", "html"])
    assert bad.exit_code == 2 and "choose one of table, md, latex, csv, json" in bad.output


def test_compare_is_paired(filled):
    store, rows = filled
    a, b = rows[1]["run_id"], rows[3]["run_id"]             # same world, peds, seed
    res = runner.invoke(app, ["compare", a, b, "--store", str(store), "--format", "json"])
    assert res.exit_code == 0, res.output
    out = {r["metric"]: r for r in json.loads(res.stdout)}
    assert out["success_rate"]["test"] == "McNemar exact"
    assert out["success_rate"]["n"] == 2
    assert "warning" not in res.stderr
    unpaired = runner.invoke(app, ["compare", rows[0]["run_id"], b, "--store", str(store)])
    assert unpaired.exit_code == 0 and "not a paired design: peds differs" in unpaired.stderr


def test_plots(filled, tmp_path):
    store, rows = filled
    out = tmp_path / "h.png"
    res = runner.invoke(app, ["plot", "histograms", "--store", str(store), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tr = tmp_path / "t.png"
    res = runner.invoke(app, ["plot", "trajectories", rows[1]["run_id"], "--trial", "0",
                              "--out", str(tr), "--store", str(store)])
    assert res.exit_code == 0, res.output
    assert tr.read_bytes()[:4] == b"\x89PNG"
    res = runner.invoke(app, ["plot", "trajectories", rows[1]["run_id"], "--trial", "5",
                              "--out", str(tr), "--store", str(store)])
    assert res.exit_code == 2 and "no stored legs in trial 5" in res.output


@pytest.mark.slow
def test_render_a_leg(filled, tmp_path):
    store, rows = filled
    out = tmp_path / "leg.gif"
    res = runner.invoke(app, ["render", rows[1]["run_id"], "--leg", "0", "--every", "10",
                              "--out", str(out), "--store", str(store)])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:6] == b"GIF89a"
    assert "leg outcome:" in res.stderr and "warning" not in res.stderr
    bad = runner.invoke(app, ["render", rows[1]["run_id"], "--leg", "9", "--out", str(out),
                              "--store", str(store)])
    assert bad.exit_code == 2 and "--leg must lie in 0..1" in bad.output


@pytest.mark.parametrize(("args", "message"), [
    (["--planner", "pure-pursiut"], "Did you mean 'pure-pursuit'?"),
    (["--planner", "test-raise", "-P", "aftr=1"], "unknown parameter 'aftr'"),
    (["--planner", "test-seek", "--world", "lobyy"], "Did you mean 'lobby'?"),
    (["--planner", "test-seek", "--perception", "lidar"], "--perception lidar: choose one of"),
    (["--planner", "test-seek", "--peds", "5,x"], "expected comma-separated whole numbers"),
    (["--planner", "test-seek", "--format", "xml"], "--format xml: choose one of"),
    (["--planner", "test-seek", "--on-collision", "bounce"],
     "--on-collision bounce: choose one of end, continue"),
    (["--planner", "test-seek", "-P", "other/x=1"], "'other' is not one of the planners"),
    (["--planner", "pure-pursuit[max_speed=0.3"], "with the closing bracket last"),
    (["--planner", "pure-pursuit[max_speed]"], "'max_speed' is not key=value"),
    (["--planner", "pure-pursuit[max_speed=0.3]", "-P", "max_speed=0.2"], "given twice"),
    (["--planner", "pure-pursuit[max_sped=0.3]"], "unknown parameter 'max_sped'"),
])
def test_bad_input_is_a_clear_message(tmp_path, args, message):
    base = ["eval", "--goals", "1", "--trials", "1", "--store", str(tmp_path / "s")]
    res = runner.invoke(app, base + args)
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert "Traceback" not in res.output


def test_a_failing_planner_is_reported_per_leg(tmp_path):
    """Every leg errored: the results are printed and stored, but the exit status is 3 and
    stderr names the run and the error."""
    res = _eval(tmp_path / "s", planner=("test-raise",))
    assert res.exit_code == 3, res.output
    row = json.loads(res.stdout)[0]
    assert row["error_rate"] == 1.0 and row["success_rate"] == 0.0
    assert row["errors"] == row["legs"] == 2
    assert "every one of its 2 legs ended in error: planner raised RuntimeError" in res.stderr
    assert "add --fresh to the same command" in res.stderr
    table = _eval(tmp_path / "s", planner=("test-raise",), fmt="table")
    assert table.exit_code == 3 and " errors " in table.stdout.splitlines()[0] + " "
    assert "0 trials computed" in table.stderr and "add --fresh" in table.stderr
    report = runner.invoke(app, ["report", "--store", str(tmp_path / "s"), "--format", "md"])
    assert "| legs ended in error | 2 |" in report.stdout, report.stdout



def test_some_legs_errored_is_a_warning(capsys):
    import typer

    from navkit.cli.eval_cmds import _check_errors

    row = {"run_id": "abc", "planner": "p", "legs": 4, "errors": 1, "first_error": "boom"}
    _check_errors([row, {**row, "errors": 0}])
    err = capsys.readouterr().err
    assert "warning: run abc (p): 1 of 4 legs ended in error: boom" in err
    assert "--fresh" in err
    _check_errors([{**row, "errors": 0}])
    assert capsys.readouterr().err == ""
    with pytest.raises(typer.Exit) as exc:
        _check_errors([row, {**row, "run_id": "def", "errors": 4}])
    assert exc.value.exit_code == 3


def test_corrupt_store_is_a_clear_message(tmp_path):
    bad = tmp_path / "bad.sqlite"
    bad.write_text("garbage " * 100)
    for argv in (["runs", "--store", str(bad)],
                 ["eval", "--planner", "test-seek", "--store", str(bad)]):
        res = runner.invoke(app, argv)
        assert res.exit_code == 2
        assert "is not a navkit results store" in res.output
        assert "Traceback" not in res.output
    empty = runner.invoke(app, ["runs", "--store", str(tmp_path / "none")])
    assert empty.exit_code == 2 and "no results store" in empty.output


@pytest.mark.slow
def test_scheduler_needs_a_reachable_cluster(tmp_path):
    pytest.importorskip("distributed")
    res = _eval(tmp_path / "s", "--scheduler", "tcp://127.0.0.1:9")
    assert res.exit_code == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in res.output


def test_protocol_settings_and_fresh(tmp_path):
    store = tmp_path / "s"
    res = _eval(store, "--protocol", "personal_m=2.5", "--protocol", "collision_kinds=static")
    assert res.exit_code == 0, res.output
    rid = json.loads(res.stdout)[0]["run_id"]
    res = runner.invoke(app, ["runs", "--store", str(store), "--format", "json"])
    assert json.loads(res.stdout)[0]["run"] == rid
    from navkit.eval.store import Store

    with Store(store) as st:
        proto = st.config(rid).protocol
    assert proto.personal_m == 2.5 and proto.collision_kinds == ("static",)
    again = _eval(store, "--protocol", "personal_m=2.5", "--protocol", "collision_kinds=static",
                  "--fresh")
    assert again.exit_code == 0 and "1 trial computed, 0 already stored" in again.stderr
    bad = _eval(store, "--protocol", "persnal_m=1")
    assert bad.exit_code == 2 and "Did you mean 'personal_m'?" in bad.output


@pytest.mark.slow
def test_reproduce_writes_a_report_folder(tmp_path):
    out = tmp_path / "repro"
    res = runner.invoke(app, ["reproduce", "--quick", "-p", "pure-pursuit", "--perception",
                              "ground-truth", "--out", str(out), "--store",
                              str(tmp_path / "s"), "--workers", "2"])
    assert res.exit_code == 0, res.output
    readme = (out / "README.md").read_text()
    assert "## Table II: lobby world, crowd densities" in readme
    assert "| pure-pursuit (navkit) | DWA (paper) |" in readme
    assert "| lobby | 35 | success rate |" in readme
    assert (out / "fig6_histograms.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "trajectories_pure-pursuit.png").exists()
    runs = runner.invoke(app, ["runs", "--store", str(tmp_path / "s"), "--format", "json"])
    listed = json.loads(runs.stdout)
    assert len(listed) == 14 and {r["label"] for r in listed} == {"reproduce-quick"}


def test_bench_eval_reports_times_against_the_bare_simulation():
    res = runner.invoke(app, ["bench", "eval", "--planner", "test-seek", "--world", SMALL_WORLD,
                              "--peds", "1", "--goals", "1", "--trials", "1", "--workers", "1",
                              "--perception", "ground-truth", "--format", "json"])
    assert res.exit_code == 0, res.output
    (row,) = json.loads(res.stdout)
    assert row["legs"] == 1 and row["steps"] > 0
    assert row["cpu_ms_per_step"] > 0 and row["vs_sim_only"] > 0


def test_a_world_file_is_named_by_its_scenario_and_identified_by_its_content(tmp_path):
    """Issue 17.6: the same file in two places is one run; a copy that takes a built-in
    world's name does not read as that world."""
    import shutil

    from navkit.eval.runner import prepare

    a, b = tmp_path / "a" / "room.yaml", tmp_path / "b" / "other-name.yaml"
    for p in (a, b):
        p.parent.mkdir()
        shutil.copy(SMALL_WORLD, p)
    pa, pb = (prepare("test-seek", str(p), 2, "ground-truth", 1) for p in (a, b))
    assert pa.config.world == pb.config.world == "small-room"
    assert pa.config.run_id == pb.config.run_id
    lobby = tmp_path / "lobby.yaml"
    lobby.write_text(Path(SMALL_WORLD).read_text().replace("name: small-room", "name: lobby"))
    pl = prepare("test-seek", str(lobby), 2, "ground-truth", 1)
    assert pl.config.world.startswith("lobby@") and len(pl.config.world) == len("lobby@") + 8
    assert prepare("test-seek", "lobby", 2, "ground-truth", 1).config.world == "lobby"


def test_one_planner_twice_with_parameters_of_its_own(tmp_path):
    """``-p NAME[key=value]``: two configurations of one planner in one command, each its own
    run and row, labelled with the parameters that differ from the defaults."""
    res = _eval(tmp_path / "s", planner=("pure-pursuit", "pure-pursuit[max_speed=0.3]"))
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert [r["label"] for r in rows] == ["pure-pursuit", "pure-pursuit[max_speed=0.3]"]
    assert rows[0]["run_id"] != rows[1]["run_id"]
    assert rows[1]["avg_speed_mps"] <= 0.3 < rows[0]["avg_speed_mps"]
