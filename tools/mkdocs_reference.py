"""MkDocs hook: the API reference, one page per public module of the ``navkit`` package,
found by walking its source folders, so that a new, moved or split module gets its page with
no edit here or in mkdocs.yml.

The package is laid out as pyproject.toml's ``package-dir`` says (``navkit.cli`` lives in
``cli/``), which mkdocstrings' static loader cannot see in a checkout or an editable install.
The hook therefore lays that layout out under ``build/docs/api-src`` as symbolic links to the
checkout's files and points mkdocstrings there (mkdocs.yml's handler ``paths``): the reference
is the checkout's code, whether or how navkit is installed. Modules whose name starts with
``_`` are private and get no page.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
from pathlib import Path
from typing import Any

try:
    from mkdocs.plugins import event_priority
except ImportError:  # imported without mkdocs (tests/test_docs_site.py)
    def event_priority(priority: float) -> Any:
        return lambda f: f

ROOT = Path(__file__).resolve().parents[1]
#: package name -> its source folder, as pyproject.toml's ``[tool.setuptools] package-dir``
#: gives them (``navkit.scenarios`` holds data only and is left out)
SOURCES = {"navkit": "navkit", "navkit.cli": "cli"}
#: where the symbolic-link copy of the package is laid out
API_SRC = ROOT / "build" / "docs" / "api-src"
#: the folder of the generated pages inside the site
PREFIX = "reference"
#: a Sphinx role (``:class:`~a.b.C```), its target's name in group 1
_ROLE = re.compile(r":(?:py:)?[a-z]+:`~?\.?([^`]+)`")
#: a code span, or ``]`` + one whitespace + ``[`` (as in tools/griffe_docstrings.py)
_CODE_OR_PAIR = re.compile(r"(`+).*?\1|\](\s)\[", re.S)


def package_files(root: Path = ROOT) -> list[tuple[str, Path]]:
    """Every Python file of the package as (dotted module name, source file), packages
    (their ``__init__.py``) named by the package, in the order of the source tree."""
    found: list[tuple[str, Path]] = []
    for package, folder in SOURCES.items():
        base = root / folder
        for init in sorted(base.rglob("__init__.py")):
            rel = init.parent.relative_to(base).parts
            if not all((base.joinpath(*rel[:k]) / "__init__.py").is_file()
                       for k in range(len(rel))):
                continue  # a folder inside one that is not a package
            pkg = ".".join((package, *rel))
            found.append((pkg, init))
            found += [(f"{pkg}.{f.stem}", f) for f in sorted(init.parent.glob("*.py"))
                      if f.name != "__init__.py"]
    return found


def reference_modules(root: Path = ROOT) -> list[tuple[str, Path]]:
    """The modules and packages that get a page: those with no ``_``-prefixed part."""
    return [(name, f) for name, f in package_files(root)
            if not any(p.startswith("_") for p in name.split("."))]


def page_path(module: str) -> str:
    """The generated page of ``module`` inside the docs (``reference/navkit/eval/store.md``)."""
    return f"{PREFIX}/{module.replace('.', '/')}.md"


def _summary(source: Path) -> str:
    """The first paragraph of a module's docstring (empty when it has none) as Markdown:
    Sphinx roles as code, a unit's brackets after a bracketed value escaped."""
    doc = ast.get_docstring(ast.parse(source.read_text(encoding="utf-8"))) or ""
    text = _ROLE.sub(lambda m: f"`{m[1]}`", doc.strip().split("\n\n")[0].replace("\n", " "))
    return _CODE_OR_PAIR.sub(lambda m: m[0] if m[1] else f"]{m[2]}\\[", text)


def index_text(modules: list[tuple[str, Path]]) -> str:
    """The reference's first page: every module, grouped by package, with its summary."""
    lines = ["# API reference", "",
             "One page per public module, generated from the docstrings by `mkdocs build`",
             "([building these pages](../index.md#building-these-pages)).", ""]
    for name, src in modules:
        if src.name == "__init__.py":
            lines += ["", f"## `{name}`", ""]
        link = page_path(name).removeprefix(PREFIX + "/")
        summary = _summary(src)
        lines.append(f"- [`{name}`]({link})" + (f": {summary}" if summary else ""))
    return "\n".join(lines) + "\n"


def reference_nav(modules: list[tuple[str, Path]]) -> list[Any]:
    """The reference's navigation: its index, then one section per package."""
    sections: dict[str, list[Any]] = {}
    for name, src in modules:
        pkg = name if src.name == "__init__.py" else name.rpartition(".")[0]
        sections.setdefault(pkg, []).append({name: page_path(name)})
    return [{"Modules": f"{PREFIX}/index.md"}, *({p: s} for p, s in sections.items())]


def lay_out_sources(files: list[tuple[str, Path]], dest: Path = API_SRC) -> None:
    """The installed layout of the package under ``dest``: a symbolic link per source file."""
    if dest.exists():
        shutil.rmtree(dest)
    for name, src in files:
        parts = name.split(".")
        folder = dest.joinpath(*(parts if src.name == "__init__.py" else parts[:-1]))
        folder.mkdir(parents=True, exist_ok=True)
        os.symlink(src, folder / src.name)


# ---------------------------------------------------------------------------- mkdocs events


@event_priority(100)  # before mkdocstrings reads its ``paths``, which must exist by then
def on_config(config: Any) -> Any:
    """Lay out the sources for mkdocstrings and add the reference to the navigation."""
    lay_out_sources(package_files())
    config["nav"].append({"API reference": reference_nav(reference_modules())})
    return config


def on_files(files: Any, config: Any) -> Any:
    """Add the generated pages (they exist only in the build, never in docs/)."""
    from mkdocs.structure.files import File

    modules = reference_modules()
    files.append(File.generated(config, f"{PREFIX}/index.md", content=index_text(modules)))
    for name, _ in modules:
        files.append(File.generated(config, page_path(name),
                                    content=f"::: {name}\n"))
    return files
