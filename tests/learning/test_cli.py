"""``navkit train`` and ``navkit bench learned`` on the command line."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from navkit.cli.main import app


def test_train_help_lists_the_stages():
    res = CliRunner().invoke(app, ["train", "--help"])
    assert res.exit_code == 0
    for stage in ("demos", "cnn", "drlvo", "drl", "all", "ship"):
        assert stage in res.output


def test_train_defaults_are_the_pipelines():
    """The CLI restates two defaults so that its help imports no torch; they must agree."""
    from navkit.cli import learn_cmds
    from navkit.learning.imitation import TRAIN_NETWORK
    from navkit.learning.pipeline import DEFAULT_OUT, ImitationConfig

    assert learn_cmds.DEFAULT_OUT == DEFAULT_OUT
    assert learn_cmds.TRAIN_NETWORK == TRAIN_NETWORK == ImitationConfig().network


def test_train_all_sizes_default_to_the_pipelines(tmp_path, monkeypatch):
    """Sizes left out on the command line are the pipeline's own defaults, and the given
    ones reach the configuration (``--dagger-trials`` included)."""
    pytest.importorskip("torch")
    from navkit.learning import pipeline

    seen = []
    monkeypatch.setattr(pipeline, "run_all",
                        lambda out, cfg, *a, **k: seen.append(cfg) or {"stages": {}})
    defaults = pipeline.ImitationConfig()
    for extra in ([], ["--demo-trials", "3", "--dagger-rounds", "2", "--dagger-trials", "5"]):
        res = CliRunner().invoke(app, ["train", "all", "--out", str(tmp_path), "--no-ship",
                                       *extra])
        assert res.exit_code == 0, res.output
    given, plain = seen[1].imitation, seen[0].imitation
    assert (plain.demo_trials, plain.dagger_rounds, plain.dagger_trials) == (
        defaults.demo_trials, defaults.dagger_rounds, defaults.dagger_trials)
    assert (given.demo_trials, given.dagger_rounds, given.dagger_trials) == (3, 2, 5)


def test_dagger_keep_reaches_the_configuration_or_is_refused(tmp_path, monkeypatch):
    """``--dagger-keep`` picks which DAgger policy is handed on; a value that is neither
    ``last`` nor ``best`` is refused with one line before any stage runs."""
    pytest.importorskip("torch")
    from navkit.learning import pipeline

    seen = []
    monkeypatch.setattr(pipeline, "run_all",
                        lambda out, cfg, *a, **k: seen.append(cfg) or {"stages": {}})
    assert pipeline.ImitationConfig().dagger_keep == "last"
    res = CliRunner().invoke(app, ["train", "all", "--out", str(tmp_path), "--no-ship",
                                   "--dagger-keep", "best"])
    assert res.exit_code == 0, res.output
    assert seen[0].imitation.dagger_keep == "best"
    res = CliRunner().invoke(app, ["train", "all", "--out", str(tmp_path), "--no-ship",
                                   "--dagger-keep", "newest"])
    assert res.exit_code != 0 and "Traceback" not in res.output
    assert "'last' or 'best'" in res.output and "'newest'" in res.output
    assert len(seen) == 1 and not (tmp_path / "demos").exists()


def test_ppo_keep_reaches_the_configuration_or_is_refused(tmp_path, monkeypatch):
    """``--ppo-keep`` on ``train all`` (``--keep`` on ``train drlvo``) picks which PPO policy
    the stages hand on; another value is refused with one line before any stage runs."""
    pytest.importorskip("torch")
    from navkit.learning import pipeline

    seen = []
    monkeypatch.setattr(pipeline, "run_all",
                        lambda out, cfg, *a, **k: seen.append(cfg) or {"stages": {}})
    res = CliRunner().invoke(app, ["train", "all", "--out", str(tmp_path), "--no-ship",
                                   "--ppo-keep", "last"])
    assert res.exit_code == 0, res.output
    assert seen[0].ppo["keep"] == "last"
    assert pipeline.ppo_config("drlvo", seen[0]).keep == "last"
    assert pipeline.ppo_config("a1-rd", seen[0]).keep == "best"  # A1 keeps its best anyway
    for argv in (["all", "--no-ship", "--ppo-keep", "newest"], ["drlvo", "--keep", "newest"]):
        res = CliRunner().invoke(app, ["train", argv[0], "--out", str(tmp_path), *argv[1:]])
        assert res.exit_code != 0 and "Traceback" not in res.output
        assert "'last' or 'best'" in res.output and "'newest'" in res.output
    assert len(seen) == 1 and not (tmp_path / "demos").exists()
    assert not (tmp_path / "drlvo").exists()


def test_bench_learned_is_under_bench():
    res = CliRunner().invoke(app, ["bench", "--help"])
    assert res.exit_code == 0 and "learned" in res.output


@pytest.mark.slow
def test_bench_learned_json():
    pytest.importorskip("torch")
    res = CliRunner().invoke(app, ["bench", "learned", "--format", "json", "--repeats", "3",
                                   "--env-steps", "100", "--workers", "1"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)
    what = [r["what"] for r in rows]
    assert {"compact inference (float32)", "paper inference (float32)",
            "paper inference (bfloat16)"} <= set(what)
    assert any("env steps" in w for w in what)


@pytest.mark.slow
def test_train_demos_cli(tmp_path):
    res = CliRunner().invoke(app, ["train", "demos", "--out", str(tmp_path), "--trials", "1",
                                   "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "demos: 1 trials" in res.output
    assert (tmp_path / "demos" / "collect.json").exists()
    assert (tmp_path / "demos" / "summary.json").exists()


def test_train_ship_kind_ships_only_the_named_stages(tmp_path, monkeypatch):
    """``--kind`` (repeatable) names the stages whose files ship; a name that is not a
    shipping stage is refused with one line, before anything is copied."""
    pytest.importorskip("torch")
    from navkit.learning import pipeline

    seen = []
    monkeypatch.setattr(pipeline, "ship", lambda out, kinds, dest=None: seen.append(kinds) or [])
    res = CliRunner().invoke(app, ["train", "ship", "--out", str(tmp_path), "--kind", "drlvo",
                                   "--kind", "cnn"])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(app, ["train", "ship", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert seen == [("drlvo", "cnn"), pipeline.SHIPPED_KINDS]
    res = CliRunner().invoke(app, ["train", "ship", "--out", str(tmp_path), "--kind", "dwa"])
    assert res.exit_code != 0 and "Traceback" not in res.output
    assert "--kind dwa" in res.output and len(seen) == 2
