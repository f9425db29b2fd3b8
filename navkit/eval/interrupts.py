"""Ctrl-C and SIGTERM stop an evaluation, whatever code is running when they arrive.

Python runs a signal handler between bytecodes. When that moment falls inside a call into
compiled code (numba's crowd and tracker kernels), the ``KeyboardInterrupt`` the handler raises
can come back as ``SystemError: CPUDispatcher(...) returned a result with an exception set``
(with the interrupt as its ``__context__``), which the protocol would otherwise take for a
failed leg or trial. Two things make the interrupt reliable:

- :func:`signals` installs handlers for SIGINT and SIGTERM that set a flag before raising
  ``KeyboardInterrupt`` (once: a second signal while the run is stopping is ignored, so the
  run ends with one message);
- :func:`is_interrupt` says whether an exception is (or was caused by) an interrupt, or the
  flag is set; the protocol re-raises such exceptions as ``KeyboardInterrupt`` instead of
  recording them, and :func:`check` raises it at every decision when the flag is set.

When the signal lands where Python cannot let an exception out (a fork handler releasing
logging's lock, a ``__del__``), the ``KeyboardInterrupt`` is dropped and Python would print
"Exception ignored in ..." with a traceback; while :func:`signals` is active such a dropped
interrupt prints nothing, and the flag stops the run at the next decision.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_FLAG = threading.Event()


def pending() -> bool:
    """Whether a SIGINT / SIGTERM arrived while :func:`signals` was active."""
    return _FLAG.is_set()


def check() -> None:
    """Raise ``KeyboardInterrupt`` when an interrupt is pending."""
    if _FLAG.is_set():
        raise KeyboardInterrupt


def _chain(exc: BaseException | None) -> Iterator[BaseException]:
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        yield exc
        exc = exc.__cause__ or exc.__context__


def caused_by(exc: BaseException, kind: type[BaseException]) -> BaseException | None:
    """The first exception of type ``kind`` in ``exc``'s cause / context chain."""
    return next((e for e in _chain(exc) if isinstance(e, kind)), None)


def is_interrupt(exc: BaseException) -> bool:
    """``exc`` is an interrupt: a KeyboardInterrupt, an error raised while one was being
    raised (numba's SystemError), or any error while the interrupt flag is set."""
    return _FLAG.is_set() or caused_by(exc, KeyboardInterrupt) is not None


def reraise(exc: BaseException) -> None:
    """Raise ``KeyboardInterrupt`` when :func:`is_interrupt` says ``exc`` is one."""
    if is_interrupt(exc):
        raise KeyboardInterrupt from None


def _handler(signum: int, frame: Any) -> None:
    if _FLAG.is_set():
        return  # already stopping: one message, no traceback from a second signal
    _FLAG.set()
    raise KeyboardInterrupt


def _flag_only(signum: int, frame: Any) -> None:
    _FLAG.set()


@contextmanager
def deferred() -> Iterator[None]:
    """Inside, SIGINT and SIGTERM only set the flag, and the caller raises with :func:`check`
    at points of its own choosing. For a loop that waits on locks (a process pool's futures):
    a ``KeyboardInterrupt`` raised between a lock's acquisition and its ``with`` block can
    leave the lock held, and the pool's own thread, which needs it, then never ends. Does nothing
    unless :func:`signals` is active in this (the main) thread."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not _handler):
        yield
        return
    old = {s: signal.signal(s, _flag_only) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _quiet_dropped_interrupt(default: Any) -> Any:
    """An unraisable-exception hook that says nothing about an interrupt this module raised
    and Python had to drop (the flag carries it on); everything else goes to ``default``."""
    def hook(unraisable: Any) -> None:
        if _FLAG.is_set() and isinstance(unraisable.exc_value, KeyboardInterrupt):
            return
        default(unraisable)
    return hook


@contextmanager
def signals() -> Iterator[None]:
    """SIGINT and SIGTERM stop the run (see the module docstring); the flag is cleared on
    entry and exit. Outside the main thread (no signals there) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _FLAG.clear()
    old = {s: signal.signal(s, _handler) for s in (signal.SIGINT, signal.SIGTERM)}
    old_hook = sys.unraisablehook
    sys.unraisablehook = _quiet_dropped_interrupt(old_hook)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        sys.unraisablehook = old_hook
        _FLAG.clear()


__all__ = ["caused_by", "check", "deferred", "is_interrupt", "pending", "reraise", "signals"]
