"""What a trial starts from: its task, its seeds and its planner class.

A :class:`TrialTask` is the unit of work of the executors (one trial of one configuration);
:func:`trial_seed` and :func:`leg_seed` give the paired design of :mod:`navkit.eval.protocol`
(every planner meets the same crowd and sensor randomness); :func:`resolve_planner` finds the
planner class in the registry, the built-ins loaded first."""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass

import numpy as np

from navkit.eval import limits
from navkit.eval.config import EvalConfig
from navkit.sim.seeding import named_stream


@dataclass(frozen=True)
class TrialTask:
    """The unit of work of the executors: one trial of one configuration.

    ``scenario_json`` carries the world's full content so that a remote worker needs no files.
    """

    config: EvalConfig
    scenario_json: str
    trial: int
    planner_source: str | None = None  # module:Class, for workers that lack the name
    limits: limits.WallLimits | None = None  # wall-clock limits (None: the defaults)

    @property
    def key(self) -> tuple[str, int]:
        return self.config.run_id, self.trial


def trial_seed(seed: int, trial: int) -> np.random.SeedSequence:
    """The seed sequence of trial ``trial``: the ``trial``-th child of ``SeedSequence(seed)``
    (what ``SeedSequence(seed).spawn`` would give), built directly so that it depends on
    nothing but ``(seed, trial)``."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(trial),))


def leg_seed(seq: np.random.SeedSequence, leg: int) -> int:
    """The planner's seed for leg ``leg`` of the trial with sequence ``seq``."""
    return int(named_stream(seq, f"planner/leg-{leg}").integers(0, 2**31 - 1))


_BUILTINS_LOADED = False


def load_builtin_planners() -> None:
    """Import every module of :mod:`navkit.planners` so that the built-ins are registered.

    (The planner registry fills on import; a module that fails to import is skipped here and
    reported when that planner is asked for.)
    """
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    import navkit.planners as pkg

    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.startswith("_") or info.name in ("base", "observation", "common"):
            continue
        try:
            importlib.import_module(f"navkit.planners.{info.name}")
        except Exception:  # noqa: BLE001 - a broken optional planner must not break the rest
            pass
    _BUILTINS_LOADED = True


def resolve_planner(name: str, source: str | None = None):
    """The planner class for a name, entry point or ``module:Class``; ``source``
    (``module:Class``) is the fallback for a name registered only in the parent process (a
    planner class defined in a user's module and registered by importing it)."""
    from navkit.planners.base import PlannerNotFoundError, get_planner

    load_builtin_planners()
    try:
        return get_planner(name)
    except PlannerNotFoundError:
        if source is None or source.startswith("__main__:"):
            raise
        return get_planner(source)


def planner_source(cls: type) -> str:
    """``module:Class`` of a planner class."""
    return f"{cls.__module__}:{cls.__qualname__}"


__all__ = ["TrialTask", "leg_seed", "load_builtin_planners", "planner_source", "resolve_planner",
           "trial_seed"]
