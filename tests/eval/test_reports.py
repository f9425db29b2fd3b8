"""Aggregation, paper-style tables, histogram binning, paired comparison, the paper data."""

from __future__ import annotations

import numpy as np
import pytest

from navkit.eval.aggregate import aggregate
from navkit.eval.compare import compare_legs
from navkit.eval.paper import TABLES, paper_configurations, paper_rows
from navkit.report.histograms import command_histograms, turn_edges, velocity_edges
from navkit.report.reproduce import comparison_table
from navkit.report.tables import column_labels, csv_table, latex_table, markdown_table


def _leg(outcome, time_s=10.0, length=5.0, clear=1.0, trial=0, leg=0, kind=None):
    return {"outcome": outcome, "trial": trial, "leg": leg, "time_s": time_s,
            "path_length_m": length, "avg_speed_mps": length / time_s,
            "min_ped_dist_m": clear, "collision_kind": kind, "decisions": 10.0,
            "decision_ms_mean": 2.0, "decision_ms_p99": 4.0}


def test_aggregate_rates_and_success_only_averages():
    legs = ([_leg("success", 10, 5)] * 6 + [_leg("success", 20, 6)] * 2
            + [_leg("collision", 3, 1, 0.0, kind="pedestrian")]
            + [_leg("timeout", 40, 2)] + [_leg("aborted")] * 5)
    a = aggregate(legs, decision_ms=np.array([1.0, 2.0, 3.0, np.nan]))
    assert a["legs"] == 10                              # aborted legs never count
    assert a["success_rate"] == 0.8 and a["collision_rate"] == 0.1
    assert a["collision_ped_rate"] == 0.1 and a["collision_static_rate"] == 0.0
    assert a["timeout_rate"] == 0.1 and a["error_rate"] == 0.0
    assert (a["success_ci_low"], a["success_ci_high"]) == (0.4902, 0.9433)
    assert a["avg_time_s"] == 12.5                      # successful legs only
    assert a["avg_length_m"] == 5.25
    assert a["avg_time_s_ci_low"] <= 12.5 <= a["avg_time_s_ci_high"]
    assert a["min_ped_dist_m"] == pytest.approx(0.9)    # all counted legs
    assert a["min_ped_dist_overall_m"] == 0.0
    assert a["decision_ms_mean"] == 2.0
    assert a["decision_ms_p99"] == pytest.approx(np.percentile([1, 2, 3], 99), abs=1e-4)
    empty = aggregate([])
    assert empty["legs"] == 0 and empty["success_rate"] is None


def test_histogram_binning_follows_the_paper():
    np.testing.assert_allclose(velocity_edges(0.5), [0, 0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_allclose(turn_edges(), [0, 0.25, 0.5, 0.75, 1.0])
    assert len(velocity_edges(2.0)) == 21
    v = np.array([0.0, 0.05, 0.1, 0.3, np.float32(0.3), 0.45, 0.5, 0.5, 0.7, -0.1])
    w = np.array([0.0, 0.4, -0.5, 1.0, 2.0, -2.0, 1.5, 0.49, 0.0, 0.0])
    h = command_histograms(v, w, v_max=0.5, w_max=2.0)
    # 0/0.05 | 0.1 | - | 0.3, 0.3 | 0.45, 0.5, 0.5, 0.7 (clipped); -0.1 clips to the first
    np.testing.assert_allclose(h["v_percent"], [30, 10, 0, 20, 40])
    # |w|/w_max: 0, .2, .25, .5, 1, 1, .75, .245, 0, 0
    np.testing.assert_allclose(h["w_percent"], [50, 10, 10, 30])
    assert h["v_percent"].sum() == pytest.approx(100.0)


ROWS = [
    {"run_id": "aaaaaa1", "planner": "dwa", "world": "lobby", "peds": 5, "perception": "mht",
     "success_rate": 0.9, "success_ci_low": 0.8, "success_ci_high": 0.95, "avg_time_s": 12.0,
     "avg_time_s_ci_low": 11.0, "avg_time_s_ci_high": 13.0, "avg_length_m": 5.1,
     "avg_speed_mps": 0.4},
    {"run_id": "bbbbbb2", "planner": "orca", "world": "lobby", "peds": 5, "perception": "mht",
     "success_rate": 0.7, "success_ci_low": 0.6, "success_ci_high": 0.8, "avg_time_s": 11.0,
     "avg_length_m": None, "avg_speed_mps": 0.45},
    {"run_id": "cccccc3", "planner": "dwa", "world": "lobby", "peds": 15, "perception": "mht",
     "success_rate": 0.8, "avg_time_s": 13.0, "avg_length_m": 5.2, "avg_speed_mps": 0.38},
]


def test_markdown_table_layout():
    md = markdown_table(ROWS)
    lines = md.splitlines()
    assert lines[0] == "| world | peds | metric | dwa | orca |"
    assert lines[2] == "| lobby | 5 | success rate | **0.90** [0.80, 0.95] | 0.70 [0.60, 0.80] |"
    assert lines[3] == "|  |  | average time [s] | 12.00 [11.00, 13.00] | **11.00** |"
    assert "| - |" in lines[4]                          # missing value
    assert lines[6].startswith("| lobby | 15 | success rate | 0.80 |")
    assert lines[6].endswith("|  |")                   # orca has no 15-pedestrian run


def test_latex_and_csv_tables():
    tex = latex_table(ROWS, caption="Lobby")
    assert "\\caption{Lobby}" in tex and "\\textbf{0.90}" in tex
    assert tex.count("\\midrule") == 2
    rows = csv_table(ROWS).splitlines()
    assert rows[0] == "world,peds,planner,perception,run_id,metric,value,ci_low,ci_high"
    assert "lobby,5,dwa,mht,aaaaaa1,success_rate,0.9,0.8,0.95" in rows


def test_paper_data_and_comparison_table():
    rows = paper_rows()
    assert len(rows) == 96
    dwa = next(r for r in rows if r["table"] == "densities" and r["peds"] == 35
               and r["method"] == "DWA")
    assert dwa["success_rate"] == 0.82 and dwa["avg_time_s"] == 14.18
    assert next(r for r in rows if r["method"] == "CNN")["success_rate"] is None
    assert len(paper_configurations()) == 14
    some = paper_configurations(["densities", "environments25"])
    assert len(some) == 10 and some[:6] == [("lobby", n) for n in (5, 15, 25, 35, 45, 55)]
    with pytest.raises(ValueError, match="unknown table 'table2'"):
        paper_configurations(["table2"])
    md = comparison_table([dict(ROWS[0])], "densities")
    assert "| dwa (navkit) | DWA (paper) |" in md.splitlines()[0]
    assert "| lobby | 5 | success rate | 0.90 [0.80, 0.95] | 0.93 |" in md
    assert set(TABLES) == {"densities", "environments25", "environments35"}


def test_compare_legs_pairs_by_trial_and_leg():
    a = [_leg("success", 10, trial=0, leg=k) for k in range(10)]
    b = [_leg("success" if k < 4 else "collision", 12, trial=0, leg=k) for k in range(10)]
    rows = {r["metric"]: r for r in compare_legs(a, b)}
    s = rows["success_rate"]
    assert (s["a"], s["b"], s["diff"], s["n"]) == (1.0, 0.4, -0.6, 10)
    assert s["p_value"] == pytest.approx(2 * 0.5 ** 6)
    t = rows["avg_time_s"]
    assert t["n"] == 4 and t["diff"] == pytest.approx(2.0)   # both-successful pairs only


def test_column_labels_tell_parameter_variants_apart():
    from navkit.eval.config import EvalConfig
    from navkit.eval.runner import planner_label

    base = {"world": "lobby", "world_digest": "x", "peds": 5}
    assert planner_label(EvalConfig(planner="dwa", **base)) == "dwa"
    from navkit.eval.task import resolve_planner

    params = resolve_planner("mpc").Params(solver="osqp").model_dump(mode="json")
    assert planner_label(EvalConfig(planner="mpc", planner_params=params, **base)) \
        == "mpc[solver=osqp]"
    rows = [dict(ROWS[0], label="mpc", run_id="a" * 12),
            dict(ROWS[0], label="mpc[solver=osqp]", run_id="b" * 12)]
    assert column_labels(rows) == ["mpc", "mpc[solver=osqp]"]


def test_compare_legs_splits_the_collisions_by_kind_and_strike():
    a = [_leg("success", trial=0, leg=k) for k in range(4)]
    b = [dict(_leg("collision", trial=0, leg=0, kind="pedestrian"), collision_struck=True),
         dict(_leg("collision", trial=0, leg=1, kind="pedestrian"), collision_struck=False),
         _leg("collision", trial=0, leg=2, kind="static"), _leg("success", trial=0, leg=3)]
    rows = {r["metric"]: r for r in compare_legs(a, b)}
    assert rows["collision_rate"]["b"] == 0.75
    assert rows["collision_ped_rate"]["b"] == 0.5 and rows["collision_static_rate"]["b"] == 0.25
    assert rows["collision_struck_rate"]["b"] == 0.25
    assert rows["collision_struck_rate"]["a"] == 0.0
