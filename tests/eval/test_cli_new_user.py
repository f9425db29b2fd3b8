"""What a new user trips over (issue 16): comparisons by planner name, planners from files,
sample sizes in tables, progress without a terminal, names and their near misses."""

from __future__ import annotations

import io
import json
import textwrap

import pytest
from evalhelpers import SMALL_WORLD
from typer.testing import CliRunner

from navkit.cli.common import ProgressLine
from navkit.cli.main import app

runner = CliRunner()


def _eval(store, *args, planner=("pure-pursuit",), trials=1):
    argv = ["eval", "--world", SMALL_WORLD, "--goals", "2", "--trials", str(trials), "--peds",
            "2", "--perception", "ground-truth", "--store", str(store), "--format", "json"]
    for p in planner:
        argv += ["--planner", p]
    return runner.invoke(app, argv + list(args))


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """pure-pursuit (2 trials) and test-seek (1 trial) on the small world."""
    path = tmp_path_factory.mktemp("newuser") / "runs.sqlite"
    res = _eval(path, planner=("pure-pursuit",), trials=2)
    assert res.exit_code == 0, res.output
    res = _eval(path, planner=("test-seek",))
    assert res.exit_code == 0, res.output
    return path


def test_compare_by_planner_name_with_the_decision_time_of_report(store):
    res = runner.invoke(app, ["compare", "PURE-PURSUIT", "test-seek", "--store", str(store),
                              "--peds", "2", "--format", "json"])
    assert res.exit_code == 0, res.output
    rows = {r["metric"]: r for r in json.loads(res.stdout)}
    report = runner.invoke(app, ["report", "--store", str(store), "--format", "json",
                                 "--trials", "1"])
    summary = {r["planner"]: r for r in json.loads(report.stdout)}
    dec = rows["decision_ms_mean"]
    assert dec["n"] == 2  # the legs of trial 0, paired
    # the pooled mean over every decision, as eval and report give it
    assert dec["a"] == pytest.approx(summary["pure-pursuit"]["decision_ms_mean"], rel=1e-3)
    assert dec["b"] == pytest.approx(summary["test-seek"]["decision_ms_mean"], rel=1e-3)
    unknown = runner.invoke(app, ["compare", "dwa", "test-seek", "--store", str(store)])
    assert unknown.exit_code == 2
    assert "no stored run matches 'dwa': not a run id, label or planner" in unknown.output


def test_compare_names_an_ambiguous_planner(store, tmp_path):
    other = _eval(store, "--seed", "1", planner=("test-seek",))
    assert other.exit_code == 0
    res = runner.invoke(app, ["compare", "pure-pursuit", "test-seek", "--store", str(store)])
    # seed 0 of test-seek is the one paired with pure-pursuit: no ambiguity
    assert res.exit_code == 0, res.output
    both = runner.invoke(app, ["compare", "test-seek", "test-seek", "--store", str(store)])
    assert both.exit_code == 2 and "'test-seek' matches 2 runs" in both.output
    assert "--world, --peds or --perception" in both.output


def test_eval_reports_the_trials_it_was_asked_for(store):
    one = json.loads(_eval(store, planner=("pure-pursuit",), trials=1).stdout)[0]
    assert (one["trials"], one["legs"]) == (1, 2)
    every = json.loads(_eval(store, "--all-trials", planner=("pure-pursuit",)).stdout)[0]
    assert (every["trials"], every["legs"]) == (2, 4)
    md = runner.invoke(app, ["report", "--store", str(store), "--format", "md"]).stdout
    assert "| trials / legs | 2 / 4 | 1 / 2 |" in md.replace("  ", " ")


PLANNER_FILE = textwrap.dedent('''
    import numpy as np
    from navkit.planners import Command, Planner


    class Straight(Planner, name="straight-from-file"):
        """Drives at the sub-goal."""

        def act(self, obs):
            g = obs.subgoal
            return Command(0.3, float(np.clip(2.0 * np.arctan2(g[1], g[0]), -1.0, 1.0)))
''')


def test_a_planner_from_a_file_or_a_module_here(tmp_path, monkeypatch):
    (tmp_path / "my_file_planner.py").write_text(PLANNER_FILE, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    res = _eval(tmp_path / "s", planner=("./my_file_planner.py:Straight",))
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)[0]
    assert row["planner"] == "straight-from-file" and row["legs"] == 2  # the registered name
    again = _eval(tmp_path / "s", planner=("my_file_planner:Straight",))
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout)[0]["run_id"] == row["run_id"]
    missing = _eval(tmp_path / "s", planner=("./nope.py:Straight",))
    assert missing.exit_code == 2 and "no file './nope.py'" in missing.output


def test_names_are_case_insensitive_with_did_you_mean(store):
    lower = json.loads(_eval(store, planner=("pure-pursuit",)).stdout)[0]
    upper = _eval(store, "--perception", "Ground-Truth", planner=("Pure-Pursuit",))
    assert upper.exit_code == 0, upper.output
    assert json.loads(upper.stdout)[0]["run_id"] == lower["run_id"]  # the same stored run
    bad = _eval(store, "--perception", "mhtt")
    assert bad.exit_code == 2
    assert "--perception mhtt: choose one of mht, gnn, ground-truth. Did you mean 'mht'?" \
        in bad.output
    fmt = runner.invoke(app, ["runs", "--store", str(store), "--format", "jsn"])
    assert fmt.exit_code == 2 and "Did you mean 'json'?" in fmt.output
    layout = runner.invoke(app, ["plot", "histograms", "--out", "x.png", "--layout", "panel",
                                 "--store", str(store)])
    assert layout.exit_code == 2 and "Did you mean 'panels'?" in layout.output


def test_track_names_and_units():
    res = runner.invoke(app, ["track", "--tracker", "MHT", "--steps", "30", "--peds", "3"])
    assert res.exit_code == 0, res.output
    head = res.stdout.splitlines()[0].split()
    assert {"motp_m", "ospa_m", "velocity_rmse_mps", "frame_ms_median"} <= set(head)
    bad = runner.invoke(app, ["track", "--tracker", "mhtt"])
    assert bad.exit_code == 2 and "Did you mean 'mht'" in bad.output
    det = runner.invoke(app, ["track", "--detector", "camra"])
    assert det.exit_code == 2 and "Did you mean 'camera'?" in det.output


def test_usage_errors_are_error_lines_with_status_2(tmp_path):
    res = runner.invoke(app, ["plot", "histograms"], prog_name="navkit")
    assert res.exit_code == 2
    assert "error: Missing option '--out'." in res.output and "Error" not in res.output
    assert "Try 'navkit plot histograms --help' for help." in res.output
    gone = runner.invoke(app, ["validate", str(tmp_path / "none.yaml")])
    assert gone.exit_code == 2 and "no such file" in gone.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nrobot: {radius: 0}\n", encoding="utf-8")
    invalid = runner.invoke(app, ["validate", str(bad)])
    assert invalid.exit_code == 1 and invalid.output.startswith("error: ")


def test_progress_lines_at_a_steady_interval():
    now = [0.0]
    out = io.StringIO()
    p = ProgressLine(100, "legs", interval_s=10.0, stream=out, clock=lambda: now[0])
    for _ in range(4):  # 4 legs in 8 s: no line yet
        now[0] += 2.0
        p.update(1)
    assert out.getvalue() == ""
    now[0] += 2.0
    p.update(1)  # 5 legs in 10 s
    assert out.getvalue() == "progress: 5/100 legs (5%), 30.0 legs/min, about 3 min 10 s left\n"
    now[0] += 1.0
    p.update(95)
    assert out.getvalue().splitlines()[-1].startswith("progress: 100/100 legs (100%)")
    quiet = io.StringIO()
    q = ProgressLine(3, "legs", interval_s=10.0, stream=quiet, clock=lambda: 0.0)
    q.update(3)
    assert quiet.getvalue() == ""  # a job shorter than one interval prints nothing


@pytest.fixture(scope="module")
def two_seed_sets(tmp_path_factory):
    """pure-pursuit and test-seek, each on seed sets 0 and 5 (1 trial of 2 legs each)."""
    path = tmp_path_factory.mktemp("pooled") / "runs.sqlite"
    ids = {}
    for seed in (0, 5):
        res = _eval(path, "--seed", str(seed), planner=("pure-pursuit", "test-seek"))
        assert res.exit_code == 0, res.output
        for row in json.loads(res.stdout):
            ids[(row["planner"], seed)] = row["run_id"]
    return path, ids


def test_compare_pools_seed_sets_by_lists_or_pool(two_seed_sets):
    store, ids = two_seed_sets
    a = f"{ids['pure-pursuit', 0]},{ids['pure-pursuit', 5]}"
    b = f"{ids['test-seek', 0]},{ids['test-seek', 5]}"
    listed = runner.invoke(app, ["compare", a, b, "--store", str(store), "--format", "json"])
    assert listed.exit_code == 0, listed.output
    rows = {r["metric"]: r for r in json.loads(listed.stdout)}
    assert rows["success_rate"]["n"] == 4  # the same (trial, leg) of the two sets kept apart
    pooled = runner.invoke(app, ["compare", "pure-pursuit", "test-seek", "--pool", "--store",
                                 str(store), "--format", "json"])
    assert pooled.exit_code == 0, pooled.output
    assert json.loads(pooled.stdout) == json.loads(listed.stdout)
    # the pooled rates are the means over both sets' legs
    per_set = []
    for seed in (0, 5):
        one = runner.invoke(app, ["compare", ids["pure-pursuit", seed], ids["test-seek", seed],
                                  "--store", str(store), "--format", "json"])
        per_set.append({r["metric"]: r for r in json.loads(one.stdout)}["time_personal_s"])
    assert rows["time_personal_s"]["b"] == pytest.approx(
        sum(r["b"] * r["n"] for r in per_set) / sum(r["n"] for r in per_set), abs=1e-3)
    table = runner.invoke(app, ["compare", "pure-pursuit", "test-seek", "--pool", "--store",
                                str(store)])
    assert "seeds 0, 5" in table.stderr


@pytest.mark.parametrize("args, message", [
    (["pure-pursuit", "test-seek"], "pool every seed set both sides were run on with --pool"),
    (["{pp0},{pp5}", "{ts0}"], "give as many runs of A as of B, one pair per seed set"),
    (["{pp0},{pp0}", "{ts0},{ts0}"], "run the same crowds"),
    (["{pp0},{pp5}", "{ts0},{ts0}"], "run the same crowds"),
    (["pure-pursuit,test-seek", "test-seek", "--pool"], "--pool takes one planner name"),
    (["pure-pursuit", "nosuch", "--pool"], "no stored run matches 'nosuch'"),
    (["pure-pursuit", "test-seek", "--pool", "--peds", "3"], "no stored run matches"),
])
def test_pooled_compare_refuses_what_would_mislead(two_seed_sets, args, message):
    store, ids = two_seed_sets
    names = {"pp0": ids["pure-pursuit", 0], "pp5": ids["pure-pursuit", 5],
             "ts0": ids["test-seek", 0]}
    res = runner.invoke(app, ["compare", *(a.format(**names) for a in args), "--store",
                              str(store)])
    assert res.exit_code == 2, res.output
    assert message in res.output and "Traceback" not in res.output


def test_a_bare_name_prefers_its_defaults_but_finds_other_parameters(tmp_path):
    store = tmp_path / "runs.sqlite"
    for peds in ("2", "3"):
        assert _eval(store, "--peds", peds, planner=("test-seek",)).exit_code == 0
    ids = {}
    for peds, planner in (("2", "pure-pursuit"), ("2", "pure-pursuit[max_speed=0.3]"),
                          ("3", "pure-pursuit[max_speed=0.3]")):
        res = _eval(store, "--peds", peds, planner=(planner,))
        assert res.exit_code == 0, res.output
        ids[peds, planner] = json.loads(res.stdout)[0]["run_id"]
    # at 2 pedestrians the defaults' run is taken over the one with other parameters; at 3
    # only the run with other parameters exists, and the bare name still finds it
    for peds, planner in (("2", "pure-pursuit"), ("3", "pure-pursuit[max_speed=0.3]")):
        res = runner.invoke(app, ["compare", "pure-pursuit", "test-seek", "--peds", peds,
                                  "--store", str(store)])
        assert res.exit_code == 0, res.output
        assert f"A = {ids[peds, planner]} " in res.stderr, res.stderr
