"""The A1-RD / A1-RC baselines: observation, actions, network, reward, env, training, weights."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from navkit.learning.a1 import (
    RD_ACTIONS,
    A1ObservationConfig,
    A1Reward,
    A1RewardConfig,
    a1_observation,
    command_of,
    path_waypoints,
    scan_sectors,
)

FOV = math.radians(270.0)


def _scan(n: int = 1080, value: float = 5.0) -> tuple[np.ndarray, float, float]:
    """Ranges of a 270 deg scan of ``n`` beams (all ``value``), angle_min, increment."""
    return np.full(n, value), -0.5 * FOV, FOV / (n - 1)


def _sector(bearing_deg: float) -> int:
    return int((bearing_deg + 180.0) // 4.0)


# --------------------------------------------------------------------------- observation


def test_sectors_cover_the_circle_and_the_uncovered_rear_reads_as_range_cap():
    cfg = A1ObservationConfig()
    ranges, a0, inc = _scan()
    ranges[np.argmin(np.abs(a0 + inc * np.arange(1080) - math.radians(10.0)))] = 1.2
    out = scan_sectors(ranges, a0, inc, cfg)
    assert out.shape == (90,)
    assert out[_sector(10.0)] == pytest.approx(1.2 / 6.0)  # the minimum of its beams
    rear = [i for i in range(90) if not -136.0 < -180.0 + 4 * i + 2 < 136.0]
    assert rear == list(range(11)) + list(range(79, 90))  # 22 sectors without a beam
    assert np.all(out[rear] == 1.0)
    covered = [i for i in range(90) if i not in rear and i != _sector(10.0)]
    assert np.allclose(out[covered], 5.0 / 6.0)  # the partly covered 11 and 78 included


def test_missing_returns_and_far_ranges_read_as_range_cap_and_touching_as_zero():
    cfg = A1ObservationConfig()
    ranges, a0, inc = _scan(value=np.inf)
    ranges[:5] = np.nan
    assert np.all(scan_sectors(ranges, a0, inc, cfg) == 1.0)
    ranges[:] = 25.0
    assert np.all(scan_sectors(ranges, a0, inc, cfg) == 1.0)
    ranges[:] = 0.0
    out = scan_sectors(ranges, a0, inc, cfg)
    assert np.all(out[11:79] == 0.0) and out[0] == 1.0


def test_a360_deg_scan_fills_every_sector():
    n = 720
    ranges = np.linspace(0.5, 5.5, n)
    inc = 2 * math.pi / n
    out = scan_sectors(ranges, -math.pi + inc / 2, inc, A1ObservationConfig())
    # 8 beams a sector, ranges increasing: each sector's minimum is its first beam
    assert np.allclose(out, ranges[::8] / 6.0)


def test_waypoints_every_metre_of_path_beyond_the_robot_then_the_path_end():
    cfg = A1ObservationConfig()
    path = np.stack([np.linspace(-2.3, 2.7, 51), np.zeros(51)], axis=1)  # robot at s = 2.3
    wps, first = path_waypoints(path, np.array([2.7, 0.0]), cfg)
    assert first == 3
    assert np.allclose(wps[:, 0], [0.7, 1.7, 2.7, 2.7, 2.7, 2.7, 2.7, 2.7])
    assert np.allclose(wps[:, 1], 0.0)
    wps, first = path_waypoints(np.zeros((0, 2)), np.array([3.0, -1.0]), cfg)
    assert first == 0 and np.allclose(wps, [[3.0, -1.0]] * 8)


def test_observation_vector(observation):
    obs = observation(pose=(0.0, 0.0, math.pi / 2), goal=(0.0, 4.0),
                      segments=np.array([[-5.0, 1.5, 5.0, 1.5]]))
    x = a1_observation(obs)
    assert x.shape == (106,) and x.dtype == np.float32
    assert np.all(x >= -1.0) and np.all(x <= 1.0)
    assert x[_sector(0.0)] == pytest.approx(1.5 / 6.0, abs=0.01)  # the wall ahead
    wp = x[90:].reshape(8, 2) * 8.0  # the path runs straight ahead in the robot frame
    assert np.allclose(wp[:4, 0], [1.0, 2.0, 3.0, 4.0], atol=0.05)
    assert np.allclose(wp[4:, 0], 4.0, atol=0.05) and np.allclose(wp[:, 1], 0.0, atol=0.05)


# --------------------------------------------------------------------------- actions


def test_discrete_actions_are_the_references_table():
    assert [command_of("a1-rd", i) for i in range(6)] == [
        (0.0, -1.2), (0.8, 0.0), (0.0, 1.2), (0.8, 0.6), (0.8, -0.6), (0.0, 0.0)]
    with pytest.raises(ValueError, match="0..5"):
        command_of("a1-rd", 6)


def test_a_teachers_command_becomes_the_nearest_a1_action():
    from navkit.learning.a1 import action_of

    assert action_of("a1-rd", 0.45, 0.05, 0.5, 2.0) == 1      # straight
    assert action_of("a1-rd", 0.4, 0.7, 0.5, 2.0) == 3        # arc left (0.5, 0.6)
    assert action_of("a1-rd", 0.0, -1.5, 0.5, 2.0) == 0       # turn right
    assert action_of("a1-rd", 0.02, 0.0, 0.5, 2.0) == 5       # stop
    a = action_of("a1-rc", 0.25, 0.9, 0.5, 2.0)
    assert np.allclose(a, [0.0, 1.0]) and command_of("a1-rc", a) == (0.25, 0.5)


def test_continuous_actions_map_onto_the_rc_limits():
    assert command_of("a1-rc", [-1.0, -1.0]) == (0.0, -0.5)
    assert command_of("a1-rc", [1.0, 1.0]) == (0.5, 0.5)
    assert command_of("a1-rc", [0.0, 0.5]) == (0.25, 0.25)
    assert command_of("a1-rc", [3.0, -7.0]) == (0.5, -0.5)  # clipped to the action space
    with pytest.raises(ValueError, match="unknown A1 kind"):
        command_of("a1-xx", 0)


# --------------------------------------------------------------------------- network

torch = pytest.importorskip("torch")


@pytest.mark.parametrize(("kind", "width"), [("a1-rd", 6), ("a1-rc", 2)])
def test_network_shapes(kind, width):
    from navkit.learning.a1_networks import A1Network

    net = A1Network(kind).eval()
    x = torch.rand(5, 106)
    out, value = net.act_value(x)
    assert out.shape == (5, width) and value.shape == (5,)
    assert net.encoder.conv(x[:, None, :90]).shape == (5, 64 * 21)  # 90 -> 43 -> 21
    assert net.encoder(x).shape == (5, 128)
    actions = torch.randint(0, 6, (5,)) if kind == "a1-rd" else torch.rand(5, 2)
    logp, entropy = net.log_prob(out, actions)
    assert logp.shape == (5,) and entropy.shape == (5,)
    if kind == "a1-rd":
        assert torch.allclose(logp.exp(), torch.softmax(out, -1)[torch.arange(5), actions])
        assert float(entropy.max().detach()) <= math.log(6) + 1e-6
    actor_ids = {id(p) for p in net.encoder.parameters()}
    assert not actor_ids & {id(p) for p in net.critic_parameters()}  # a critic of its own
    critic = sum(p.numel() for p in net.critic_parameters())
    actor = sum(p.numel() for p in net.parameters()) - critic
    assert (actor, critic) == ({"a1-rd": 386_438, "a1-rc": 385_924}[kind], 385_793)  # the docs


# --------------------------------------------------------------------------- reward


def _straight(observation, x: float, **kw):
    """The robot at (x, 0) heading +x on the straight path (0, 0) -> (10, 0)."""
    path = np.stack([np.linspace(0.0, 10.0, 101), np.zeros(101)], axis=1)
    return observation(pose=(x, 0.0, 0.0), goal=(10.0, 0.0), path=path, dt=0.1, **kw)


def test_waypoint_terms_approach_retreat_and_passing(observation):
    c = A1RewardConfig()
    r = A1Reward()
    r.start(_straight(observation, 0.2, twist=(0.5, 0.0)))
    assert r.step(_straight(observation, 0.25, twist=(0.5, 0.0))).waypoint == pytest.approx(
        c.waypoint_gain * 0.05)
    assert r.step(_straight(observation, 0.2, twist=(0.5, 0.0))).waypoint == pytest.approx(
        -c.waypoint_retreat_gain * 0.05)
    assert r.step(_straight(observation, 1.05, twist=(0.5, 0.0))).waypoint == c.waypoint_bonus
    # a jump of the waypoint distance beyond 4 steps at top speed (0.2 m) is not rewarded
    r.step(_straight(observation, 1.1, twist=(0.5, 0.0)))
    assert r.step(_straight(observation, 1.5, twist=(0.5, 0.0))).waypoint == 0.0


def test_no_waypoint_reward_near_a_wall(observation):
    wall = np.array([[-5.0, 0.45, 15.0, 0.45]])  # 0.45 m from the centre: 0.15 m gap
    r = A1Reward()
    r.start(_straight(observation, 0.2, segments=wall))
    assert r.step(_straight(observation, 0.25, segments=wall)).waypoint == 0.0


def test_pedestrian_penalty_and_its_waiver_after_waiting(observation):
    c = A1RewardConfig()
    near = np.array([[1.0, 0.0, 0.0, 0.0]])  # centres 0.8 m apart: bodies 0.15 m apart
    far = np.array([[1.2, 0.0, 0.0, 0.0]])   # bodies 0.55 m apart
    r = A1Reward()
    r.start(_straight(observation, 0.2))
    assert r.step(_straight(observation, 0.2, pedestrians=far + [0.2, 0, 0, 0],
                            twist=(0.5, 0.0))).pedestrian == 0.0
    moving = r.step(_straight(observation, 0.2, pedestrians=near, twist=(0.5, 0.0)))
    assert moving.pedestrian == -c.ped_penalty
    waits = [r.step(_straight(observation, 0.2, pedestrians=near, twist=(0.05, 0.3))).pedestrian
             for _ in range(9)]
    assert waits[:7] == [-c.ped_penalty] * 7 and waits[7:] == [0.0, 0.0]  # 0.8 s of waiting
    assert r.step(_straight(observation, 0.2, pedestrians=near,
                            twist=(0.3, 0.0))).pedestrian == -c.ped_penalty


def test_leg_end_rewards():
    r = A1Reward()
    assert (r.end("success"), r.end("collision"), r.end("timeout"), r.end("error")) == (
        10.0, -15.0, 0.0, 0.0)
    assert not r.started


# --------------------------------------------------------------------------- weights


@pytest.fixture(name="a1_weights")
def a1_weights_fixture(tmp_path):
    def make(kind: str = "a1-rd", seed: int = 0):
        from navkit.learning.a1_networks import A1Network
        from navkit.learning.weight_files import save_policy

        torch.manual_seed(seed)
        path = tmp_path / f"{kind}-cnn1d.pt"
        save_policy(A1Network(kind).eval(), path, kind, A1ObservationConfig())
        return path

    return make


def test_a1_weights_load_and_mismatches_are_refused(a1_weights, tmp_path):
    from navkit.learning.a1_networks import A1Network
    from navkit.learning.weight_files import WeightsError, load_policy

    path = a1_weights("a1-rc")
    model, cfg, info = load_policy(path, kind="a1-rc", network="cnn1d")
    assert isinstance(model, A1Network) and not model.discrete and cfg == A1ObservationConfig()
    assert info["kind"] == "a1-rc" and info["network"] == "cnn1d"
    with pytest.raises(WeightsError, match="'a1-rc' weights, not 'a1-rd'"):
        load_policy(path, kind="a1-rd")
    payload = torch.load(path, weights_only=True)
    payload["kind"] = "a1-rd"  # RC weights (2 outputs) under the RD kind (6)
    torch.save(payload, tmp_path / "swapped.pt")
    with pytest.raises(WeightsError, match="does not fit"):
        load_policy(tmp_path / "swapped.pt")
    payload["network"] = "cpu"
    torch.save(payload, tmp_path / "wrong-net.pt")
    with pytest.raises(WeightsError, match="need the 'cnn1d' network"):
        load_policy(tmp_path / "wrong-net.pt")


class _Payload:
    """Unpickling this class would run code: a weights-only load must refuse the file."""

    def __reduce__(self):
        return (print, ("pwned",))


def test_a_pickled_a1_file_is_refused_without_running_it(tmp_path, capsys):
    from navkit.learning.weight_files import WeightsError
    from navkit.planners.base import get_planner

    bad = tmp_path / "a1-rd-cnn1d.pt"
    torch.save({"format": "navkit.learning/1", "kind": "a1-rd", "network": "cnn1d",
                "state_dict": _Payload()}, bad)
    with pytest.raises(WeightsError, match="corrupt or not a torch file"):
        get_planner("a1-rd")(weights=str(bad))
    assert "pwned" not in capsys.readouterr().out


# --------------------------------------------------------------------------- planners


@pytest.mark.parametrize("kind", ["a1-rd", "a1-rc"])
def test_planners_pass_the_conformance_check(kind, a1_weights):
    from navkit.planners.base import get_planner
    from navkit.testing import check_planner

    path = str(a1_weights(kind))
    check_planner(get_planner(kind), {"weights": path})
    check_planner(get_planner(kind), {"weights": path, "sample": True})


def test_planner_decides_at_10_hz_and_holds_between(a1_weights, observation):
    from navkit.planners.base import get_planner
    from navkit.robot import TURTLEBOT2

    planner = get_planner("a1-rd")(weights=str(a1_weights("a1-rd")))
    assert planner.control_hz == 10.0
    planner.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    first = planner.act(observation(time=0.0))
    assert first.v in (0.0, 0.5) and (first.v, first.w) in {
        TURTLEBOT2.clip(v, w) for v, w in RD_ACTIONS}
    assert planner.act(observation(time=0.05, pose=(1.0, 2.0, 3.0))) is first  # held
    later = planner.act(observation(time=0.1, pose=(1.0, 2.0, 3.0)))
    assert later is not first and "action" in later.debug.info


def test_rc_planner_mean_and_seeded_samples(a1_weights, observation):
    from navkit.planners.base import get_planner
    from navkit.robot import TURTLEBOT2

    weights = str(a1_weights("a1-rc"))
    obs = observation(time=0.0)
    mean = get_planner("a1-rc")(weights=weights)
    mean.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=0)
    cmd = mean.act(obs)
    assert 0.0 <= cmd.v <= 0.5 and -0.5 <= cmd.w <= 0.5
    draws = []
    for _ in range(2):
        p = get_planner("a1-rc")(weights=weights, sample=True)
        p.reset(TURTLEBOT2, np.array([5.0, 0.0]), seed=3)
        draws.append(p.act(obs))
    assert (draws[0].v, draws[0].w) == (draws[1].v, draws[1].w) != (cmd.v, cmd.w)


# --------------------------------------------------------------------------- env, training


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["navkit/A1RD-v0", "navkit/A1RC-v0"])
def test_env_passes_check_env_and_decides_at_10_hz(env_id, tiny_task):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make(f"navkit.learning.a1_env:{env_id}", **tiny_task).unwrapped
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=4)
    t0 = env.observation_.time
    assert np.array_equal(obs, a1_observation(env.observation_))
    obs, reward, term, trunc, info = env.step(env.action_space.sample())
    if not (term or trunc):
        assert env.observation_.time - t0 == pytest.approx(0.1)
        assert set(info) >= {"r_waypoint", "r_pedestrian", "total"}
        assert reward == info["total"]


@pytest.mark.slow
def test_tiny_a1_training_resumes_and_ships(tmp_path):
    from navkit.learning.pipeline import A1_PPO, ImitationConfig, PipelineConfig, ship, stage_a1
    from navkit.learning.weight_files import load_policy, read_manifest

    imitation = ImitationConfig(select_trials=1, select_goals=1, workers=1)
    small = {"legs_per_trial": 1, "trials_per_iter": 1, "select_every": 1, "batch_size": 64}
    out = tmp_path / "run"
    first = stage_a1(out, "a1-rd", PipelineConfig(imitation=imitation,
                                                  a1_ppo=small | {"total_steps": 1}),
                     command="navkit train a1-rd (test)")
    assert first["iterations"] == 1 and first["config"]["bc_coef"] == A1_PPO["bc_coef"]
    assert first["config"]["lr"] == A1_PPO["lr"] and first["init"] == "scratch"
    (out / "a1-rd" / "summary.json").unlink()  # a larger budget: the stage goes on
    more = stage_a1(out, "a1-rd", PipelineConfig(imitation=imitation,
                                                 a1_ppo=small | {"total_steps":
                                                                 first["steps"] + 1}))
    assert more["iterations"] == 2 and more["steps"] > first["steps"]
    log = [json.loads(x) for x in (out / "a1-rd" / "log.jsonl").read_text().splitlines()]
    its = [r for r in log if r["event"] == "iteration"]
    assert [r["iteration"] for r in its] == [0, 1]
    assert all(r["env_steps_per_s"] > 0 and r["bc_loss"] > 0.0 for r in its)
    assert its[1]["bc_coef"] < its[0]["bc_coef"] == A1_PPO["bc_coef"]  # it decays
    assert [r["steps"] for r in log if r["event"] == "select"] == [r["steps"] for r in its]
    shipped = ship(out, ("a1-rd",), dest=tmp_path / "weights")
    assert [p.name for p in shipped] == ["a1-rd-cnn1d.pt"]
    entry = read_manifest(tmp_path / "weights")["files"]["a1-rd-cnn1d.pt"]
    assert entry["steps"]["ppo_env_steps_total"] == more["steps"]
    assert entry["init"] == "scratch" and entry["network"] == "cnn1d"
    model, _, _ = load_policy(shipped[0], kind="a1-rd")
    assert model.discrete


def test_training_curves_of_an_a1_only_folder_count_from_zero(tmp_path):
    from navkit.report.training import training_curves

    (tmp_path / "a1-rc").mkdir()
    lines = [{"event": "iteration", "steps": 400 * k, "success": 0.1 * k, "collision": 0.5,
              "return_per_leg": -5.0 + k, "speed_mps": 0.3} for k in (1, 2)]
    lines.append({"event": "select", "steps": 800, "success": 0.2, "collision_pedestrian": 0.3,
                  "collision_static": 0.1, "speed_mps": 0.35})
    (tmp_path / "a1-rc" / "log.jsonl").write_text("\n".join(map(json.dumps, lines)) + "\n")
    c = training_curves(tmp_path)
    assert c["a1-rc rollouts"]["return"] == [(400.0, -4.0), (800.0, -3.0)]
    assert c["a1-rc selection"]["success"] == [(800.0, 0.2)]


def test_every_paper_method_has_a_planner_that_builds_with_its_defaults():
    """navkit reproduce lays out the paper's six methods: each maps to a registered planner
    that constructs with its defaults (the learned ones from their shipped weights)."""
    from navkit.eval.paper import METHOD_NAMES
    from navkit.planners.base import get_planner

    assert set(METHOD_NAMES) == {"DWA", "CNN", "A1-RD", "A1-RC", "DRL", "DRL-VO"}
    for name in METHOD_NAMES.values():
        get_planner(name)().close()


def test_the_densities_table_carries_the_a1_rows_beside_the_papers():
    from navkit.report.reproduce import comparison_table

    ours = [{"planner": k, "world": "lobby", "peds": 35, "success_rate": 0.5,
             "success_ci_low": 0.4, "success_ci_high": 0.6, "avg_time_s": 20.0,
             "avg_length_m": 6.0, "avg_speed_mps": 0.3} for k in ("a1-rd", "a1-rc")]
    table = comparison_table(ours, "densities")
    head = table.splitlines()[0]
    assert "a1-rd (navkit)" in head and "A1-RD (paper)" in head and "A1-RC (paper)" in head
    row = next(line for line in table.splitlines() if line.startswith("| lobby | 35 |"))
    assert "0.50 [0.40, 0.60]" in row and "0.86" in row and "0.77" in row  # the paper's


def test_a_rollout_trial_that_fails_before_any_decision_gives_empty_arrays(
        a1_weights, tmp_path, monkeypatch):
    """A training trial can fail at its start (a generated floor with no room to place its
    crowd): its rollout file is empty, the iteration goes on."""
    import navkit.eval.protocol as protocol
    from navkit.learning import rollouts
    from navkit.learning.imitation import TrialSpec

    monkeypatch.setattr(protocol, "run_trial", lambda task, **kw: protocol.TrialResult(
        0, [], 0.0, "trial failed: ValueError: crowd: no free place"))
    out = tmp_path / "r.npz"
    res = rollouts.run_rollout_trial((str(a1_weights("a1-rd")), TrialSpec("lobby", 2, 1, 5),
                                      "a1-rd", str(out), 0.0, "mht"))
    data = np.load(out)
    assert res["steps"] == 0 and res["error"].startswith("trial failed")
    assert data["obs"].shape == (0, 106) and data["taken"].shape == (0,)
    assert data["label"].shape == (0,) and data["reward"].shape == (0,)


@pytest.mark.parametrize("kind", ["a1-rc", "drlvo"])
def test_a_rollout_trial_whose_world_cannot_be_built_is_an_empty_trial(
        kind, a1_weights, weights_file, tmp_path, monkeypatch):
    from navkit.learning import rollouts
    from navkit.learning.imitation import TrialSpec

    def broken(spec):
        raise ValueError("high - low < 0")

    monkeypatch.setattr(rollouts, "trial_task", broken)
    weights = a1_weights(kind) if kind == "a1-rc" else weights_file("drlvo", "cpu")
    res = rollouts.run_rollout_trial((str(weights), TrialSpec("office-7", 20, 10, 5), kind,
                                      str(tmp_path / "r.npz"), 0.0, "mht"))
    assert res["steps"] == 0 and res["legs"] == []
    assert res["error"] == "world 'office-7' cannot be built: high - low < 0"
    assert np.load(tmp_path / "r.npz")["reward"].shape == (0,)
