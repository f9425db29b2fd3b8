"""The user-style planners of docs/experiments-s25 run real episodes and are what they say:
rvo over every bearing is rvo, an ensemble of one weight file is that file, and the standing
robot reaches no goal."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from evalhelpers import SMALL_WORLD
from typer.testing import CliRunner

from navkit.cli.main import app
from navkit.learning.weight_files import default_weights

runner = CliRunner()
EXPERIMENTS = Path(__file__).resolve().parents[2] / "docs" / "experiments-s25"


def _legs(store, planner):
    res = runner.invoke(app, ["eval", "--world", SMALL_WORLD, "--goals", "2", "--trials", "1",
                              "--peds", "4", "--perception", "ground-truth", "--store",
                              str(store), "--format", "json", "-p", planner])
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)[0]
    assert row["errors"] == 0, row
    return row


def _same_legs(a, b):
    keys = ("success_rate", "avg_time_s", "avg_length_m", "min_ped_dist_m")
    return all(a.get(k) == b.get(k) for k in keys)


@pytest.mark.slow
def test_the_sector_rvo_over_every_bearing_is_rvo(tmp_path):
    script = EXPERIMENTS / "sector_rvo.py"
    every = _legs(tmp_path / "s", f"{script}:SectorRVO[sector_deg=180]")
    plain = _legs(tmp_path / "s", "rvo")
    assert _same_legs(every, plain), (every, plain)
    ahead = _legs(tmp_path / "s", f"{script}:SectorRVO[sector_deg=10,sector_range=0.5]")
    assert ahead["legs"] == plain["legs"]


@pytest.mark.slow
def test_an_ensemble_of_one_file_drives_as_that_file(tmp_path):
    weights = default_weights("drlvo", "cpu-set")
    one = _legs(tmp_path / "s", f"{EXPERIMENTS / 'ensemble.py'}:Ensemble[files={weights}]")
    plain = _legs(tmp_path / "s", "drlvo")
    assert _same_legs(one, plain), (one, plain)


def test_the_standing_robot_never_moves(tmp_path):
    row = _legs(tmp_path / "s", f"{EXPERIMENTS / 'stand.py'}:Stand")
    assert row["success_rate"] == 0.0
    assert row["timeout_rate"] + row["collision_rate"] == 1.0
