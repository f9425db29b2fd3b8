"""The planner benchmark returns its table (timings are reported, never asserted)."""

from __future__ import annotations

import numpy as np

from navkit.planners.bench import SyntheticLobby, bench_paired, bench_planners, lobby_sequence

KEYS = {"planner", "decision_ms_median", "decision_ms_p99", "decision_ms_mean",
        "cpu_ms_median", "cpu_ms_p99", "decisions", "fallbacks"}


def test_closed_loop_bench_rows() -> None:
    rows = bench_planners(["pure-pursuit", ("vo", {"heading_samples": 12})], repeats=2,
                          steps=6, warmup=2)
    assert [r["planner"] for r in rows] == ["pure-pursuit", "vo[heading_samples=12]"]
    for row in rows:
        assert set(row) == KEYS
        assert row["decisions"] == 2 * 6 - 2
        assert 0.0 < row["decision_ms_median"] <= row["decision_ms_p99"]


def test_replay_of_given_observations() -> None:
    obs = lobby_sequence(steps=4)
    rows = bench_planners(["sfm"], observations=obs, repeats=1, warmup=0)
    assert rows[0]["decisions"] == 4


def test_synthetic_lobby_has_35_tracked_pedestrians_and_moves_them() -> None:
    lobby = SyntheticLobby()
    first = lobby.observation()
    assert len(first.tracks) == 35 and first.scan.ranges.shape == (1080,)
    before = lobby.pedestrians.copy()
    lobby.step(0.3, 0.0)
    assert not np.allclose(before, lobby.pedestrians)
    assert lobby.robot.twist[0] > 0.0


def test_paired_bench_compares_against_the_first_planner() -> None:
    rows = bench_paired(["pure-pursuit", "pure-pursuit", ("vo", {"heading_samples": 12})],
                        repeats=2, steps=6, warmup=2)
    assert [r["planner"] for r in rows] == ["pure-pursuit", "pure-pursuit",
                                            "vo[heading_samples=12]"]
    base, same, other = rows
    assert set(base) == KEYS | {"cpu_ratio_median", "cpu_ratio_mean", "max_dv", "max_dw"}
    assert base["decisions"] == same["decisions"] == other["decisions"] == 2 * 6 - 2
    assert base["cpu_ratio_median"] == 1.0 and base["max_dv"] == base["max_dw"] == 0.0
    assert same["max_dv"] == same["max_dw"] == 0.0  # deterministic, same observations
    assert other["max_dv"] + other["max_dw"] > 0.0  # vo avoids; pure pursuit does not
    assert other["cpu_ratio_median"] > 0.0
