"""Executors: where trials run. In this process, in local worker processes, or on Dask.

The unit of work is a trial (:class:`~navkit.eval.task.TrialTask`): its legs share one
crowd run, so they cannot be split. A trial's numbers depend only on its task, never on the
process that ran it, so every executor gives the same results, bit for bit (wall-clock
decision times aside).

- :class:`SerialExecutor` (``--workers 1``): in this process.
- :class:`ProcessExecutor` (``--workers N``): N local processes. Each finished leg is sent
  back at once (so it is stored even if the run is interrupted later), and the whole trial
  again when it ends. When a worker process dies, the trials it was running are tried once
  more, each alone in a fresh process; a trial that kills its worker again is marked failed
  with the error and the run goes on.
- :class:`DaskExecutor` (``--scheduler tcp://HOST:PORT``): an existing Dask distributed
  cluster whose workers have navkit installed. Results come back per trial. A trial whose
  workers keep dying (Dask's ``KilledWorker``) is marked failed.

Every executor reports through one callback with :class:`Event` objects.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from navkit.eval import interrupts
from navkit.eval.outcomes import LegResult, TrialResult
from navkit.eval.protocol import run_trial
from navkit.eval.task import TrialTask


@dataclass
class Event:
    """``kind``: ``start`` (a trial began), ``leg`` (``leg`` holds a finished leg), ``trial``
    (``result`` holds the whole trial) or ``failed`` (``error`` says why the trial could not be
    run)."""

    kind: str
    key: tuple[str, int]
    leg: LegResult | None = None
    result: TrialResult | None = None
    error: str | None = None


Handler = Callable[[Event], None]


class ExecutorError(Exception):
    """The executor cannot run at all (no dask, no scheduler at that address, ...)."""


class SerialExecutor:
    """Runs every trial in this process, one after the other."""

    name = "serial"

    def run(self, tasks: Sequence[TrialTask], handle: Handler) -> None:
        from navkit.eval.limits import in_process

        with in_process():  # a planner calling os._exit costs its trial, not this process
            for task in tasks:
                handle(Event("start", task.key))
                res = run_trial(task, on_leg=lambda leg, k=task.key: handle(Event("leg", k,
                                                                                  leg)))
                handle(Event("trial", task.key, result=res))


# --------------------------------------------------------------------------- processes

_QUEUE: Any = None
_PARENT = 0


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent ends (``PR_SET_PDEATHSIG``); a no-op
    where prctl is not available."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _init_worker(q: Any, parent: int) -> None:
    global _QUEUE, _PARENT
    _QUEUE = q
    _PARENT = parent
    # a worker forked while the parent was being interrupted may never be known to the pool,
    # which then cannot stop it: it dies with its parent instead, also if that already happened
    _die_with_parent()
    if os.getppid() != parent:
        os._exit(0)
    # the parent handles Ctrl-C and stops the workers; SIGTERM must kill a worker even when
    # the parent's handler (SIGTERM -> KeyboardInterrupt) was inherited through fork
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _send(msg: tuple) -> None:
    if _PARENT and os.getppid() != _PARENT:  # the parent was killed: stop working for it
        os._exit(0)
    if _QUEUE is not None:
        try:
            _QUEUE.put(msg)
        except Exception:  # noqa: BLE001 - progress messages are best effort
            pass


def _worker_run(task: TrialTask) -> TrialResult:
    _send(("start", task.key, os.getpid()))
    return run_trial(task, on_leg=lambda leg: _send(("leg", task.key, leg)))


def _context() -> Any:
    methods = mp.get_all_start_methods()
    return mp.get_context("fork" if "fork" in methods else "spawn")


class ProcessExecutor:
    """Runs trials in ``workers`` local processes (see the module docstring)."""

    name = "processes"

    def __init__(self, workers: int):
        if workers < 1:
            raise ExecutorError("--workers must be at least 1")
        self.workers = workers

    def run(self, tasks: Sequence[TrialTask], handle: Handler) -> None:
        ctx = _context()
        # SimpleQueue.put writes synchronously: a message sent before a worker dies arrives
        q = ctx.SimpleQueue()
        todo: list[TrialTask] = list(tasks)
        suspects: list[TrialTask] = []
        rebuilds = 0
        try:
            while todo or suspects:
                rebuilds += 1
                if rebuilds > len(tasks) + 3:  # pools keep breaking before any trial starts
                    for t in todo + suspects:
                        handle(Event("failed", t.key, error="worker processes keep dying "
                                     "before they start"))
                    return
                if todo:
                    batch, todo = todo, []
                    died, unstarted = self._pool(batch, self.workers, ctx, q, handle)
                    suspects.extend(died)
                    todo.extend(unstarted)
                else:
                    task = suspects.pop(0)
                    died, unstarted = self._pool([task], 1, ctx, q, handle)
                    for again in died + unstarted:
                        handle(Event("failed", again.key, error=(
                            "the worker process died while running this trial, twice "
                            "(killed, out of memory, or a crash in native code)")))
        finally:
            q.close()

    def _pool(self, batch: list[TrialTask], workers: int, ctx: Any, q: Any,
              handle: Handler) -> tuple[list[TrialTask], list[TrialTask]]:
        """Run ``batch``. Returns the tasks lost to a dead worker: those that had started and
        those that had not. An interrupt is raised by ``interrupts.check()`` between the
        pool's calls, never inside the pool's locks (see ``interrupts.deferred``)."""
        with interrupts.deferred():
            return self._pool_deferred(batch, workers, ctx, q, handle)

    def _pool_deferred(self, batch: list[TrialTask], workers: int, ctx: Any, q: Any,
                       handle: Handler) -> tuple[list[TrialTask], list[TrialTask]]:
        started: set[tuple[str, int]] = set()
        died: list[TrialTask] = []
        unstarted: list[TrialTask] = []
        before = set(mp.active_children())
        pool = ProcessPoolExecutor(max_workers=min(workers, len(batch)), mp_context=ctx,
                                   initializer=_init_worker, initargs=(q, os.getpid()))
        futures: dict[Any, TrialTask] = {}
        broken = False
        try:
            # submitting starts the worker processes: an interrupt here must stop them too
            for t in batch:
                futures[pool.submit(_worker_run, t)] = t
                interrupts.check()
            while futures:
                done, _ = wait(list(futures), timeout=0.1, return_when=FIRST_COMPLETED)
                interrupts.check()
                self._drain(q, handle, started)
                for fut in done:
                    task = futures.pop(fut)
                    try:
                        res = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        (died if task.key in started else unstarted).append(task)
                        continue
                    except Exception as exc:  # noqa: BLE001 - pickling and the like
                        handle(Event("failed", task.key,
                                     error=f"{type(exc).__name__}: {exc}"))
                        continue
                    handle(Event("trial", task.key, result=res))
                interrupts.check()
        except BaseException:
            # stop the workers first; the pool then fails the pending futures itself (cancelling
            # them here races with its management thread)
            _terminate(pool, before)
            try:
                pool.shutdown(wait=True)
            except Exception:  # noqa: BLE001
                pass
            raise
        pool.shutdown(wait=not broken, cancel_futures=True)
        self._drain(q, handle, started)
        return died, unstarted

    @staticmethod
    def _drain(q: Any, handle: Handler, started: set[tuple[str, int]]) -> None:
        while True:
            try:
                if q.empty():
                    return
                msg = q.get()
            except (EOFError, OSError):
                return
            kind, key = msg[0], tuple(msg[1])
            if kind == "start":
                started.add(key)
                handle(Event("start", key))
            elif kind == "leg":
                handle(Event("leg", key, leg=msg[2]))


def _terminate(pool: ProcessPoolExecutor, before: set[Any]) -> None:
    """Stop the pool's worker processes now: those it knows, and every child process started
    since ``before`` (the children alive when the pool was made; a worker forked as the
    interrupt arrived may not be in the pool's table yet). SIGKILL, not SIGTERM: a worker
    holds nothing to save (its finished legs are already sent), and one forked just as the
    signal arrived still carries the parent's handler, which ignores a second signal (see
    navkit.eval.interrupts)."""
    known = list((getattr(pool, "_processes", None) or {}).values())
    procs = known + [p for p in mp.active_children() if p not in before and p not in known]
    for p in procs:
        try:
            p.kill()
        except Exception:  # noqa: BLE001
            pass
    for p in procs:
        try:
            p.join(2.0)
        except Exception:  # noqa: BLE001
            pass


# --------------------------------------------------------------------------- dask


class DaskExecutor:
    """Sends trials to the Dask distributed scheduler at ``address``."""

    name = "dask"

    def __init__(self, address: str, connect_timeout: float = 10.0):
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ExecutorError("--scheduler needs Dask's distributed scheduler, which is not "
                                "installed: pip install 'dask[distributed]'") from None
        self.address = address
        self.connect_timeout = connect_timeout

    def run(self, tasks: Sequence[TrialTask], handle: Handler) -> None:
        from distributed import Client, as_completed

        try:
            client = Client(self.address, timeout=self.connect_timeout,
                            set_as_default=False)
        except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError...
            raise ExecutorError(f"cannot reach the Dask scheduler at {self.address}: "
                                f"{type(exc).__name__}: {exc}") from None
        token = uuid.uuid4().hex[:8]
        try:
            futures = {}
            for t in tasks:
                fut = client.submit(run_trial, t, pure=False,
                                    key=f"navkit-trial-{t.key[0]}-{t.key[1]}-{token}")
                futures[fut] = t
                handle(Event("start", t.key))
            try:
                for fut in as_completed(list(futures), loop=client.loop):
                    task = futures[fut]
                    try:
                        res = fut.result()
                    except Exception as exc:  # noqa: BLE001 - KilledWorker and the like
                        handle(Event("failed", task.key,
                                     error=f"dask: {type(exc).__name__}: {exc}"))
                        continue
                    for leg in res.legs:
                        handle(Event("leg", task.key, leg=leg))
                    handle(Event("trial", task.key, result=res))
            except BaseException:
                client.cancel(list(futures))
                raise
        finally:
            client.close()


def make_executor(workers: int = 1, scheduler: str | None = None):
    """The executor for ``--workers`` / ``--scheduler``."""
    if scheduler:
        return DaskExecutor(scheduler)
    if workers <= 1:
        return SerialExecutor()
    return ProcessExecutor(workers)


__all__ = ["DaskExecutor", "Event", "ExecutorError", "ProcessExecutor", "SerialExecutor",
           "make_executor"]
