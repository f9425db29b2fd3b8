"""Scenario loading is bounded and numbers mean something (issue 15): every hostile or
careless file ends in one line naming the file, never a traceback, a hang or a memory blow-up."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from navkit.scenario_files import (
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_NODES,
    ScenarioError,
    load_scenario,
    parse_yaml,
)
from navkit.world.catalog import builtin_world_names, builtin_world_path, load_world

OPEN = builtin_world_path("open")


def _world(tmp_path: Path, text: str, name: str = "w.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _one_line(path: Path, match: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert len(exc.value.problems) == 1, exc.value.problems
    assert path.name in str(exc.value)
    assert match in exc.value.problems[0], exc.value.problems


def _with(tmp_path: Path, **changes) -> Path:
    data = yaml.safe_load(OPEN.read_text())
    for dotted, value in changes.items():
        node = data
        *head, last = dotted.split("__")
        for k in head:
            node = node.setdefault(k, {})
        node[last] = value
    return _world(tmp_path, yaml.safe_dump(data))


def test_alias_bomb_is_refused(tmp_path):
    """A 20,000-point list repeated 20,000 times (the issue's 300 kB file) is refused."""
    n = 20_000
    text = ("version: 1\nname: bomb\npts: &a [" + ",".join(["[1.0, 2.0]"] * 50) + "]\n"
            "rep: &b [" + ",".join(["*a"] * n) + "]\n")
    _one_line(_world(tmp_path, text), f"more than {MAX_NODES:,} YAML nodes")


def test_recursive_alias_is_refused(tmp_path):
    _one_line(_world(tmp_path, "version: 1\nx: &a [1, *a]\n"), "line 2: recursive alias")


def test_duplicate_keys_are_an_error(tmp_path):
    text = OPEN.read_text() + "\ngoal_tolerance: 0.5\n"
    _one_line(_world(tmp_path, text), "duplicate key 'goal_tolerance'")
    nested = "version: 1\nsim:\n  dt: 0.05\n  dt: 0.1\n"
    _one_line(_world(tmp_path, nested), "line 4: duplicate key 'dt'")


def test_merge_keys_still_work():
    data = parse_yaml("a: &a {x: 1, y: 2}\nb:\n  <<: *a\n  y: 3\n")
    assert data["b"] == {"x": 1, "y": 3}


def test_non_utf8_is_one_line(tmp_path):
    p = tmp_path / "latin1.yaml"
    p.write_bytes(b"version: 1\nname: caf\xe9\n")
    _one_line(p, "line 2: not UTF-8 text (byte 0xe9")


def test_deep_nesting_is_one_line(tmp_path):
    text = "version: 1\nx: " + "[" * 20_000 + "]" * 20_000 + "\n"
    _one_line(_world(tmp_path, text), f"nesting deeper than {MAX_DEPTH} levels")
    block = "version: 1\n" + "".join(f"{'  ' * i}k{i}:\n" for i in range(MAX_DEPTH + 2))
    _one_line(_world(tmp_path, block), "nesting deeper than")


def test_size_cap(tmp_path):
    p = tmp_path / "huge.yaml"
    with open(p, "wb") as f:
        f.write(b"version: 1\n# " + b"x" * (MAX_FILE_BYTES + 10) + b"\n")
    _one_line(p, "file is larger than 4 MiB")


@pytest.mark.parametrize(("changes", "match"), [
    ({"goal_tolerance": float("nan")}, "goal_tolerance: Input should be a finite number"),
    ({"goal_tolerance": float("inf")}, "goal_tolerance: Input should be a finite number"),
    ({"goal_tolerance": 1e300}, "goal_tolerance: Input should be less than or equal to 2"),
    ({"sim__dt": 1e-6}, "sim.dt: Input should be greater than or equal to 0.001"),
    ({"sim__seed": 2**63}, "sim.seed: Input should be less than or equal to 9223372036854775807"),
    ({"crowd__size": 10_000}, "crowd.size: Input should be less than or equal to 1000"),
    ({"robot__start": [0.0, float("nan"), 0.0]}, "robot.start.1: Input should be a finite"),
    ({"world__bounds": [0.0, 0.0, 1e7, 10.0]}, "at most 1000 m across"),
    ({"sensors__lidar__range_max": float("inf")}, "range_max: Input should be a finite"),
])
def test_out_of_range_values_are_refused(tmp_path, changes, match):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_with(tmp_path, **changes))
    assert any(match in p for p in exc.value.problems), exc.value.problems


def test_yaml_nan_spelling_is_refused(tmp_path):
    text = OPEN.read_text().replace("goal_tolerance: 0.3", "goal_tolerance: .nan")
    _one_line(_world(tmp_path, text), "goal_tolerance: Input should be a finite number")


def test_builtin_worlds_validate_and_keep_their_content():
    """Every built-in world loads, and its canonical JSON does not depend on the loader (the
    run ids of stored results are hashes of it)."""
    from navkit.scenario_files import parse_scenario

    for name in builtin_world_names():
        sc = load_world(name)
        plain = parse_scenario(yaml.safe_load(builtin_world_path(name).read_text()))
        assert sc.model_dump_json() == plain.model_dump_json()


def test_builtin_run_ids_are_unchanged():
    """Pinned ids of navkit 0.2's runs (world digests without the keys at their defaults,
    issue 17; 0.1's ids hashed every key): new optional keys, limits and bounds may come, the
    ids may not change."""
    from navkit.eval.runner import prepare

    pinned = {"lobby": "51d9c7e94b15", "hallway": "30749da1cb37", "open": "6f24b93cf01c",
              "barn-0": "5c6c5e5ad8df"}
    assert {w: prepare("dwa", w).config.run_id for w in pinned} == pinned


def test_cli_values_out_of_range(tmp_path):
    from typer.testing import CliRunner

    from navkit.cli.main import app

    base = ["eval", "-p", "pure-pursuit", "--goals", "1", "--trials", "1",
            "--store", str(tmp_path / "s")]
    cases = [(["--seed", str(2**63)], "--seed 9223372036854775808: seeds must lie in"),
             (["--peds", "10000"], "--peds 10000: crowd sizes must lie in 0..1000"),
             (["--goal-tolerance", "1e300"], "goal_tolerance: Input should be less than"),
             (["--protocol", "timeout_min_s=nan"], "timeout_min_s: Input should be a finite"),
             (["-P", "slowdown_distance=inf"], "Input should be a finite number")]
    for extra, match in cases:
        res = CliRunner().invoke(app, base + extra)
        assert res.exit_code == 2, (extra, res.output)
        assert match in res.output and "Traceback" not in res.output, (extra, res.output)
