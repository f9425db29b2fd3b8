"""Issue 15: interrupts always stop the run (even inside compiled code), wall-clock limits end
a blocked planner's leg as a timeout error, a planner that exits the process costs its
trial, and stores that are read-only or foreign are handled without damage."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time

import pytest
from evalhelpers import HERE, SMALL_WORLD, trial_task
from typer.testing import CliRunner

from navkit.cli.main import app
from navkit.eval import interrupts, limits
from navkit.eval.protocol import run_trial

runner = CliRunner()


def _eval(store, *args, planner="hardening_planners:Blocking", goals="2", trials="1"):
    return runner.invoke(app, ["eval", "--world", SMALL_WORLD, "--goals", goals, "--trials",
                               trials, "--peds", "2", "--perception", "ground-truth",
                               "--store", str(store), "--format", "json", "--no-progress",
                               "-p", planner, *args])


# --------------------------------------------------------------------------- interrupts


def _numba_style_error() -> SystemError:
    """What numba's dispatcher raises when a signal handler's exception lands inside it."""
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise SystemError("CPUDispatcher(<function step>) returned a result with an "
                              "exception set") from None
    except SystemError as exc:
        exc.__context__ = KeyboardInterrupt()
        return exc


def test_a_wrapped_interrupt_is_recognised():
    assert interrupts.is_interrupt(_numba_style_error())
    assert interrupts.is_interrupt(KeyboardInterrupt())
    assert not interrupts.is_interrupt(SystemError("a real bug"))


def test_interrupt_inside_compiled_simulation_code_stops_the_trial(monkeypatch):
    """The bug of issue 15: the SystemError was stored as 'trial failed' and the run went on."""
    from navkit.sim.engine import Simulation

    real = Simulation.step
    calls = {"n": 0}

    def step(self, v, w):
        calls["n"] += 1
        if calls["n"] == 30:
            raise _numba_style_error()
        return real(self, v, w)

    monkeypatch.setattr(Simulation, "step", step)
    legs = []
    with pytest.raises(KeyboardInterrupt):
        run_trial(trial_task(perception="ground-truth"), on_leg=legs.append)
    assert all(leg.outcome != "aborted" for leg in legs)


def test_interrupt_inside_the_planner_is_not_a_leg_error(monkeypatch):
    from planners_for_tests import Seek

    def act(self, obs):
        raise _numba_style_error()

    monkeypatch.setattr(Seek, "act", act)
    with pytest.raises(KeyboardInterrupt):
        run_trial(trial_task(perception="ground-truth"))


class _InterruptsItsOwnFinaliser:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)  # the handler runs here, where no exception may leave
        for _ in range(100):
            pass


def test_an_interrupt_python_drops_prints_nothing_and_still_stops_the_run(capfd, monkeypatch):
    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)  # not pytest's
    with pytest.raises(KeyboardInterrupt):
        with interrupts.signals():
            obj = _InterruptsItsOwnFinaliser()
            del obj  # Python drops the KeyboardInterrupt raised inside __del__
            assert interrupts.pending()
            interrupts.check()
    assert "Exception ignored" not in capfd.readouterr().err
    assert not interrupts.pending()


def test_a_deferred_interrupt_waits_for_check():
    with pytest.raises(KeyboardInterrupt):
        with interrupts.signals():
            with interrupts.deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.01)  # the handler has run: it only set the flag
                assert interrupts.pending()
            interrupts.check()
    assert not interrupts.pending()
    with interrupts.deferred():  # outside signals(): the process's own handlers stay
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_an_interrupt_in_the_pools_wait_stops_the_run(monkeypatch):
    """A signal that lands while the main thread waits on the pool's futures only sets the
    flag there (a KeyboardInterrupt inside the futures' locks would leave them held); the
    loop's next check stops the run, with the workers gone."""
    import multiprocessing

    from navkit.eval import executors

    real = executors.wait
    calls = {"n": 0}

    def wait(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            os.kill(os.getpid(), signal.SIGTERM)
        return real(*args, **kwargs)

    monkeypatch.setattr(executors, "wait", wait)
    tasks = [trial_task(perception="ground-truth", trial=t) for t in range(3)]
    with pytest.raises(KeyboardInterrupt):
        with interrupts.signals():
            executors.ProcessExecutor(2).run(tasks, lambda ev: None)
    assert multiprocessing.active_children() == []


def test_an_interrupt_while_the_pool_starts_leaves_no_worker(monkeypatch):
    """The interrupt lands between two submissions (the first has started the workers)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from navkit.eval.executors import ProcessExecutor

    real = ProcessPoolExecutor.submit
    calls = {"n": 0}

    def submit(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", submit)
    tasks = [trial_task(perception="ground-truth", trial=t) for t in range(3)]
    with pytest.raises(KeyboardInterrupt):
        ProcessExecutor(2).run(tasks, lambda ev: None)
    assert multiprocessing.active_children() == []


_LOOP = textwrap.dedent('''
    import contextlib, io, json, multiprocessing, os, random, signal, sys, threading, time
    sys.path.insert(0, {here!r})
    import planners_for_tests  # noqa: F401  (registers test-seek)
    import click
    from navkit.cli.main import app
    from navkit.eval.store import Store
    from navkit.eval.metrics import deterministic_part

    tmp, n = sys.argv[1], int(sys.argv[2])
    base = ["eval", "--world", {world!r}, "--goals", "12", "--peds", "6",
            "--perception", "mht", "-p", "test-seek", "--no-progress", "--format", "json"]
    # an interrupted run has far more trials than it can finish before its signal (about a
    # trial a second here), so that no signal can come after its run has ended and found
    # Python's default handler; the reference holds the trials that can finish before one
    interrupted = ["--trials", "40"]

    def run(argv):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = app(argv, standalone_mode=False)
            except click.exceptions.Exit as exc:
                code = exc.exit_code
        return code or 0, err.getvalue()

    def legs(path):
        with Store(path) as st:
            runs = st.runs()
            if not runs:  # interrupted before the run was recorded
                return {{}}, {{}}
            rid = runs[0].run_id
            failed = st.trial_errors(rid)
            out = {{(m["trial"], m["leg"]): m for m in st.legs(rid, complete_only=False)}}
        return out, failed

    code, err = run(base + ["--trials", "6", "--store", tmp + "/ref"])
    assert code == 0, err
    ref, _ = legs(tmp + "/ref")
    rng = random.Random(15)
    report = []
    for i in range(n):
        store = f"{{tmp}}/s{{i}}"
        sig = rng.choice([signal.SIGINT, signal.SIGTERM])
        workers = ["-j", "2"] if i % 4 == 3 else []
        # half of them in the first 50 ms, while the pool starts its workers
        delay = rng.uniform(0.0, 0.05) if rng.random() < 0.5 else rng.uniform(0.0, 1.5)
        sent = {{}}

        def fire():  # once the evaluation has started (the run is recorded in the store)
            while not os.path.exists(store + "/navkit.sqlite-wal"):
                time.sleep(0.002)
            time.sleep(delay)
            sent["t"] = time.monotonic()
            os.kill(os.getpid(), sig)

        th = threading.Thread(target=fire)
        th.start()
        code, err = run(base + interrupted + ["--store", store] + workers)
        end = time.monotonic()
        th.join()
        got, failed = legs(store)
        unchecked = [k for k, m in got.items() if m["outcome"] != "aborted" and k not in ref]
        bad = unchecked + [k for k, m in got.items() if m["outcome"] != "aborted"
                           and k in ref and deterministic_part(m) != deterministic_part(ref[k])]
        report.append({{"i": i, "sig": int(sig), "code": code, "latency": end - sent["t"],
                        "messages": err.count("interrupted:"),
                        "traceback": "Traceback" in err or "SystemError" in err,
                        "trial_failed": "trial failed" in err, "failed": failed,
                        "mismatched": [list(k) for k in bad], "stored": len(got),
                        "children": len(multiprocessing.active_children())}})
    print(json.dumps(report))
''')


@pytest.mark.slow
def test_random_interrupts_always_stop_cleanly(tmp_path):
    """24 SIGINT / SIGTERM at random times, half of them in the first 50 ms (a quarter with 2
    worker processes): each run ends with status 130 and one message within 2 s, no traceback
    (not even Python's "Exception ignored" of an interrupt it had to drop), nothing stored is
    wrong, no trial is marked failed, and no worker process outlives its run."""
    script = tmp_path / "loop.py"
    script.write_text(_LOOP.format(here=str(HERE), world=SMALL_WORLD))
    out = subprocess.run([sys.executable, str(script), str(tmp_path), "24"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(report) == 24
    for r in report:
        assert r["code"] == 130, r
        assert r["messages"] == 1 and not r["traceback"] and not r["trial_failed"], r
        assert not r["failed"] and not r["mismatched"], r
        assert r["latency"] < 2.0, r
        assert r["children"] == 0, r


# --------------------------------------------------------------------------- limits


def test_a_blocked_decision_ends_its_leg_as_timeout(tmp_path):
    res = _eval(tmp_path / "s", "--decision-timeout", "0.5")
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)[0]
    assert row["errors"] == 1 and row["legs"] == 2
    assert "timeout: the planner's decision ran past 0.5 s (--decision-timeout)" in res.stderr


def test_a_planners_first_call_may_take_longer(monkeypatch):
    """The first decision of a planner class in a process (numba compiling its kernels on a
    cold cache, torch importing) gets FIRST_CALL_S; later decisions the decision limit."""

    class CompilesOnce:
        def act(self, obs):
            time.sleep(0.4)
            return "ok"

    monkeypatch.setattr(limits, "FIRST_CALL_S", 2.0)
    limits.begin_trial(limits.WallLimits(decision_s=0.2, leg_s=None))
    try:
        planner = CompilesOnce()
        assert limits.act(planner, None) == "ok"
        with pytest.raises(limits.WallClockTimeout, match="decision ran past 0.2 s"):
            limits.act(planner, None)
        with pytest.raises(limits.WallClockTimeout, match="decision ran past 0.2 s"):
            limits.act(CompilesOnce(), None)  # the allowance is per class, not per instance
    finally:
        limits.begin_trial(None)


def test_a_first_call_that_hangs_is_still_stopped(monkeypatch):
    class HangsAtOnce:
        def act(self, obs):
            time.sleep(1e6)

    monkeypatch.setattr(limits, "FIRST_CALL_S", 0.5)
    limits.begin_trial(limits.WallLimits(decision_s=0.1, leg_s=None))
    try:
        with pytest.raises(limits.WallClockTimeout, match="first decision in this process"):
            limits.act(HangsAtOnce(), None)
    finally:
        limits.begin_trial(None)


def test_the_leg_limit(tmp_path):
    # 2 s: the leg that does not block must finish within it on a loaded machine too (0.7 s
    # was passed by both legs once while training ran beside the suite)
    res = _eval(tmp_path / "s", "--decision-timeout", "0", "--leg-timeout", "2")
    assert res.exit_code == 0, res.output
    assert "timeout: the leg ran past its 2 s wall-clock limit" in res.stderr


@pytest.mark.slow
def test_a_spinning_planner_is_stopped_in_worker_processes(tmp_path):
    res = _eval(tmp_path / "s", "-P", "how=spin", "--decision-timeout", "0.5", "-j", "2",
                trials="2")
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)[0]
    assert row["errors"] == 2 and row["legs"] == 4 and row["trials"] == 2


def test_bad_limits_are_refused(tmp_path):
    res = _eval(tmp_path / "s", "--decision-timeout", "-1")
    assert res.exit_code == 2 and "--decision-timeout -1.0: give a number" in res.output
    with pytest.raises(ValueError, match="decision_s must be a positive number"):
        limits.WallLimits(decision_s=float("nan"))


@pytest.mark.parametrize(("how", "message"), [
    ("os_exit", "the planner called os._exit(3)"),
    ("sys_exit", "the planner raised SystemExit(4)"),
])
def test_a_planner_exiting_the_process_costs_its_trial(tmp_path, how, message):
    res = _eval(tmp_path / "s", "-P", f"how={how}", planner="hardening_planners:Exiting")
    assert f"trial 0 failed: trial failed: PlannerExited: {message}" in res.stderr
    # its only trial failed: nothing was measured, which is not a result
    assert res.exit_code == 3, res.output
    assert "every trial failed (see the warnings above): nothing was measured" in res.stderr
    from navkit.eval.store import Store

    with Store(tmp_path / "s") as st:
        rid = st.runs()[0].run_id
        assert st.trial_errors(rid) and not st.complete_trials(rid)
        kept = st.legs(rid, complete_only=False)
        assert kept[0]["outcome"] != "aborted"  # the leg before the exit is kept


# --------------------------------------------------------------------------- stores


def _filled_store(tmp_path):
    store = tmp_path / "runs"
    res = runner.invoke(app, ["eval", "--world", SMALL_WORLD, "--goals", "1", "--trials", "1",
                              "--peds", "0", "--perception", "ground-truth", "-p",
                              "test-seek", "--store", str(store), "--no-progress"])
    assert res.exit_code == 0, res.output
    return store


def test_a_read_only_store_can_be_reported_from(tmp_path, monkeypatch):
    """As on a read-only file system (simulated: root ignores file modes): report and runs
    work, and nothing is written."""
    import os

    import navkit.eval.store as store_mod

    store = _filled_store(tmp_path)
    real = os.access

    def access(path, mode, *a, **kw):
        if mode & os.W_OK and str(path).startswith(str(store)):
            return False
        return real(path, mode, *a, **kw)

    monkeypatch.setattr(store_mod.os, "access", access)
    before = {p.name: p.read_bytes() for p in store.iterdir()}
    for p in store.iterdir():
        p.chmod(0o444)
    try:
        for argv in (["report"], ["runs"], ["report", "--format", "json"]):
            res = runner.invoke(app, argv + ["--store", str(store)])
            assert res.exit_code == 0, res.output
            assert "test-seek" in res.output
    finally:
        for p in store.iterdir():
            p.chmod(0o644)
    assert {p.name: p.read_bytes() for p in store.iterdir()} == before


def test_a_read_only_store_opened_read_only_by_uri(tmp_path):
    """Root ignores permissions: the read-only path is also taken when asked for."""
    from navkit.eval.store import Store

    store = _filled_store(tmp_path)
    with Store(store, create=False, read_only=True) as st:
        assert len(st.runs()) == 1
        with pytest.raises(sqlite3.OperationalError):
            st.conn.execute("DELETE FROM runs")


def test_a_foreign_database_is_refused_unchanged(tmp_path):
    db = tmp_path / "other.sqlite"
    conn = sqlite3.connect(db)
    conn.execute("CREATE TABLE invoices (id INTEGER PRIMARY KEY, total REAL)")
    conn.execute("INSERT INTO invoices VALUES (1, 9.5)")
    conn.commit()
    conn.close()
    before = db.read_bytes()
    for argv in (["runs"], ["report"], ["eval", "-p", "test-seek", "--world", SMALL_WORLD]):
        res = runner.invoke(app, argv + ["--store", str(db)])
        assert res.exit_code == 2, res.output
        assert "is not a navkit results store" in res.output
    assert db.read_bytes() == before
    assert not (tmp_path / "other.sqlite-wal").exists()
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    conn.close()
