"""The documentation site (mkdocs.yml): every page of docs/ is in its navigation, and the API
reference (tools/mkdocs_reference.py) has a page for every public module of the package. The
strict build itself runs in CI (.ci/run) after the tests (issue 16)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _pages(nav: Any) -> list[str]:
    """The page files a navigation lists, in order (sections are lists and mappings)."""
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, dict):
        return [p for v in nav.values() for p in _pages(v)]
    return [p for item in nav for p in _pages(item)]


def _reference_hook() -> Any:
    spec = importlib.util.spec_from_file_location("mkdocs_reference",
                                                  ROOT / "tools" / "mkdocs_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_navigation_lists_every_page_of_docs():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    assert config["docs_dir"] == "docs"
    listed = _pages(config["nav"])
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    missing = sorted(pages - set(listed))
    assert not missing, f"add {missing} to the nav of mkdocs.yml"
    assert not set(listed) - pages, "mkdocs.yml's nav names pages that docs/ does not have"
    assert len(listed) == len(set(listed))
    hook = _reference_hook()
    assert not (DOCS / hook.PREFIX).exists(), "docs/reference/ is the generated API reference"


def test_the_reference_has_a_page_for_every_public_module():
    hook = _reference_hook()
    modules = hook.reference_modules()
    names = [name for name, _ in modules]
    assert len(names) == len(set(names))
    expected = set()
    for package, folder in hook.SOURCES.items():
        for f in (ROOT / folder).rglob("*.py"):
            parts = f.relative_to(ROOT / folder).with_suffix("").parts
            parts = parts[:-1] if parts[-1] == "__init__" else parts
            if not any(p.startswith("_") for p in parts):
                expected.add(".".join((package, *parts)))
    assert set(names) == expected
    assert {"navkit", "navkit.cli", "navkit.cli.common", "navkit.eval.store"} <= set(names)
    nav = _pages(hook.reference_nav(modules))
    assert nav[0] == f"{hook.PREFIX}/index.md" and len(nav) == len(names) + 1
    assert hook.page_path("navkit.eval.store") == "reference/navkit/eval/store.md"


def test_the_reference_lays_out_the_package_as_installed():
    tomllib = pytest.importorskip("tomllib")
    setup = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    package_dir = setup["tool"]["setuptools"]["package-dir"]
    hook = _reference_hook()
    assert hook.SOURCES.items() <= package_dir.items()
    for package, folder in package_dir.items():  # those left out hold no Python code
        if package not in hook.SOURCES:
            code = [f for f in (ROOT / folder).rglob("*.py") if f.read_text().strip()]
            assert not code, f"{package}: add it to SOURCES in tools/mkdocs_reference.py"
