"""The planner documentation: its example runs, and it covers every planner and parameter."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

from navkit.planners import available_planners

DOCS = Path(__file__).resolve().parents[2] / "docs"
BUILT_IN_NAMES = ["pure-pursuit", "dwa", "vo", "rvo", "orca", "mpc", "sfm", "rpp", "mppi", "teb"]


def test_my_planner_example_runs(capsys) -> None:
    runpy.run_path(str(DOCS / "examples" / "my_planner.py"), run_name="__main__")
    assert "passes check_planner" in capsys.readouterr().out


@pytest.mark.parametrize("name", BUILT_IN_NAMES)
def test_planners_md_documents_every_parameter(name: str) -> None:
    text = (DOCS / "planners.md").read_text()
    section = re.search(rf"^## `{re.escape(name)}`.*?(?=^## |\Z)", text, re.M | re.S)
    assert section, f"docs/planners.md has no section for {name}"
    info = next(p for p in available_planners() if p["name"] == name)
    for key in info["params"]["properties"]:
        assert f"`{key}`" in section.group(0), f"{name}: parameter {key} is not documented"
