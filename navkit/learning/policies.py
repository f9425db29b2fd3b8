"""The learned planners ``drlvo``, ``drl``, ``cnn``, ``a1-rd`` and ``a1-rc``; their weight
files are read and verified by :mod:`navkit.learning.weight_files`.

- ``drlvo``: DRL-VO (Xie & Dames, T-RO 2023), PPO with the full reward, fine-tuned from the CNN;
- ``drl``: the paper's DRL ablation, the same without the velocity-obstacle reward r_d;
- ``cnn``: the supervised CNN baseline (Xie, Xin & Dames, IROS 2021) regressed on the
  expert's demonstrations;
- ``a1-rd``, ``a1-rc``: the raw-data baselines of Guldenring et al. (IROS 2020) as the DRL-VO
  paper ran them: a 1-D CNN on 90 scan sectors and 8 path waypoints, discrete or continuous
  actions, PPO from scratch, 10 Hz decisions (:mod:`navkit.learning.a1`; the planners at the
  end of this module). What follows is about the first three.

Each decision builds the DRL-VO observation from the planner's Observation
(:func:`navkit.learning.features.drlvo_features`), runs the network and maps its action
a in [-1, 1]^2 to ``v = (a0 + 1) / 2 * v_scale``, ``w = a1 * w_scale`` with the training
robot's limits (the Turtlebot2's 0.5 m/s and 2 rad/s, as the original's ``v = (a0 + 1) * 0.25``,
``w = 2 a1``), then clips to the robot's own limits: on another robot the policy keeps the
commands it was trained to give. By default the action is the
policy's mean (deterministic); ``sample=True`` draws from the policy's Gaussian with the
planner's seeded generator, as the original did at inference. Deployment overrides of the
original, both off by default and reported in ``Command.debug.fallback`` when they fire:

- ``safety``: the "safety module": when the newest scan's minimum within +/-45 deg is at most
  ``safety_distance`` = 0.4 m, stop and turn at ``safety_turn`` = 0.7 rad/s;
- ``goal_stop_distance``: stop when the goal is this close (the original: 0.9 m, which
  matched its 0.9 m goal tolerance; navkit's worlds use 0.3 m, so the default 0 disables it).

``barn=True`` is the paper's deployment on the Jackal in the BARN Challenge (T-RO 2023,
Sec. VI-D): the lidar history reads the whole 270 deg scan instead of the front 180 deg (the
same 80 sectors, so the same network), the pedestrian grids are zero, the sub-goal is taken
with a 1 m lookahead (``barn_lookahead``) on the global path, and the speed at a0 = 1
switches between ``barn_fast_speed`` = 2 m/s, when the nearest return within
+/-``barn_sector_deg`` = 30 deg is at least ``barn_clear_distance`` = 2.2 m away, and
``barn_slow_speed`` = 0.5 m/s otherwise.

The weight file is read and verified when a planner is constructed (so a planner that
cannot load its weights fails before the first leg); torch is imported then, not when this
module is imported.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from navkit.learning.a1 import (
    DECISION_HZ,
    A1ObservationConfig,
    a1_observation,
    command_of,
)
from navkit.learning.features import DRLVOFeatures, FeatureConfig, drlvo_features
from navkit.learning.weight_files import (
    DEFAULT_NETWORK,
    WeightsError,
    default_weights,
    load_policy,
    sha256_file,
    shipped_networks,
)
from navkit.planners import Command, CommandDebug, Observation, Planner, PlannerParams
from navkit.robot import RobotSpec


class LearnedParams(PlannerParams):
    """Parameters shared by the learned planners."""

    network: Literal["cpu", "cpu-near", "cpu-set", "compact", "paper"] | None = Field(
        None, description="network variant [-]; None: the weights file's, or 'cpu-set' for "
        "the shipped file. 'cpu' (the CPU-shaped encoder of the "
        "same observation), 'cpu-near' (the same, its lidar convolution also reading each "
        "range's nearness), 'cpu-set' (the pedestrian grids read as a set of points), "
        "'compact' (the original's topology, narrowed) or 'paper' (the "
        "original 2.63 M-parameter network); each needs weights trained with it")
    weights: str | None = Field(None, description="weight file [path]; default: the shipped "
                                "<planner>-<network>.pt")
    sample: bool = Field(False, description="draw actions from the policy's Gaussian "
                         "instead of taking its mean [-]")
    safety: bool = Field(False, description="the original's safety module: stop and turn "
                         "when the nearest front return is too close [-]")
    safety_distance: float = Field(0.4, gt=0, description="safety module trigger distance "
                                   "[m]")
    safety_angle_deg: float = Field(45.0, gt=0, le=180, description="half-width of the "
                                    "safety module's front sector [deg]")
    safety_turn: float = Field(0.7, description="turn rate while the safety module holds "
                               "[rad/s]")
    goal_stop_distance: float = Field(0.0, ge=0, description="stop when the goal is within "
                                      "this distance; 0 disables (the original: 0.9) [m]")
    v_scale: float = Field(0.5, gt=0, description="forward speed at a0 = 1, the training "
                           "robot's top speed (v = (a0 + 1) / 2 * v_scale) [m/s]")
    w_scale: float = Field(2.0, gt=0, description="turn rate at a1 = 1, the training robot's "
                           "limit (w = a1 * w_scale) [rad/s]")
    subgoal: Literal["file", "pursuit", "visible"] = Field(
        "visible", description="the sub-goal the network reads: 'pursuit' (the path's "
        "pursuit point, the paper's), 'visible' (pulled back along the path until the robot "
        "can reach it in a straight line, navkit.learning.features.visible_subgoal) or 'file' "
        "(what the weights were trained with) [-]")
    subgoal_margin: float = Field(0.2, ge=0, le=1.0, description="with the visible "
        "sub-goal: how much farther than the robot's radius from the static map the straight "
        "segment to it keeps; 0 with barn, whose gaps are narrow (docs/learning.md, 'Session "
        "14') [m]")
    barn: bool = Field(False, description="the paper's BARN deployment: full 270 deg lidar "
                       "history, zero pedestrian grids, barn_lookahead sub-goal, speed switch "
                       "[-]")
    barn_policy: Literal["barn", "crowd"] = Field(
        "barn", description="the weights read with barn when no weights are given: 'barn' "
        "the policy also taught in BARN's training worlds (<planner>-barn-<network>.pt, "
        "navkit train barn) where one is shipped, 'crowd' the crowd-trained file as the paper "
        "deployed it [-]")
    barn_lookahead: float = Field(1.0, gt=0, description="sub-goal lookahead with barn [m]")
    barn_fast_speed: float = Field(2.0, gt=0, description="v_scale with barn when the front "
                                   "is clear [m/s]")
    barn_slow_speed: float = Field(0.5, gt=0, description="v_scale with barn otherwise [m/s]")
    barn_clear_distance: float = Field(2.2, gt=0, description="the front counts as clear when "
                                       "its nearest return is at least this far [m]")
    barn_sector_deg: float = Field(30.0, gt=0, le=180, description="half-width of the front "
                                   "sector of the speed switch [deg]")
    threads: int | None = Field(1, ge=1, le=64, description="torch CPU threads set at reset "
                                "(process-wide); None leaves torch's setting [-]")
    fuse: bool = Field(True, description="fold batch norms into convolutions for faster "
                       "inference (same outputs up to rounding) [-]")
    precision: Literal["float32", "bfloat16"] = Field(
        "float32", description="bfloat16: bfloat16 weights, channels-last, traced and frozen "
        "with TorchScript (oneDNN uses AMX / AVX512-BF16 where the CPU has them; the paper "
        "network about 3x faster than float32), actions differ from float32 by about 1e-2 "
        "[-]")


#: loaded weights: (module, its batch-1 inference function, features, manifest info)
_CACHE: dict[tuple[str, str, str, str], tuple[Any, Any, FeatureConfig, dict[str, Any]]] = {}


class _WeightsPlanner(Planner):
    """A planner that runs a weight file of ``kind`` (not registered itself)."""

    kind: str = ""
    #: the network of the shipped file
    default_network: str = DEFAULT_NETWORK

    def __init__(self, params: Any = None, /, **overrides: Any) -> None:
        super().__init__(params, **overrides)
        # the weight file is read and verified now, so that a planner that cannot work fails
        # before its first leg (with one line naming the file), not at every decision
        self.load()

    def load(self) -> Any:
        raise NotImplementedError

    def _weights_path(self) -> Path:
        p = self.params
        return Path(p.weights) if p.weights else default_weights(
            self.kind, p.network or self.default_network)

    def data_digest(self) -> dict[str, str]:
        """The weight file's sha256 (a stored run is tied to the weights it ran)."""
        path = self._weights_path()
        return {"weights_sha256": sha256_file(path)} if path.is_file() else {}

    def _set_threads(self) -> None:
        if self.params.threads is not None:
            import torch

            if torch.get_num_threads() != self.params.threads:
                torch.set_num_threads(self.params.threads)


class _LearnedPlanner(_WeightsPlanner):
    """Common implementation of the three DRL-VO-observation planners (not registered)."""

    Params = LearnedParams

    def load(self) -> tuple[Any, Any, FeatureConfig, dict[str, Any]]:
        """The network (cached per process and file), its batch-1 inference function on a
        decision's features (:func:`~navkit.learning.networks.decision_function` in
        ``precision``), its feature config and file info."""
        p = self.params
        path = self._weights_path()
        if not p.weights and not path.exists():
            raise WeightsError(
                f"weights file {path} not found: navkit ships {self.kind!r} weights for the "
                f"networks {', '.join(map(repr, shipped_networks(self.kind)))} only; train "
                f"the {p.network!r} one with "
                f"`navkit train all --network {p.network}` and pass -P weights=FILE")
        key = (str(path.resolve()), p.network, str(path.stat().st_mtime_ns)
               if path.exists() else "", f"{p.fuse}-{p.precision}")
        if key not in _CACHE:
            model, feats, info = load_policy(path, network=p.network, kind=self.kind)
            # load_policy builds a new module: it can be changed in place
            from navkit.learning.networks import decision_function, fuse_batchnorm

            if p.fuse:
                model = fuse_batchnorm(model)
            _CACHE[key] = (model, decision_function(model, p.precision), feats, info)
        return _CACHE[key]

    def _weights_path(self) -> Path:
        """With ``barn`` and ``barn_policy="barn"`` and no ``weights``: the shipped
        ``<kind>-barn-<network>.pt`` where there is one; otherwise as for every weight file."""
        p = self.params
        if p.barn and p.barn_policy == "barn" and not p.weights:
            barn = default_weights(f"{self.kind}-barn", p.network or self.default_network)
            if barn.is_file():
                return barn
        return super()._weights_path()

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        self._set_threads()
        self.model_, self.forward_, self.features_, self.info_ = self.load()
        if self.params.subgoal != "file":
            self.features_ = dataclasses.replace(self.features_, subgoal=self.params.subgoal,
                                                 subgoal_margin=self.params.subgoal_margin)
        if self.params.barn:
            self.features_ = dataclasses.replace(self.features_, fov="full",
                                                 lookahead=self.params.barn_lookahead,
                                                 subgoal_margin=0.0)
        self.safety_fired_ = 0

    def features_of(self, obs: Observation) -> DRLVOFeatures:
        """The DRL-VO observation this planner's network reads at ``obs``, through the
        deployment's view (``barn``: :meth:`_barn_view`, full field of view); imitation
        records exactly this for a student deployed alike (:mod:`navkit.learning.barn_training`)."""
        if self.params.barn:
            obs = self._barn_view(obs)
        return drlvo_features(obs, self.features_)

    def action_of(self, obs: Observation, v: float, w: float) -> np.ndarray:
        """The action (2,) in [-1, 1] that :meth:`act` would turn into ``(v, w)`` [m/s, rad/s]
        at ``obs`` (the inverse of its scaling, with the ``barn`` speed switch; clipped): a
        teacher's command as this planner's label."""
        from navkit.learning.env import command_to_action  # gymnasium: only when training

        return command_to_action(v, w, self.speed_scale(obs), self.params.w_scale)

    def policy_action(self, obs: Observation) -> np.ndarray:
        """The network's action (2,) in [-1, 1] for ``obs`` (mean, or a sample)."""
        import torch

        with torch.no_grad():
            mean = self.forward_(self.features_of(obs))[0].numpy().astype(float)
        std = np.exp(self.model_.log_std.detach().float().numpy().astype(float))
        a = mean + std * self.rng_.standard_normal(2) if self.params.sample else mean
        return np.clip(np.nan_to_num(a), -1.0, 1.0)

    def _barn_view(self, obs: Observation) -> Observation:
        """The observation as the BARN deployment feeds it: no pedestrians, the sub-goal at
        ``barn_lookahead`` on the path (robot frame, so pursued from the origin)."""
        from navkit.contract import Tracks
        from navkit.world.pure_pursuit import PurePursuit

        sub = obs.subgoal
        if len(obs.path) >= 2:
            sub = PurePursuit(np.asarray(obs.path, dtype=float),
                              self.params.barn_lookahead).subgoal(0.0, 0.0)
        return dataclasses.replace(obs, tracks=Tracks.empty(), subgoal=np.asarray(sub))

    def speed_scale(self, obs: Observation) -> float:
        """The forward speed at a0 = 1 [m/s]: ``v_scale``, or with ``barn`` the switch on
        the nearest front return."""
        p = self.params
        if not p.barn:
            return p.v_scale
        scan = obs.scan
        front = np.abs(scan.angles) <= math.radians(p.barn_sector_deg)
        r = scan.ranges[front]
        r = r[np.isfinite(r)]
        clear = r.size == 0 or float(r.min()) >= p.barn_clear_distance
        return p.barn_fast_speed if clear else p.barn_slow_speed

    def act(self, obs: Observation) -> Command:
        p = self.params
        robot = obs.robot
        a = self.policy_action(obs)
        v = (a[0] + 1.0) * 0.5 * self.speed_scale(obs)
        w = a[1] * p.w_scale
        fallback = None
        if p.goal_stop_distance > 0 and math.hypot(*obs.goal) <= p.goal_stop_distance:
            v, w, fallback = 0.0, 0.0, "goal within goal_stop_distance: stop"
        if p.safety:
            scan = obs.scan
            ang = scan.angles
            front = np.abs(ang) <= math.radians(p.safety_angle_deg)
            r = scan.ranges[front]
            r = r[np.isfinite(r)]
            if r.size and float(r.min()) <= p.safety_distance:
                v, w = 0.0, p.safety_turn
                fallback = (f"safety module: nearest front return {float(r.min()):.2f} m <= "
                            f"{p.safety_distance} m: stop and turn")
                self.safety_fired_ += 1
        v, w = robot.clip(float(v), float(w))
        return Command(v, w, CommandDebug(sample=np.array([a[0], a[1]]), fallback=fallback,
                                          info={"a0": float(a[0]), "a1": float(a[1])}))


class DRLVOPlanner(_LearnedPlanner, name="drlvo",
                   description="DRL-VO: PPO policy on lidar history, tracked pedestrians and "
                               "sub-goal, trained with the velocity-obstacle reward",
                   paper="Xie & Dames, DRL-VO, IEEE T-RO 2023"):
    """DRL-VO (PPO with the velocity-obstacle reward), fine-tuned from the CNN."""

    kind = "drlvo"


class DRLPlanner(_LearnedPlanner, name="drl",
                 description="DRL: the DRL-VO network and PPO without the velocity-obstacle "
                             "reward (the paper's ablation)",
                 paper="Xie & Dames, DRL-VO, IEEE T-RO 2023 (ablation)"):
    """The DRL ablation (PPO without r_d)."""

    kind = "drl"


class CNNPlanner(_LearnedPlanner, name="cnn",
                 description="supervised CNN on the DRL-VO observation, regressed on expert "
                             "demonstrations",
                 paper="Xie, Xin & Dames, IROS 2021"):
    """The supervised CNN baseline."""

    kind = "cnn"


class A1Params(PlannerParams):
    """Parameters of the A1 planners."""

    network: Literal["cnn1d"] | None = Field(
        None, description="network [-]: the A1 1-D CNN ('cnn1d', the only one); None: the "
        "weights file's")
    weights: str | None = Field(None, description="weight file [path]; default: the shipped "
                                "<planner>-cnn1d.pt")
    sample: bool = Field(False, description="draw actions from the policy (a1-rd: its "
                         "categorical, a1-rc: its Gaussian) instead of the most likely one [-]")
    threads: int | None = Field(1, ge=1, le=64, description="torch CPU threads set at reset "
                                "(process-wide); None leaves torch's setting [-]")


#: loaded A1 weights: (module, observation configuration, file info)
_A1_CACHE: dict[tuple[str, str], tuple[Any, A1ObservationConfig, dict[str, Any]]] = {}


class _A1Planner(_WeightsPlanner):
    """Common implementation of the A1 baselines (not registered itself).

    Decides at 10 Hz: the evaluation asks it at that rate (``control_hz``); asked more often
    (another protocol rate, a driver of its own), it repeats its last command until 0.1 s of
    observation time have passed. Each decision builds the A1 observation
    (:func:`navkit.learning.a1.a1_observation`), runs the network and maps the action
    (:func:`navkit.learning.a1.command_of`), clipped to the robot's limits."""

    Params = A1Params
    default_network = "cnn1d"
    control_hz = DECISION_HZ

    def load(self) -> tuple[Any, A1ObservationConfig, dict[str, Any]]:
        """The network (cached per process and file), its observation configuration and
        file info."""
        p = self.params
        path = self._weights_path()
        if not p.weights and not path.exists():
            raise WeightsError(f"weights file {path} not found: train {self.kind} with "
                               f"`navkit train {self.kind}` and pass -P weights=FILE")
        key = (str(path.resolve()), str(path.stat().st_mtime_ns) if path.exists() else "")
        if key not in _A1_CACHE:
            _A1_CACHE[key] = load_policy(path, network=p.network, kind=self.kind)
        return _A1_CACHE[key]

    def reset(self, robot: RobotSpec, goal: np.ndarray, *, seed: int | None = None) -> None:
        super().reset(robot, goal, seed=seed)
        self._set_threads()
        self.model_, self.features_, self.info_ = self.load()
        self.held_: Command | None = None
        self.decided_at_ = -math.inf

    def policy_action(self, obs: Observation) -> Any:
        """The network's action for ``obs``: an index into the discrete actions (a1-rd) or
        a in [-1, 1]^2 (a1-rc); the most likely one, or a sample."""
        import torch

        x = a1_observation(obs, self.features_)
        with torch.no_grad():
            out = self.model_(torch.from_numpy(x[None]))[0].numpy().astype(float)
        if self.kind == "a1-rd":
            if not self.params.sample:
                return int(np.argmax(out))
            prob = np.exp(out - out.max())
            return int(self.rng_.choice(out.size, p=prob / prob.sum()))
        if self.params.sample:
            std = np.exp(self.model_.log_std.detach().numpy().astype(float))
            out = out + std * self.rng_.standard_normal(2)
        return np.clip(np.nan_to_num(out), -1.0, 1.0)

    def act(self, obs: Observation) -> Command:
        if self.held_ is not None and obs.time - self.decided_at_ < 1.0 / DECISION_HZ - 1e-6:
            return self.held_
        a = self.policy_action(obs)
        v, w = obs.robot.clip(*command_of(self.kind, a))
        info = ({"action": float(a)} if self.kind == "a1-rd"
                else {"a0": float(a[0]), "a1": float(a[1])})
        self.held_ = Command(v, w, CommandDebug(info=info))
        self.decided_at_ = float(obs.time)
        return self.held_


class A1RDPlanner(_A1Planner, name="a1-rd",
                  description="A1-RD: PPO policy on a 360 deg scan of 90 sectors and 8 path "
                              "waypoints, 6 discrete actions, 10 Hz",
                  paper="Guldenring et al., IROS 2020 (as run in Xie & Dames, T-RO 2023)"):
    """A1-RD: the raw-data baseline with discrete actions."""

    kind = "a1-rd"


class A1RCPlanner(_A1Planner, name="a1-rc",
                  description="A1-RC: PPO policy on a 360 deg scan of 90 sectors and 8 path "
                              "waypoints, continuous v in [0, 0.5] m/s and w in [-0.5, 0.5] "
                              "rad/s, 10 Hz",
                  paper="Guldenring et al., IROS 2020 (as run in Xie & Dames, T-RO 2023)"):
    """A1-RC: the raw-data baseline with continuous actions."""

    kind = "a1-rc"


__all__ = ["A1Params", "A1RCPlanner", "A1RDPlanner", "CNNPlanner", "DRLPlanner",
           "DRLVOPlanner", "LearnedParams"]
