"""The planner interface: ``Command``, ``PlannerParams``, ``Planner`` and the planner registry.

A planner turns one :class:`~navkit.contract.Observation` (robot frame) into one
:class:`~navkit.contract.Command` (v [m/s], w [rad/s]). Hyperparameters live in a nested
pydantic ``Params`` model (one declaration gives default, validation, description with units,
JSON schema and the YAML / ``-P key=value`` key); episode state is created in
:meth:`Planner.reset` and named with a trailing underscore (``self.history_``).

Registration is a class keyword::

    class Mine(Planner, name="mine", paper="Doe 2024"):
        class Params(PlannerParams):
            horizon: float = Field(2.0, gt=0, description="lookahead [s]")

        def act(self, obs: Observation) -> Command: ...

:func:`get_planner` resolves a built-in name, a third-party name published in the entry-point
group ``navkit.planners``, or ``package.module:Class``.
"""

from __future__ import annotations

import difflib
import importlib
import os
import re
import sys
from collections.abc import Mapping, Sequence
from importlib import metadata
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

# Command and CommandDebug are defined in navkit.contract; they stay importable from here
# (re-exported in __all__) because planners written against the documentation import them
# from navkit.planners.base.
from navkit.contract import Command, CommandDebug, Observation, RobotSpec

ENTRY_POINT_GROUP = "navkit.planners"
_NAME_RE = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")


class PlannerParams(BaseModel):
    """Base of every planner's ``Params``: frozen, unknown keys rejected.

    Every field must carry a ``description`` that states its unit (``[m]``, ``[s]``, ``[-]``).
    Numbers must be finite (``-P sim_time=inf`` is refused, not stored as null).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        missing = [n for n, f in cls.model_fields.items() if not f.description]
        if missing:
            raise TypeError(f"{cls.__qualname__}: every parameter needs a description with its "
                            f"unit; missing for {', '.join(missing)}")


class PlannerParamsError(ValueError):
    """Parameters that a planner's ``Params`` does not accept (unknown key, bad value)."""


class PlannerNotFoundError(LookupError):
    """No planner of that name, entry point or ``module:Class`` path."""


_REGISTRY: dict[str, type[Planner]] = {}


class Planner:
    """Base class of every local planner.

    Subclass with the class keywords ``name`` (registry key, lower case), ``description``
    (one line; default the docstring's first line, else the parent's) and ``paper`` (the
    source to cite; default the parent's), nest a
    ``Params`` model, and implement :meth:`act`; override :meth:`reset` (calling
    ``super().reset(...)``) to create episode state, and :meth:`close` to release resources.

    Construct with keywords (``DWAPlanner(sim_time=1.5)``) or a ``Params`` instance / mapping
    (``DWAPlanner(params)``); keywords override the given params.
    """

    name: ClassVar[str | None] = None
    description: ClassVar[str] = ""
    paper: ClassVar[str] = ""
    Params: ClassVar[type[PlannerParams]] = PlannerParams

    def __init_subclass__(cls, *, name: str | None = None, description: str | None = None,
                          paper: str | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not (isinstance(cls.Params, type) and issubclass(cls.Params, PlannerParams)):
            raise TypeError(f"{cls.__qualname__}.Params must subclass PlannerParams")
        cls.name = name
        doc = (cls.__doc__ or "").strip().splitlines()  # a class's own docstring only
        if description is not None or doc:
            cls.description = description if description is not None else doc[0]
        if paper is not None:
            cls.paper = paper
        if name is not None:
            _register(cls, name)

    def __init__(self, params: PlannerParams | Mapping[str, Any] | None = None, /,
                 **overrides: Any) -> None:
        if isinstance(params, PlannerParams) and not isinstance(params, self.Params):
            raise PlannerParamsError(f"{type(self).__qualname__} expects "
                                     f"{self.Params.__qualname__}, got "
                                     f"{type(params).__qualname__}")
        base = params.model_dump() if isinstance(params, PlannerParams) else dict(params or {})
        self.params = validate_params(type(self), {**base, **overrides})

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        """Start an episode: the robot's limits, the goal (2,) in the map frame [m], a seed.

        Sets ``robot_``, ``goal_`` and ``rng_`` (a numpy Generator from ``seed``).
        """
        goal = np.array(goal, dtype=float)
        if goal.shape != (2,):
            raise ValueError(f"goal must have shape (2,) [m], got {goal.shape}")
        goal.setflags(write=False)
        self.robot_ = robot
        self.goal_ = goal
        self.rng_ = np.random.default_rng(seed)

    def act(self, obs: Observation) -> Command:
        """The command for this observation; within ``obs.robot``'s velocity limits."""
        raise NotImplementedError(f"{type(self).__qualname__} must implement act()")

    def close(self) -> None:
        """Release resources (solvers, processes); the default does nothing."""

    def data_digest(self) -> dict[str, str]:
        """Digests of what the planner's behaviour depends on besides its parameters (a
        weight file's sha256, say): part of a stored run's identity, so that new data never
        reuses results computed with the old. The default: nothing."""
        return {}

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.params.model_dump().items()
                   if v != self.Params.model_fields[k].default}
        args = ", ".join(f"{k}={v!r}" for k, v in changed.items())
        return f"{type(self).__qualname__}({args})"


def _register(cls: type[Planner], name: str) -> None:
    if not _NAME_RE.match(name):
        raise ValueError(f"planner name {name!r} must be lower case letters, digits, '-', '_' "
                         "or '.', starting with a letter or digit")
    old = _REGISTRY.get(name)
    if old is not None and (old.__module__, old.__qualname__) != (cls.__module__,
                                                                  cls.__qualname__):
        raise ValueError(f"planner name {name!r} is already registered by "
                         f"{old.__module__}:{old.__qualname__}")
    _REGISTRY[name] = cls


#: Built-ins that live outside this package and register when first asked for, so that
#: importing the planners does not import the learning stack (and the learning stack, which
#: imports the planner interface, does not import itself in a circle).
_DEFERRED_BUILTINS = {
    "a1-rc": "navkit.learning.policies:A1RCPlanner",
    "a1-rd": "navkit.learning.policies:A1RDPlanner",
    "cnn": "navkit.learning.policies:CNNPlanner",
    "drl": "navkit.learning.policies:DRLPlanner",
    "drlvo": "navkit.learning.policies:DRLVOPlanner",
    "expert": "navkit.learning.expert:ExpertPlanner",
}


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _load_path(path: str) -> type[Planner]:
    """``package.module:Class`` (a module in the current directory is found too) or
    ``path/to/file.py:Class``."""
    module_name, _, attr = path.rpartition(":")
    if not module_name:
        module_name, attr = attr, ""
    try:
        if module_name.endswith(".py") or "/" in module_name or os.sep in module_name:
            obj: Any = _import_file(module_name, path)
        else:
            obj = _import_module_here(module_name)
    except ImportError as exc:
        raise PlannerNotFoundError(f"planner {path!r} not found: cannot import module "
                                   f"{module_name!r} ({exc})") from exc
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PlannerNotFoundError(f"planner {path!r} not found: module {module_name!r} "
                                       f"has no attribute {attr!r}")
        obj = getattr(obj, part)
    return _check_planner_class(obj, path)


def _import_module_here(name: str) -> Any:
    """``importlib.import_module``; a module that is not importable from ``sys.path`` is
    looked up in the current directory as well (as ``python -m`` would find it)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        here = os.getcwd()
        if exc.name != name.split(".")[0] or here in sys.path or "" in sys.path:
            raise
    sys.path.insert(0, here)
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(here)


def _import_file(file: str, spec: str) -> Any:
    """The module of a Python file (imported once per file, as module ``<stem>`` unless that
    name is taken by another module)."""
    import importlib.util

    p = os.path.abspath(os.path.expanduser(file))
    if not os.path.isfile(p):
        raise PlannerNotFoundError(f"planner {spec!r} not found: no file {file!r}")
    stem = os.path.splitext(os.path.basename(p))[0]
    for mod in list(sys.modules.values()):
        if getattr(mod, "__file__", None) and os.path.abspath(mod.__file__) == p:
            return mod
    name = stem if stem.isidentifier() and stem not in sys.modules else \
        f"navkit_planner_file_{abs(hash(p)):x}"
    loader_spec = importlib.util.spec_from_file_location(name, p)
    if loader_spec is None or loader_spec.loader is None:
        raise PlannerNotFoundError(f"planner {spec!r}: {file!r} is not a Python file")
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[name] = module
    try:
        loader_spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise PlannerNotFoundError(f"planner {spec!r}: {file!r} failed to import: "
                                   f"{type(exc).__name__}: {exc}") from exc
    return module


def _check_planner_class(obj: Any, origin: str) -> type[Planner]:
    if not (isinstance(obj, type) and issubclass(obj, Planner)):
        raise PlannerNotFoundError(f"{origin!r} is {obj!r}, not a navkit Planner subclass")
    return obj


def get_planner(name_or_path: str) -> type[Planner]:
    """The planner class for a built-in name, an entry-point name, or ``package.module:Class``.

    Raises :class:`PlannerNotFoundError` with a "Did you mean" hint and the available names.
    """
    if ":" in name_or_path:
        return _load_path(name_or_path)
    if name_or_path in _REGISTRY:
        return _REGISTRY[name_or_path]
    if name_or_path in _DEFERRED_BUILTINS:
        return _load_path(_DEFERRED_BUILTINS[name_or_path])
    eps = _entry_points()
    if name_or_path in eps:
        try:
            obj = eps[name_or_path].load()
        except Exception as exc:  # a broken plug-in must not look like a missing one
            raise PlannerNotFoundError(f"planner {name_or_path!r}: entry point "
                                       f"{eps[name_or_path].value!r} failed to load: "
                                       f"{type(exc).__name__}: {exc}") from exc
        return _check_planner_class(obj, eps[name_or_path].value)
    names = sorted(set(_REGISTRY) | set(_DEFERRED_BUILTINS) | set(eps))
    close = difflib.get_close_matches(name_or_path, names, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise PlannerNotFoundError(f"planner {name_or_path!r} not found.{hint} Available: "
                               f"{', '.join(names)}; or give package.module:Class")


def available_planners() -> list[dict[str, Any]]:
    """Every planner that :func:`get_planner` finds by name, sorted by name.

    Each entry: ``name``, ``description``, ``paper``, ``params`` (the JSON schema of its
    ``Params``), ``source`` (``module:Class``). Entry points are loaded to read them; one that
    fails to load is listed with its error as description and an empty schema.
    """
    found: dict[str, dict[str, Any]] = {}
    for name, ep in _entry_points().items():
        if name in _REGISTRY:
            continue
        try:
            cls = _check_planner_class(ep.load(), ep.value)
        except Exception as exc:
            found[name] = {"name": name, "description": f"failed to load: {exc}", "paper": "",
                           "params": {}, "source": ep.value}
            continue
        found[name] = _info(name, cls)
    for name, path in _DEFERRED_BUILTINS.items():
        if name not in _REGISTRY:
            _load_path(path)
    for name, cls in _REGISTRY.items():
        found[name] = _info(name, cls)
    return [found[n] for n in sorted(found)]


def _info(name: str, cls: type[Planner]) -> dict[str, Any]:
    return {"name": name, "description": cls.description, "paper": cls.paper,
            "params": cls.Params.model_json_schema(),
            "source": f"{cls.__module__}:{cls.__qualname__}"}


def _label(cls: type[Planner]) -> str:
    return repr(cls.name) if cls.name else cls.__qualname__


def validate_params(cls: type[Planner], values: Mapping[str, Any]) -> PlannerParams:
    """``cls.Params`` from a mapping; unknown keys and bad values raise PlannerParamsError."""
    fields = cls.Params.model_fields
    unknown = [k for k in values if k not in fields]
    if unknown:
        key = unknown[0]
        close = difflib.get_close_matches(key, list(fields), n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        valid = ", ".join(fields) if fields else "(none)"
        raise PlannerParamsError(f"unknown parameter {key!r} for planner {_label(cls)}.{hint} "
                                 f"Valid parameters: {valid}")
    try:
        return cls.Params.model_validate(dict(values))
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc'])}={err.get('input')!r}: {err['msg']}"
            for err in exc.errors())
        raise PlannerParamsError(f"invalid parameters for planner {_label(cls)}: "
                                 f"{problems}") from exc


def parse_params(cls: type[Planner], assignments: Sequence[str],
                 base: Mapping[str, Any] | None = None) -> PlannerParams:
    """``cls.Params`` from command-line assignments such as ``["horizon=2.5"]`` (``-P``).

    Values stay strings and are converted by the field types (``"2.5"`` to a float, ``"true"``
    to a bool; ``"none"`` / ``"null"`` is None); ``base`` (for example from YAML) is overridden
    by the assignments.
    """
    values: dict[str, Any] = dict(base or {})
    seen: set[str] = set()
    for item in assignments:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise PlannerParamsError(f"expected key=value for a planner parameter, got {item!r}")
        if key in seen:
            raise PlannerParamsError(f"planner parameter {key!r} given twice")
        seen.add(key)
        value = value.strip()
        values[key] = None if value.lower() in ("none", "null") else value
    return validate_params(cls, values)


__all__ = ["ENTRY_POINT_GROUP", "Command", "CommandDebug", "Planner", "PlannerNotFoundError",
           "PlannerParams", "PlannerParamsError", "available_planners", "get_planner",
           "parse_params", "validate_params"]
