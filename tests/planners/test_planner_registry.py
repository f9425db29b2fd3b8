"""Registry, planner construction and parameter parsing."""

from __future__ import annotations

from importlib import metadata

import pytest
from pydantic import Field

import navkit.planners.base as base
from navkit.planners import (
    Command,
    DWAPlanner,
    MPCPlanner,
    Planner,
    PlannerNotFoundError,
    PlannerParams,
    PlannerParamsError,
    VOPlanner,
    available_planners,
    get_planner,
    parse_params,
)

BUILT_IN_NAMES = {"pure-pursuit", "dwa", "vo", "rvo", "orca", "mpc", "sfm", "rpp", "mppi", "teb"}


class ModulePlanner(Planner):
    """A planner found by module path only (no name)."""

    def act(self, obs):
        return Command(0.0, 0.0)


NOT_A_PLANNER = 42


def test_builtins_are_registered_on_import() -> None:
    names = {p["name"] for p in available_planners()}
    assert BUILT_IN_NAMES <= names
    for name in BUILT_IN_NAMES:
        assert get_planner(name).name == name


def test_available_planners_describe_params_with_units() -> None:
    for info in available_planners():
        if info["name"] not in BUILT_IN_NAMES:
            continue
        assert info["description"] and info["paper"] and ":" in info["source"]
        props = info["params"]["properties"]
        assert props, info["name"]
        for key, schema in props.items():
            assert "[" in schema["description"], (info["name"], key)


def test_unknown_name_suggests_the_closest() -> None:
    with pytest.raises(PlannerNotFoundError,
                       match=r"^planner 'dwaa' not found\. Did you mean 'dwa'\? Available: "
                             r".*mpc.*; or give package\.module:Class$"):
        get_planner("dwaa")


def test_unknown_name_without_a_close_match_lists_the_names() -> None:
    with pytest.raises(PlannerNotFoundError, match=r"^planner 'zzzzzz' not found\. Available:"):
        get_planner("zzzzzz")


def test_module_class_paths() -> None:
    assert get_planner("navkit.planners.dwa:DWAPlanner") is DWAPlanner
    assert get_planner(f"{__name__}:ModulePlanner") is ModulePlanner
    with pytest.raises(PlannerNotFoundError, match="cannot import module 'no_such_module_x'"):
        get_planner("no_such_module_x:Thing")
    with pytest.raises(PlannerNotFoundError, match="has no attribute 'Missing'"):
        get_planner(f"{__name__}:Missing")
    with pytest.raises(PlannerNotFoundError, match="not a navkit Planner subclass"):
        get_planner(f"{__name__}:NOT_A_PLANNER")


def test_entry_points_are_found_and_listed(monkeypatch: pytest.MonkeyPatch) -> None:
    eps = [metadata.EntryPoint("third-party-vo", "navkit.planners.vo:VOPlanner",
                               base.ENTRY_POINT_GROUP),
           metadata.EntryPoint("broken", "no_such_module_x:Planner", base.ENTRY_POINT_GROUP)]
    monkeypatch.setattr(base.metadata, "entry_points", lambda group: eps)
    assert get_planner("third-party-vo") is VOPlanner
    with pytest.raises(PlannerNotFoundError, match="'broken': entry point "
                                                   "'no_such_module_x:Planner' failed to load"):
        get_planner("broken")
    listed = {p["name"]: p for p in available_planners()}
    assert listed["third-party-vo"]["source"] == "navkit.planners.vo:VOPlanner"
    assert listed["broken"]["description"].startswith("failed to load")
    with pytest.raises(PlannerNotFoundError, match="Did you mean 'third-party-vo'"):
        get_planner("third-party-v")


def test_construction_from_keywords_params_and_mappings() -> None:
    assert DWAPlanner(sim_time=1.5).params.sim_time == 1.5
    params = DWAPlanner.Params(sim_time=2.0)
    assert DWAPlanner(params).params is not None
    assert DWAPlanner(params).params.sim_time == 2.0
    assert DWAPlanner(params, vx_samples=3).params.vx_samples == 3
    assert DWAPlanner({"vx_samples": 4}).params.vx_samples == 4
    with pytest.raises(PlannerParamsError, match="expects DWAPlanner.Params"):
        DWAPlanner(VOPlanner.Params())
    with pytest.raises(PlannerParamsError, match=r"unknown parameter 'sim_tim' for planner "
                                                 r"'dwa'\. Did you mean 'sim_time'\?"):
        DWAPlanner(sim_tim=1.0)
    with pytest.raises(PlannerParamsError, match=r"invalid parameters for planner 'dwa': "
                                                 r"sim_time=-1\.0: Input should be greater"):
        DWAPlanner(sim_time=-1.0)
    assert "sim_time=1.5" in repr(DWAPlanner(sim_time=1.5))


def test_params_are_frozen() -> None:
    with pytest.raises(Exception, match="frozen"):
        DWAPlanner().params.sim_time = 3.0  # type: ignore[misc]


def test_parse_params_converts_strings() -> None:
    p = parse_params(MPCPlanner, ["horizon=2.5", "solver=osqp", "max_static=3",
                                  "time_budget_ms=none"])
    assert (p.horizon, p.solver, p.max_static, p.time_budget_ms) == (2.5, "osqp", 3, None)
    p = parse_params(MPCPlanner, ["horizon = 3"], base={"horizon": 1.0, "step": 0.2})
    assert (p.horizon, p.step) == (3.0, 0.2)


def test_parse_params_errors() -> None:
    with pytest.raises(PlannerParamsError,
                       match=r"unknown parameter 'horizn' for planner 'mpc'\. Did you mean "
                             r"'horizon'\? Valid parameters: .*horizon, step, solver"):
        parse_params(MPCPlanner, ["horizn=2"])
    with pytest.raises(PlannerParamsError, match="expected key=value for a planner parameter, "
                                                 "got 'horizon'"):
        parse_params(MPCPlanner, ["horizon"])
    with pytest.raises(PlannerParamsError, match="planner parameter 'horizon' given twice"):
        parse_params(MPCPlanner, ["horizon=1", "horizon=2"])
    with pytest.raises(PlannerParamsError, match=r"solver='cplex': Input should be 'ipopt' or "
                                                 r"'osqp'"):
        parse_params(MPCPlanner, ["solver=cplex"])
    with pytest.raises(PlannerParamsError, match="horizon='abc'"):
        parse_params(MPCPlanner, ["horizon=abc"])


def test_registration_rules() -> None:
    with pytest.raises(ValueError, match="planner name 'dwa' is already registered by "
                                         "navkit.planners.dwa:DWAPlanner"):
        class Dup(Planner, name="dwa"):
            def act(self, obs):
                return Command(0.0, 0.0)
    with pytest.raises(ValueError, match="must be lower case"):
        class Bad(Planner, name="Bad Name"):
            pass
    with pytest.raises(TypeError, match="needs a description with its unit; missing for gain"):
        class Undocumented(PlannerParams):
            gain: float = 1.0
    with pytest.raises(TypeError, match="Params must subclass PlannerParams"):
        class WrongParams(Planner):
            Params = dict  # type: ignore[assignment]


def test_subclass_without_name_is_not_registered_and_keeps_description() -> None:
    class Tuned(DWAPlanner):
        """A tuned DWA."""

    assert Tuned.name is None
    assert Tuned.description == "A tuned DWA."
    assert Tuned.paper == DWAPlanner.paper
    assert get_planner("dwa") is DWAPlanner


def test_registering_and_reregistering_the_same_class() -> None:
    def define():
        class Demo(Planner, name="test-registry-demo", description="demo", paper="none"):
            class Params(PlannerParams):
                gain: float = Field(1.0, description="a gain [-]")

            def act(self, obs):
                return Command(0.0, 0.0)
        return Demo

    first = define()
    assert get_planner("test-registry-demo") is first
    second = define()  # the same module and qualified name: a reload replaces it
    assert get_planner("test-registry-demo") is second
    assert second.description == "demo" and second.paper == "none"
