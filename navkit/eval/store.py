"""The results store: one embedded SQLite file holding runs, legs and per-step logs.

Location: ``--store PATH`` (a directory, or a file ending in ``.sqlite``/``.db``), else the
environment variable ``NAVKIT_STORE``, else ``./navkit-runs/`` in the working directory; a
directory holds the database as ``navkit.sqlite``.

Tables (schema version :data:`SCHEMA_VERSION`, created on first use, never migrated in place):

- ``meta(key, value)``: ``schema_version``, ``created_by`` (navkit version).
- ``runs``: one row per configuration (:class:`~navkit.eval.config.EvalConfig`): ``run_id``
  (hash of the configuration), the full resolved configuration as JSON, the columns planner,
  world, peds, perception, goals, seed for queries, the number of trials asked for, navkit
  version, creation and update times, an optional label, and the world's full content (so
  that plots and replays need no world file).
- ``trials``: ``(run_id, trial)`` with status ``complete`` or ``failed`` (a worker died, or
  the simulation raised), its error and wall time. Only complete trials count in results.
- ``legs``: ``(run_id, trial, leg)`` with outcome, success and every metric as JSON.
- ``steps``: ``(run_id, trial, leg)`` with the step log: a zlib-compressed blob of float32
  columns (``t, x, y, theta, v, w, v_cmd, w_cmd, clear, ttc, decision_ms``), about 10 kB per
  leg, read by the histograms and trajectory plots.

Every write is one transaction: a leg and its step log land together or not at all, so an
interrupted run keeps every leg it finished. The store is opened in WAL mode with a busy
timeout, so several processes may read and write it at once.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
import zlib
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navkit.eval.config import EvalConfig
from navkit.eval.metrics import deterministic_part

SCHEMA_VERSION = 1
ENV_VAR = "NAVKIT_STORE"
DEFAULT_DIR = "navkit-runs"
DB_NAME = "navkit.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    config TEXT NOT NULL,
    planner TEXT NOT NULL,
    world TEXT NOT NULL,
    peds INTEGER NOT NULL,
    perception TEXT NOT NULL,
    goals INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    trials INTEGER NOT NULL,
    navkit_version TEXT NOT NULL,
    created REAL NOT NULL,
    updated REAL NOT NULL,
    label TEXT,
    scenario TEXT
);
CREATE TABLE IF NOT EXISTS trials (
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    trial INTEGER NOT NULL,
    status TEXT NOT NULL,
    error TEXT,
    wall_s REAL,
    finished REAL NOT NULL,
    PRIMARY KEY (run_id, trial)
);
CREATE TABLE IF NOT EXISTS legs (
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    trial INTEGER NOT NULL,
    leg INTEGER NOT NULL,
    outcome TEXT NOT NULL,
    success INTEGER NOT NULL,
    metrics TEXT NOT NULL,
    PRIMARY KEY (run_id, trial, leg)
);
CREATE TABLE IF NOT EXISTS steps (
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    trial INTEGER NOT NULL,
    leg INTEGER NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (run_id, trial, leg)
);
"""


class StoreError(Exception):
    """The store cannot be opened or read (not a database, newer schema, bad reference)."""


def navkit_version() -> str:
    try:
        from importlib.metadata import version

        return version("navkit")
    except Exception:  # noqa: BLE001
        return "unknown"


def resolve_store_path(path: str | os.PathLike[str] | None = None) -> Path:
    """The database file for ``--store`` / ``NAVKIT_STORE`` / the default directory."""
    raw = path if path is not None else os.environ.get(ENV_VAR) or DEFAULT_DIR
    p = Path(raw).expanduser()
    if p.suffix in (".sqlite", ".db", ".sqlite3"):
        return p
    return p / DB_NAME


def encode_log(log: Mapping[str, np.ndarray]) -> bytes:
    """Columns of a step log as one compressed blob (float32, a JSON header first)."""
    cols = list(log)
    arrays = [np.ascontiguousarray(log[c], dtype="<f4") for c in cols]
    header = json.dumps({"columns": cols, "lengths": [int(a.shape[0]) for a in arrays]})
    hb = header.encode()
    body = b"".join(a.tobytes() for a in arrays)
    return zlib.compress(len(hb).to_bytes(4, "little") + hb + body, 6)


def decode_log(blob: bytes) -> dict[str, np.ndarray]:
    """The inverse of :func:`encode_log`."""
    raw = zlib.decompress(blob)
    n = int.from_bytes(raw[:4], "little")
    header = json.loads(raw[4:4 + n].decode())
    out: dict[str, np.ndarray] = {}
    offset = 4 + n
    for col, length in zip(header["columns"], header["lengths"], strict=True):
        out[col] = np.frombuffer(raw, dtype="<f4", count=length, offset=offset).copy()
        offset += 4 * length
    return out


@dataclass(frozen=True)
class RunInfo:
    """A stored run, as listed by ``navkit runs``."""

    run_id: str
    config: EvalConfig
    trials: int
    complete_trials: int
    failed_trials: int
    legs: int
    successes: int
    navkit_version: str
    created: float
    updated: float
    label: str | None

    @property
    def status(self) -> str:
        if self.complete_trials >= self.trials:
            return "complete"
        if self.failed_trials:
            return "failed trials"
        return "partial" if self.legs else "empty"


class Store:
    """An open results store (see the module docstring). Use as a context manager."""

    def __init__(self, path: str | os.PathLike[str] | None = None, *, create: bool = True,
                 read_only: bool | None = None):
        """``read_only``: open the database read-only (reports, listings); None: when the
        store exists, ``create`` is off and the file or its folder cannot be written (a
        read-only file system, another user's results)."""
        self.path = resolve_store_path(path)
        if not self.path.exists():
            if not create:
                raise StoreError(f"no results store at {self.path}; run `navkit eval` first "
                                 "or point --store / NAVKIT_STORE at one")
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"cannot create the store directory {self.path.parent}: "
                                 f"{exc.strerror or exc}") from None
        if self.path.is_dir():
            raise StoreError(f"{self.path} is a directory, not a store file")
        if read_only is None:
            read_only = not create and not (os.access(self.path, os.W_OK)
                                            and os.access(self.path.parent, os.W_OK))
        self.read_only = bool(read_only)
        try:
            if self.read_only:
                # immutable: without a writable folder SQLite cannot make the WAL index file
                flags = "mode=ro" + ("" if os.access(self.path.parent, os.W_OK)
                                     else "&immutable=1")
                self.conn = sqlite3.connect(f"{self.path.resolve().as_uri()}?{flags}",
                                            uri=True, timeout=60.0, isolation_level=None)
            else:
                self.conn = sqlite3.connect(str(self.path), timeout=60.0,
                                            isolation_level=None)
        except sqlite3.Error as exc:
            raise StoreError(f"cannot open the store {self.path}: {exc}") from None
        try:
            self._init()
        except sqlite3.DatabaseError as exc:
            self.conn.close()
            raise StoreError(f"{self.path} is not a navkit results store ({exc}); move it "
                             "away or choose another --store") from None

    # -- setup ---------------------------------------------------------------------------

    def _init(self) -> None:
        c = self.conn
        c.execute("PRAGMA busy_timeout = 60000")
        c.execute("PRAGMA foreign_keys = ON")
        # nothing is written (no WAL switch either) before the file is known to be a store
        tables = {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if "meta" in tables:
            row = c.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
            version = int(row[0]) if row else None
            if version is None:
                raise sqlite3.DatabaseError("no schema version")
            if version > SCHEMA_VERSION:
                raise StoreError(f"{self.path} was written by a newer navkit (schema version "
                                 f"{version}; this navkit reads {SCHEMA_VERSION}); upgrade "
                                 "navkit or use another --store")
            if version < SCHEMA_VERSION:  # pragma: no cover - no older schema exists yet
                raise StoreError(f"{self.path} has an old schema version {version}")
            missing = {"runs", "trials", "legs", "steps"} - tables
            if missing:
                raise sqlite3.DatabaseError(f"missing tables {sorted(missing)}")
            self._wal()
            return
        if tables:
            raise sqlite3.DatabaseError(f"unexpected tables {sorted(tables)}")
        if self.read_only:
            raise StoreError(f"{self.path} is an empty database that cannot be written; run "
                             "`navkit eval` with a writable --store first")
        with self.transaction():
            for stmt in _SCHEMA.strip().split(";"):
                if stmt.strip():
                    c.execute(stmt)
            c.execute("INSERT OR REPLACE INTO meta VALUES ('schema_version', ?)",
                      (str(SCHEMA_VERSION),))
            c.execute("INSERT OR REPLACE INTO meta VALUES ('created_by', ?)",
                      (navkit_version(),))
        self._wal()

    def _wal(self) -> None:
        """WAL mode (several processes read and write at once), for a writable store."""
        if self.read_only:
            return
        c = self.conn
        if c.execute("PRAGMA journal_mode").fetchone()[0] != "wal":
            try:
                c.execute("PRAGMA journal_mode = WAL")
            except sqlite3.OperationalError:
                pass  # another process holds it; WAL is an optimisation only

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """``BEGIN IMMEDIATE`` ... ``COMMIT``; rolled back on any exception."""
        c = self.conn
        c.execute("BEGIN IMMEDIATE")
        try:
            yield c
        except BaseException:
            c.execute("ROLLBACK")
            raise
        c.execute("COMMIT")

    # -- writing -------------------------------------------------------------------------

    def ensure_run(self, config: EvalConfig, trials: int, label: str | None = None,
                   scenario_json: str | None = None) -> str:
        """Create the run of ``config`` or raise its trial count to ``trials``; its id.

        ``scenario_json``: the world's full content, kept so that plots and replays read the
        store only."""
        run_id = config.run_id
        now = time.time()
        with self.transaction() as c:
            row = c.execute("SELECT trials FROM runs WHERE run_id=?", (run_id,)).fetchone()
            if row is None:
                c.execute("INSERT INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?)", (
                    run_id, config.canonical_json(), config.planner, config.world,
                    config.peds, config.perception, config.goals, config.seed, int(trials),
                    navkit_version(), now, now, label, scenario_json))
            else:
                c.execute("UPDATE runs SET trials=MAX(trials, ?), updated=?, "
                          "label=COALESCE(?, label), scenario=COALESCE(scenario, ?) "
                          "WHERE run_id=?", (int(trials), now, label, scenario_json, run_id))
        return run_id

    def write_leg(self, run_id: str, leg: Any) -> bool:
        """Store one :class:`~navkit.eval.outcomes.LegResult` (replacing an earlier copy).

        Returns False when an earlier copy existed whose deterministic metrics differ (a
        resumed trial recomputed this leg differently: not reproducible).
        """
        metrics = json.dumps(leg.metrics, sort_keys=True)
        blob = encode_log(leg.log) if leg.log else None
        same = True
        with self.transaction() as c:
            old = c.execute("SELECT metrics, outcome FROM legs WHERE run_id=? AND trial=? AND "
                            "leg=?", (run_id, leg.trial, leg.leg)).fetchone()
            if old is not None and old[1] != "aborted" and leg.outcome != "aborted":
                same = (deterministic_part(json.loads(old[0]))
                        == deterministic_part(json.loads(metrics)))
            c.execute("INSERT OR REPLACE INTO legs VALUES (?,?,?,?,?,?)", (
                run_id, leg.trial, leg.leg, leg.outcome, int(leg.outcome == "success"),
                metrics))
            if blob is not None:
                c.execute("INSERT OR REPLACE INTO steps VALUES (?,?,?,?)",
                          (run_id, leg.trial, leg.leg, blob))
            else:
                c.execute("DELETE FROM steps WHERE run_id=? AND trial=? AND leg=?",
                          (run_id, leg.trial, leg.leg))
        return same

    def finish_trial(self, run_id: str, trial: int, status: str, wall_s: float | None,
                     error: str | None = None) -> None:
        with self.transaction() as c:
            c.execute("INSERT OR REPLACE INTO trials VALUES (?,?,?,?,?,?)",
                      (run_id, trial, status, error, wall_s, time.time()))
            c.execute("UPDATE runs SET updated=? WHERE run_id=?", (time.time(), run_id))

    def delete_run(self, run_id: str) -> None:
        with self.transaction() as c:
            for table in ("steps", "legs", "trials", "runs"):
                c.execute(f"DELETE FROM {table} WHERE run_id=?", (run_id,))

    # -- reading -------------------------------------------------------------------------

    def complete_trials(self, run_id: str) -> set[int]:
        rows = self.conn.execute("SELECT trial FROM trials WHERE run_id=? AND "
                                 "status='complete'", (run_id,))
        return {int(r[0]) for r in rows}

    def run_version(self, run_id: str) -> str:
        """The navkit version that created the run."""
        row = self.conn.execute("SELECT navkit_version FROM runs WHERE run_id=?",
                                (run_id,)).fetchone()
        return row[0] if row else navkit_version()

    def scenario_json(self, run_id: str) -> str:
        """The world the run was computed in, as stored with it (JSON of the Scenario)."""
        row = self.conn.execute("SELECT scenario FROM runs WHERE run_id=?",
                                (run_id,)).fetchone()
        if row is None:
            raise StoreError(f"no run {run_id!r} in {self.path}")
        if not row[0]:
            raise StoreError(f"run {run_id} was stored without its world")
        return str(row[0])

    def scenario(self, run_id: str) -> Any:
        """The run's world as a :class:`~navkit.scenario.Scenario`."""
        from navkit.scenario import Scenario

        return Scenario.model_validate_json(self.scenario_json(run_id))

    def config(self, run_id: str) -> EvalConfig:
        row = self.conn.execute("SELECT config FROM runs WHERE run_id=?", (run_id,)).fetchone()
        if row is None:
            raise StoreError(f"no run {run_id!r} in {self.path}")
        return EvalConfig.model_validate_json(row[0])

    def runs(self) -> list[RunInfo]:
        """Every stored run, oldest first."""
        out = []
        rows = self.conn.execute(
            "SELECT r.run_id, r.config, r.trials, r.navkit_version, r.created, r.updated, "
            "r.label, "
            "(SELECT COUNT(*) FROM trials t WHERE t.run_id=r.run_id AND t.status='complete'), "
            "(SELECT COUNT(*) FROM trials t WHERE t.run_id=r.run_id AND t.status='failed'), "
            "(SELECT COUNT(*) FROM legs l WHERE l.run_id=r.run_id AND l.outcome!='aborted'), "
            "(SELECT COALESCE(SUM(success), 0) FROM legs l WHERE l.run_id=r.run_id) "
            "FROM runs r ORDER BY r.created, r.run_id").fetchall()
        for (run_id, cfg, trials, version, created, updated, label, done, failed, legs,
             succ) in rows:
            try:
                config = EvalConfig.model_validate_json(cfg)
            except Exception:  # noqa: BLE001 - a run written by another navkit: skip it
                continue
            out.append(RunInfo(run_id, config, int(trials), int(done), int(failed), int(legs),
                               int(succ), version, created, updated, label))
        return out

    def resolve(self, refs: Iterable[str]) -> list[str]:
        """Run ids for references: a full id, a unique prefix, or a label."""
        runs = self.runs()
        out: list[str] = []
        for ref in refs:
            hits = [r.run_id for r in runs if r.run_id == ref]
            if not hits:
                hits = [r.run_id for r in runs if r.label == ref]
            if not hits:
                hits = [r.run_id for r in runs if r.run_id.startswith(ref)]
            if not hits:
                raise StoreError(f"no stored run matches {ref!r} (see `navkit runs`)")
            if len(hits) > 1 and not all(r.label == ref for r in runs if r.run_id in hits):
                raise StoreError(f"{ref!r} matches several runs: {', '.join(hits)}; give more "
                                 "of the id")
            out.extend(h for h in hits if h not in out)
        return out

    def legs(self, run_id: str, complete_only: bool = True) -> list[dict[str, Any]]:
        """The legs of a run as metric dicts (with ``trial`` and ``leg``), ordered.

        ``complete_only``: only legs of complete trials (what results are computed from).
        """
        sql = ("SELECT l.trial, l.leg, l.metrics FROM legs l WHERE l.run_id=?" +
               (" AND l.trial IN (SELECT trial FROM trials WHERE run_id=l.run_id AND "
                "status='complete')" if complete_only else "") + " ORDER BY l.trial, l.leg")
        out = []
        for trial, leg, metrics in self.conn.execute(sql, (run_id,)):
            m = json.loads(metrics)
            m["trial"] = int(trial)
            m["leg"] = int(leg)
            out.append(m)
        return out

    def step_log(self, run_id: str, trial: int, leg: int) -> dict[str, np.ndarray] | None:
        row = self.conn.execute("SELECT data FROM steps WHERE run_id=? AND trial=? AND leg=?",
                                (run_id, trial, leg)).fetchone()
        return decode_log(row[0]) if row else None

    def step_logs(self, run_id: str, complete_only: bool = True
                  ) -> Iterator[tuple[int, int, dict[str, np.ndarray]]]:
        sql = ("SELECT s.trial, s.leg, s.data FROM steps s WHERE s.run_id=?" +
               (" AND s.trial IN (SELECT trial FROM trials WHERE run_id=s.run_id AND "
                "status='complete')" if complete_only else "") + " ORDER BY s.trial, s.leg")
        for trial, leg, data in self.conn.execute(sql, (run_id,)).fetchall():
            yield int(trial), int(leg), decode_log(data)

    def trial_errors(self, run_id: str) -> dict[int, str]:
        rows = self.conn.execute("SELECT trial, error FROM trials WHERE run_id=? AND "
                                 "status!='complete'", (run_id,))
        return {int(t): e or "" for t, e in rows}


__all__ = ["DB_NAME", "DEFAULT_DIR", "ENV_VAR", "RunInfo", "SCHEMA_VERSION", "Store",
           "StoreError", "decode_log", "encode_log", "resolve_store_path"]
