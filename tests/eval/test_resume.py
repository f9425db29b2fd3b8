"""An interrupted run keeps every finished leg; the same command resumes it (real processes)."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from evalhelpers import SMALL_WORLD

from navkit.eval.metrics import deterministic_part

HERE = Path(__file__).resolve().parent


def _command(store: Path, trials: int = 4) -> list[str]:
    return [sys.executable, "-c", "from navkit.cli.main import main; main()", "eval",
            "--planner", "planners_for_tests:Seek", "--world", SMALL_WORLD, "--goals", "3",
            "--trials", str(trials), "--peds", "2", "--perception", "ground-truth",
            "--store", str(store), "--format", "json", "--no-progress"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    return env


def _count(store: Path, sql: str) -> int:
    db = store / "navkit.sqlite"
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as c:
            return int(c.execute(sql).fetchone()[0])
    except sqlite3.Error:
        return 0


def _wait_for(store: Path, sql: str, n: int, proc: subprocess.Popen, limit: float = 120.0):
    t0 = time.time()
    while _count(store, sql) < n:
        assert proc.poll() is None, "the run ended before it could be interrupted"
        assert time.time() - t0 < limit, "no progress"
        time.sleep(0.05)


def _legs(store: Path) -> list[dict]:
    with sqlite3.connect(store / "navkit.sqlite") as c:
        rows = c.execute("SELECT trial, leg, metrics FROM legs ORDER BY trial, leg").fetchall()
    return [dict(deterministic_part(json.loads(m)), trial=t, leg=k) for t, k, m in rows]


@pytest.mark.slow
def test_killed_run_keeps_its_legs_and_resumes(tmp_path):
    store = tmp_path / "killed"
    proc = subprocess.Popen(_command(store), env=_env(), cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    # let one trial finish and the next one store a leg, then kill -9 mid-trial
    _wait_for(store, "SELECT COUNT(*) FROM trials WHERE status='complete'", 1, proc)
    _wait_for(store, "SELECT COUNT(*) FROM legs", 4, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    kept_trials = _count(store, "SELECT COUNT(*) FROM trials WHERE status='complete'")
    kept_legs = _count(store, "SELECT COUNT(*) FROM legs")
    assert 1 <= kept_trials < 4 and kept_legs >= 4

    again = subprocess.run(_command(store), env=_env(), cwd=tmp_path, capture_output=True,
                           text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    assert f"{4 - kept_trials} trials computed, {kept_trials} already stored" in again.stderr
    resumed = json.loads(again.stdout)[0]
    assert resumed["trials"] == 4 and resumed["legs"] == 12

    fresh_store = tmp_path / "fresh"
    fresh = subprocess.run(_command(fresh_store), env=_env(), cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert fresh.returncode == 0, fresh.stderr[-2000:]
    assert _legs(store) == _legs(fresh_store)
    strip = lambda r: {k: v for k, v in r.items() if not k.startswith("decision_ms")}  # noqa
    assert strip(resumed) == strip(json.loads(fresh.stdout)[0])


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "workers"), [(signal.SIGINT, 1), (signal.SIGTERM, 2)],
                         ids=["ctrl-c-serial", "sigterm-2-workers"])
def test_interrupt_stops_cleanly_with_a_resume_hint(tmp_path, sig, workers):
    store = tmp_path / "int"
    # a harness started in the background by a non-interactive shell (`cmd &`) hands its
    # children SIGINT ignored, and Python then installs no Ctrl-C handler: give the command
    # the default disposition, as a terminal would
    proc = subprocess.Popen(_command(store, trials=6) + ["--workers", str(workers)],
                            env=_env(), cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    _wait_for(store, "SELECT COUNT(*) FROM legs", 2, proc)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)     # workers stopped too: the command returns
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted:" in err and "run the same command again to resume" in err
    assert "Traceback" not in err
    assert _count(store, "SELECT COUNT(*) FROM legs") >= 2
    assert out == ""                                   # no half-written JSON on stdout
