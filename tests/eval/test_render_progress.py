"""``navkit render`` reports its progress on stderr as the other long commands do: the legs
replayed, then the frames drawn, each with done/total, rate and time left (issue 16)."""

from __future__ import annotations

import json
import re

import pytest
from evalhelpers import SMALL_WORLD
from typer.testing import CliRunner

from navkit.cli.main import app

runner = CliRunner()
LINE = re.compile(r"^progress: (\d+)/(\d+) (legs|frames) \(\d+%\), [\d.]+ \3/min, "
                  r"about (\d+ s|\d+ min \d\d s|\?) left$")


@pytest.fixture(scope="module")
def run_id(tmp_path_factory):
    store = tmp_path_factory.mktemp("render") / "runs"
    res = runner.invoke(app, ["eval", "--world", SMALL_WORLD, "--goals", "2", "--trials", "1",
                              "--peds", "2", "--perception", "ground-truth", "--planner",
                              "test-seek", "--store", str(store), "--format", "json"])
    assert res.exit_code == 0, res.output
    return store, json.loads(res.stdout)[0]["run_id"]


@pytest.mark.slow
def test_render_prints_progress_lines_without_a_terminal(run_id, tmp_path):
    store, rid = run_id
    argv = ["render", rid, "--leg", "1", "--every", "10", "--out", str(tmp_path / "leg.gif"),
            "--store", str(store)]
    # a line at every update (interval 0 s): CliRunner's stderr is not a terminal
    res = runner.invoke(app, argv, env={"NAVKIT_PROGRESS_S": "0"})
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("progress: ")]
    assert lines and all(LINE.match(ln) for ln in lines), lines
    seen = [LINE.match(ln).group(3, 1, 2) for ln in lines]
    assert [s for s in seen if s[0] == "legs"] == [("legs", "1", "2"), ("legs", "2", "2")]
    frames = [(int(d), int(n)) for stage, d, n in seen if stage == "frames"]
    drawn = int(re.search(r"\((\d+) frames;", res.stderr).group(1))
    assert frames == [(k, drawn) for k in range(1, drawn + 1)]
    assert seen.index(("legs", "2", "2")) < seen.index(("frames", "1", str(drawn)))
    quiet = runner.invoke(app, [*argv, "--no-progress"], env={"NAVKIT_PROGRESS_S": "0"})
    assert quiet.exit_code == 0 and "progress:" not in quiet.stderr
    assert "wrote " in quiet.stderr
