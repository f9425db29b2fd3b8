"""Helpers shared by the evaluation tests (on sys.path through conftest.py)."""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
SMALL_WORLD = str(HERE / "small_world.yaml")


def prepared(planner: str = "test-seek", peds: int = 2, goals: int = 3, perception="mht",
             params=(), seed: int = 0, **protocol):
    """A prepared configuration on the small world."""
    from navkit.eval.config import ProtocolConfig
    from navkit.eval.runner import prepare

    return prepare(planner, SMALL_WORLD, peds, perception, goals, seed, list(params),
                   ProtocolConfig(**protocol))


def trial_task(planner: str = "test-seek", trial: int = 0, **kw):
    from navkit.eval.task import TrialTask

    p = prepared(planner, **kw)
    return TrialTask(p.config, p.scenario_json, trial)
