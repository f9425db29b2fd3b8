"""The SQLite store: schema, re-open without migration, transactions, bad files."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest
from evalhelpers import prepared

from navkit.eval.outcomes import LegResult
from navkit.eval.store import (
    DB_NAME,
    SCHEMA_VERSION,
    Store,
    StoreError,
    decode_log,
    encode_log,
    resolve_store_path,
)


def _leg(trial=0, leg=0, outcome="success", value=1.0):
    log = {"t": np.arange(5, dtype=np.float32) * 0.05, "x": np.linspace(0, 1, 5)}
    return LegResult(trial, leg, outcome, {"outcome": outcome, "success": outcome == "success",
                                           "time_s": value, "decision_ms_mean": 0.3}, log)


def test_paths(tmp_path, monkeypatch):
    monkeypatch.delenv("NAVKIT_STORE", raising=False)
    assert resolve_store_path(None).as_posix().endswith(f"navkit-runs/{DB_NAME}")
    assert resolve_store_path(tmp_path / "x.sqlite") == tmp_path / "x.sqlite"
    assert resolve_store_path(tmp_path / "dir") == tmp_path / "dir" / DB_NAME
    monkeypatch.setenv("NAVKIT_STORE", str(tmp_path / "env"))
    assert resolve_store_path(None) == tmp_path / "env" / DB_NAME


def test_log_blob_round_trip():
    log = {"t": np.arange(100) * 0.05, "v": np.full(100, np.nan), "short": np.ones(3)}
    back = decode_log(encode_log(log))
    assert list(back) == ["t", "v", "short"]
    np.testing.assert_array_equal(back["t"], log["t"].astype(np.float32))
    assert np.isnan(back["v"]).all() and back["short"].shape == (3,)
    assert len(encode_log(log)) < 100 * 4 * 2


def test_schema_and_reopen_without_migration(tmp_path):
    path = tmp_path / "s.sqlite"
    cfg = prepared().config
    with Store(path) as st:
        run = st.ensure_run(cfg, 2)
        st.write_leg(run, _leg())
        st.finish_trial(run, 0, "complete", 1.0)
        schema = st.conn.execute("SELECT sql FROM sqlite_master ORDER BY name").fetchall()
    with Store(path, create=False) as st:
        assert st.conn.execute("SELECT sql FROM sqlite_master ORDER BY name").fetchall() == \
            schema
        assert st.conn.execute("SELECT value FROM meta WHERE key='schema_version'"
                               ).fetchone()[0] == str(SCHEMA_VERSION)
        assert st.config(run) == cfg
        assert st.complete_trials(run) == {0}
        legs = st.legs(run)
        assert legs[0]["time_s"] == 1.0 and legs[0]["trial"] == 0
        np.testing.assert_allclose(st.step_log(run, 0, 0)["x"], np.linspace(0, 1, 5))
        info = st.runs()[0]
        assert (info.trials, info.complete_trials, info.legs, info.status) == (2, 1, 1, "partial")
        # asking for more trials raises the count; fewer never lowers it
        st.ensure_run(cfg, 4)
        st.ensure_run(cfg, 1)
        assert st.runs()[0].trials == 4


def test_only_complete_trials_count(store):
    run = store.ensure_run(prepared().config, 2)
    store.write_leg(run, _leg(0, 0))
    store.write_leg(run, _leg(1, 0))
    store.finish_trial(run, 1, "complete", 1.0)
    assert [lg["trial"] for lg in store.legs(run)] == [1]
    assert len(store.legs(run, complete_only=False)) == 2
    assert [t for t, _, _ in store.step_logs(run)] == [1]


def test_rewriting_a_leg_reports_a_changed_result(store):
    run = store.ensure_run(prepared().config, 1)
    assert store.write_leg(run, _leg(value=1.0))
    assert store.write_leg(run, _leg(value=1.0))        # same numbers: fine
    assert not store.write_leg(run, _leg(value=2.0))    # recomputed differently


def test_failed_write_rolls_back(store):
    run = store.ensure_run(prepared().config, 1)
    with pytest.raises(RuntimeError), store.transaction() as c:
        c.execute("INSERT INTO legs VALUES (?,?,?,?,?,?)", (run, 0, 0, "success", 1, "{}"))
        raise RuntimeError("boom")
    assert store.legs(run, complete_only=False) == []


def test_resolve_references(store):
    a = store.ensure_run(prepared("test-seek").config, 1, label="mine")
    b = store.ensure_run(prepared("test-still").config, 1)
    assert store.resolve([a]) == [a]
    assert store.resolve([b[:6]]) == [b]
    assert store.resolve(["mine"]) == [a]
    with pytest.raises(StoreError, match="no stored run matches 'zzz'"):
        store.resolve(["zzz"])


def test_corrupt_file_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(StoreError, match="not a navkit results store"):
        Store(bad)
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE x (a)").connection.commit()
    with pytest.raises(StoreError, match="not a navkit results store"):
        Store(other)
    with pytest.raises(StoreError, match="no results store"):
        Store(tmp_path / "missing", create=False)


def test_newer_schema_is_refused(tmp_path):
    path = tmp_path / "s.sqlite"
    Store(path).close()
    c = sqlite3.connect(path)
    c.execute("UPDATE meta SET value='99' WHERE key='schema_version'")
    c.commit()
    c.close()
    with pytest.raises(StoreError, match="newer navkit"):
        Store(path)
