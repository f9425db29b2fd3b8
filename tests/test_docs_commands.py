"""Every ``navkit ...`` command line of README.md and docs/*.md runs (issue 16).

The lines are extracted from the fenced code blocks (``$ `` prompts, trailing ``# ...``
comments and ``\\`` continuations handled) and from README's CLI table. Each runs through
typer's CliRunner in a temporary folder, on a results store prepared with a dwa and an orca
run (``RUN``, ``RUN_A``, ``RUN_B`` stand for their ids). Where a command would take minutes,
smaller sizes are substituted, as docs/cli.md says: ``--trials 1 --goals 2`` and the first
crowd size of a list for evaluations, fewer steps for simulations, tracking and benchmarks.
A few commands cannot run in a test; :data:`SKIPPED` lists them with the reason.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

from navkit.cli.main import app

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: (pattern, reason): commands that cannot run in a test.
SKIPPED = [
    (r"^navkit train\b", "training takes minutes to hours (docs/learning.md gives the times); "
                         "tests/learning runs each stage on tiny budgets"),
    (r"--world barn\b", "the BARN suite runs every world of the split (50 or more); "
                        "tests/barn runs single BARN worlds"),
    (r"--scheduler\b", "needs a running Dask cluster"),
    (r"^navkit plot training\b", "needs a training run's folder; "
                                  "tests/learning/test_plot_training.py draws one"),
    (r"^navkit reproduce\b", "every available planner on 6-14 configurations: minutes even "
                             "with --quick; tests/eval runs its report writer"),
]

#: commands that run in under a few seconds (the others are marked slow)
QUICK = re.compile(r"^navkit (worlds(?! --all)|show|validate|schema|planners|track|bench sim"
                   r"|bench tracking)\b")


def _code_lines(path: Path) -> list[tuple[int, str]]:
    out: list[tuple[int, str]] = []
    in_block = False
    pending: list | None = None
    for no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if line.strip().startswith("```"):
            in_block = not in_block
            continue
        if not in_block:
            continue
        s = line.strip()
        if pending is not None:
            pending[1] += " " + s.rstrip("\\").strip()
            if not s.endswith("\\"):
                out.append((pending[0], pending[1]))
                pending = None
            continue
        for part in s.split("&&"):
            part = part.strip().removeprefix("$ ")
            if not part.startswith("navkit "):
                continue
            part = re.sub(r"\s+#.*$", "", part)
            if part.endswith("\\"):
                pending = [no, part.rstrip("\\").strip()]
            else:
                out.append((no, part))
    return out


def _table_commands(path: Path) -> list[tuple[int, str]]:
    """The commands in README's CLI table (``a\\|b`` alternatives expanded)."""
    out = []
    for no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.startswith("| `navkit"):
            continue
        for code in re.findall(r"`(navkit [^`]+)`", line.split(" | ")[0]):
            head, _, alts = code.rpartition(" ")
            for alt in alts.split("\\|"):
                out.append((no, f"{head} {alt}".strip()))
    return out


def doc_commands() -> list[tuple[str, str]]:
    seen: dict[str, str] = {}
    for path in DOCS:
        found = _code_lines(path) + (_table_commands(path) if path.name == "README.md" else [])
        for no, cmd in found:
            seen.setdefault(cmd, f"{path.relative_to(ROOT)}:{no}")
    return [(where, cmd) for cmd, where in seen.items()]


def _set(args: list[str], option: str, value: str) -> list[str]:
    if option in args:
        i = args.index(option)
        return args[:i + 1] + [value] + args[i + 2:]
    return args + [option, value]


def smaller(cmd: str, runs: dict[str, str]) -> list[str]:
    """The command's arguments with placeholders filled and the documented smaller sizes."""
    for name, value in (("RUN_A", runs["a"]), ("RUN_B", runs["b"]), ("RUN", runs["a"]),
                        ("WORLD", "lobby"), ("FILE...", str(ROOT / "docs" / "examples" /
                                                             "custom_world.yaml"))):
        cmd = re.sub(rf"(?<![\w-]){re.escape(name)}(?![\w-])", value, cmd)
    args = shlex.split(cmd)[1:]
    if args[:1] == ["eval"] or args[:2] == ["bench", "eval"]:
        args = _set(_set(args, "--trials", "1"), "--goals", "2")
        if "--peds" in args:
            args = _set(args, "--peds", args[args.index("--peds") + 1].split(",")[0])
    elif args[:1] in (["sim"], ["track"]):
        args = _set(args, "--steps", "40")
    elif args[:2] == ["bench", "sim"]:
        args = _set(args, "--steps", "20")
    elif args[:2] == ["bench", "tracking"]:
        args = _set(_set(args, "--steps", "20"), "--peds", "35")
    elif args[:2] == ["bench", "planners"]:
        args = _set(_set(args, "--steps", "5"), "--repeats", "1")
    elif args[:2] == ["bench", "learned"]:
        args = _set(_set(_set(args, "--repeats", "3"), "--env-steps", "100"), "--workers", "1")
    elif args[:2] == ["bench", "train"]:
        args = _set(_set(args, "--legs", "1"), "--workers", "1")
    elif args[:1] == ["render"]:
        args = _set(args, "--every", "25")
    return args


def _params() -> list:
    out = []
    for where, cmd in doc_commands():
        reason = next((r for pat, r in SKIPPED if re.search(pat, cmd)), None)
        marks = [pytest.mark.skip(reason=reason)] if reason else []
        if not QUICK.search(cmd):
            marks.append(pytest.mark.slow)
        out.append(pytest.param(cmd, id=f"{where} {cmd}", marks=marks))
    return out


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """A store with a dwa and an orca run (1 trial x 4 goals, so that leg 3 exists)."""
    import json

    path = tmp_path_factory.mktemp("docs-store") / "runs.sqlite"
    res = CliRunner().invoke(app, ["eval", "-p", "dwa", "-p", "orca", "--trials", "1",
                                   "--goals", "4", "--peds", "35", "--store", str(path),
                                   "--format", "json", "--no-progress"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    return path, {"a": rows[0]["run_id"], "b": rows[1]["run_id"]}


def test_the_docs_have_commands():
    cmds = [c for _, c in doc_commands()]
    assert len(cmds) > 30
    assert "navkit plot histograms --out fig6.png" in cmds  # README's table, with its --out
    assert any(c.startswith("navkit eval -p dwa -p orca") for c in cmds)  # a continued line


def test_smaller_sizes_are_substituted():
    runs = {"a": "aaa", "b": "bbb"}
    assert smaller("navkit eval -p dwa --peds 5,15 --trials 4", runs) == [
        "eval", "-p", "dwa", "--peds", "5", "--trials", "1", "--goals", "2"]
    assert smaller("navkit compare RUN_A RUN_B", runs) == ["compare", "aaa", "bbb"]


@pytest.mark.parametrize("cmd", _params())
def test_documented_command_runs(cmd, request, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if QUICK.search(cmd):  # no stored runs needed
        path, runs = tmp_path / "unused.sqlite", {"a": "", "b": ""}
    else:
        path, runs = request.getfixturevalue("store")
    monkeypatch.setenv("NAVKIT_STORE", str(path))
    res = CliRunner().invoke(app, smaller(cmd, runs))
    assert res.exit_code == 0, f"{cmd}\n{res.output[-3000:]}"
    assert "Traceback" not in res.output
