"""The learned planners: conformance, registration, deterministic and sampled actions, the
safety module, and loading the shipped weights."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from navkit.learning.policies import (  # noqa: E402
    CNNPlanner,
    DRLPlanner,
    DRLVOPlanner,
)
from navkit.learning.weight_files import (  # noqa: E402
    DEFAULT_NETWORK,
    WeightsError,
    default_weights,
)
from navkit.planners.base import get_planner  # noqa: E402
from navkit.robot import TURTLEBOT2  # noqa: E402
from navkit.testing import check_planner  # noqa: E402


@pytest.mark.parametrize("cls", [DRLVOPlanner, DRLPlanner, CNNPlanner])
def test_conformance(cls, weights_file):
    path = weights_file(cls.kind, critic=cls.kind != "cnn")
    check_planner(cls, {"weights": str(path)})
    check_planner(cls, {"weights": str(path), "sample": True, "safety": True})


def test_registered_names():
    assert get_planner("drlvo") is DRLVOPlanner
    assert get_planner("drl") is DRLPlanner
    assert get_planner("cnn") is CNNPlanner
    import navkit.learning.expert  # noqa: F401  (registers on import)

    assert get_planner("expert").__name__ == "ExpertPlanner"


def test_mean_action_maps_to_the_command(weights_file, observation):
    planner = DRLVOPlanner(weights=str(weights_file()))
    obs = observation()
    planner.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = planner.act(obs)
    a = cmd.debug.sample
    assert cmd.v == pytest.approx((a[0] + 1) * 0.25, abs=1e-9)
    assert cmd.w == pytest.approx(2 * a[1], abs=1e-9)
    # deterministic: the same observation gives the same command
    assert planner.act(obs).v == cmd.v


def test_sampling_is_seeded_and_differs_from_the_mean(weights_file, observation):
    path = str(weights_file())
    obs = observation()
    mean = DRLVOPlanner(weights=path)
    mean.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    a = [DRLVOPlanner(weights=path, sample=True) for _ in range(2)]
    for p in a:
        p.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=7)
    c0, c1 = a[0].act(obs), a[1].act(obs)
    assert (c0.v, c0.w) == (c1.v, c1.w)
    assert (c0.v, c0.w) != (mean.act(obs).v, mean.act(obs).w)


def test_safety_module_fires_and_is_reported(weights_file, observation):
    wall = np.array([[0.35, -2.0, 0.35, 2.0]])  # 0.35 m ahead
    obs = observation(segments=wall)
    off = DRLVOPlanner(weights=str(weights_file()))
    off.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    assert off.act(obs).debug.fallback is None  # off by default
    on = DRLVOPlanner(weights=str(weights_file()), safety=True)
    on.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = on.act(obs)
    assert (cmd.v, cmd.w) == (0.0, 0.7)
    assert "safety module" in cmd.debug.fallback
    # nothing near: the policy's own command
    assert on.act(observation()).debug.fallback is None


def test_goal_stop(weights_file, observation):
    p = DRLVOPlanner(weights=str(weights_file()), goal_stop_distance=0.9)
    p.reset(TURTLEBOT2, np.array([0.5, 0.0]), seed=0)
    cmd = p.act(observation(goal=(0.5, 0.0)))
    assert (cmd.v, cmd.w) == (0.0, 0.0) and "goal" in cmd.debug.fallback


def test_paper_network_needs_its_own_weights(weights_file):
    """The weights are verified when the planner is constructed, before any decision."""
    if not default_weights("drlvo", "paper").exists():
        with pytest.raises(WeightsError, match="ships 'drlvo' weights for the networks "
                                               "'compact', 'cpu', 'cpu-set' only"):
            DRLVOPlanner(network="paper")
    compact = weights_file("drlvo", "compact")
    with pytest.raises(WeightsError, match="holds a 'compact' network, but the 'paper'"):
        DRLVOPlanner(network="paper", weights=str(compact))


@pytest.mark.parametrize("cls", [DRLVOPlanner, DRLPlanner, CNNPlanner])
def test_shipped_weights_drive(cls, observation):
    if not default_weights(cls.kind, DEFAULT_NETWORK).exists():
        pytest.skip(f"no shipped {cls.kind} weights yet")
    p = cls()
    p.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = p.act(observation())
    assert math.isfinite(cmd.v) and math.isfinite(cmd.w)
    assert 0.0 <= cmd.v <= TURTLEBOT2.v_max


def test_action_keeps_the_training_robots_scale_on_another_robot(weights_file, observation):
    from navkit.robot import JACKAL

    planner = DRLVOPlanner(weights=str(weights_file()))
    planner.reset(JACKAL, np.array([5.0, 0.0]), seed=0)
    cmd = planner.act(observation(robot=JACKAL))
    a = cmd.debug.sample
    # the Turtlebot2's 0.5 m/s and 2 rad/s, not the Jackal's 2 m/s and 3.14 rad/s
    assert cmd.v == pytest.approx((a[0] + 1) * 0.25, abs=1e-9)
    assert cmd.w == pytest.approx(2 * a[1], abs=1e-9)


def test_barn_option_switches_speed_and_hides_pedestrians(weights_file, observation):
    from navkit.robot import JACKAL

    planner = DRLVOPlanner(weights=str(weights_file()), barn=True)
    planner.reset(JACKAL, np.array([5.0, 0.0]), seed=0)
    assert planner.features_.fov == "full" and planner.features_.lookahead == 1.0
    assert planner.features_.subgoal_margin == 0.0  # BARN's narrow gaps: no sub-goal margin
    clear = observation(robot=JACKAL)
    near = observation(robot=JACKAL, segments=np.array([[1.5, -2.0, 1.5, 2.0]]))  # 1.5 m ahead
    side = observation(robot=JACKAL, segments=np.array([[-2.0, 1.2, 3.0, 1.2]]))  # beside
    assert planner.speed_scale(clear) == 2.0
    assert planner.speed_scale(near) == 0.5
    assert planner.speed_scale(side) == 2.0  # >= 2.4 m within +-30 deg
    cmd = planner.act(near)
    assert cmd.v == pytest.approx((cmd.debug.sample[0] + 1) * 0.25, abs=1e-9)
    # pedestrian grids are zero and the sub-goal is taken 1 m ahead
    crowd = observation(robot=JACKAL, pedestrians=np.array([[2.0, 0.5, -1.0, 0.0]]))
    view = planner._barn_view(crowd)
    assert len(view.tracks) == 0
    assert np.hypot(*view.subgoal) == pytest.approx(1.0, abs=0.05)


def test_the_visible_subgoal_margin_reaches_the_features(weights_file):
    """The planners deploy the visible sub-goal with a 0.2 m margin, a parameter."""
    crowd = DRLVOPlanner(weights=str(weights_file()))
    crowd.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    assert crowd.features_.subgoal == "visible" and crowd.features_.subgoal_margin == 0.2
    tight = DRLVOPlanner(weights=str(weights_file()), subgoal_margin=0.05)
    tight.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    assert tight.features_.subgoal_margin == 0.05


def test_bfloat16_precision_is_close_to_float32(weights_file, observation):
    path = str(weights_file())
    obs = observation(pedestrians=np.array([[2.0, 0.5, -1.0, 0.0]]))
    full = DRLVOPlanner(weights=path)
    half = DRLVOPlanner(weights=path, precision="bfloat16")
    for p in (full, half):
        p.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    a, b = full.act(obs), half.act(obs)
    assert abs(a.v - b.v) < 0.02 and abs(a.w - b.w) < 0.05
    assert half.act(obs).v == b.v  # deterministic too


def test_bfloat16_without_fusing(weights_file, observation):
    p = DRLVOPlanner(weights=str(weights_file()), precision="bfloat16", fuse=False)
    p.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = p.act(observation())
    assert math.isfinite(cmd.v) and math.isfinite(cmd.w)
