"""What an evaluation run is: the protocol's definitions and the configuration of one run.

A *configuration* (one stored run) is a planner with its parameters, a world, a crowd size, a
perception mode, the number of goals per trial, a base seed and the protocol definitions.
Its identity (the run id) is a hash of all of them, with the world's full content, so the
same command always finds the same stored run and resumes it. The number of trials is not
part of the identity: asking for more trials later extends the run.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from navkit.scenario import MAX_PEDS, MAX_SEED, Scenario

Perception = Literal["mht", "gnn", "ground-truth"]
PERCEPTION_MODES: tuple[str, ...] = ("mht", "gnn", "ground-truth")


class ProtocolConfig(BaseModel):
    """Documented, configurable definitions of the evaluation protocol.

    Success, collision and timeout of a leg (one goal of the sequence):

    - *success*: the robot's centre comes within ``goal_tolerance`` of the goal before the
      timeout with no counted collision during the leg;
    - *collision*: the robot's body begins a contact with a pedestrian or a static obstacle
      (the kinds in ``collision_kinds``); with ``on_collision = "end"`` the leg ends there,
      with ``"continue"`` it goes on to the goal or the timeout but cannot succeed;
    - *timeout*: the leg lasts ``timeout_min_s + timeout_factor * L / v_max`` seconds, ``L``
      the length of the global path planned at the start of the leg and ``v_max`` the robot's
      top speed;
    - *error*: the planner raised or returned a non-finite command.

    After a failed leg the robot is put down at rest at the failed leg's goal, facing the next
    goal; when a pedestrian is there or heading there (its disc would come within 0.1 m of
    the robot's in the next ``restart_horizon_s`` at its current velocity) or an obstacle is
    within 0.1 m, at the nearest clear point of rings around the goal (0.25 m apart, up to
    ``max_restart_search_m``). One simulation step passes with the robot still, then the next
    leg starts. After a success the next leg starts where the robot is.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    goal_tolerance: float | None = Field(None, gt=0, le=2.0,
                                         description="success radius around the "
                                         "goal [m]; None: the world's goal_tolerance")
    timeout_min_s: float = Field(10.0, ge=0, le=3600.0,
                                 description="fixed part of the leg timeout [s]")
    timeout_factor: float = Field(2.0, ge=0, le=100.0,
                                  description="leg timeout per second of driving "
                                  "the planned path at top speed [-]")
    on_collision: Literal["end", "continue"] = Field("end", description="what a collision "
                                                     "does to the leg")
    collision_kinds: tuple[Literal["pedestrian", "static"], ...] = Field(
        ("pedestrian", "static"), min_length=1, description="contacts that count as a "
        "collision")
    lookahead_m: float = Field(2.0, gt=0, description="pure-pursuit lookahead of the "
                               "sub-goal on the global path [m]")
    path_margin_m: float = Field(0.05, ge=0, description="clearance added to the robot radius "
                                 "when planning the global path [m]")
    replan_distance_m: float = Field(1.0, gt=0, description="the global path is planned "
                                     "again when the robot is farther than this from it [m]")
    control_hz: float | None = Field(None, gt=0, le=1000.0,
                                     description="planner decision rate [Hz]; "
                                     "None: every simulation step (20 Hz)")
    perception_hz: float = Field(10.0, gt=0, le=1000.0,
                                 description="detector and tracker rate [Hz]; between "
                                 "updates the tracks are predicted at constant velocity")
    realtime: bool = Field(False, description="a command takes effect only after the planner's "
                           "measured decision time (rounded to whole steps); not deterministic")
    intimate_m: float = Field(0.45, gt=0, description="clearance threshold of time_intimate_s "
                              "[m]")
    personal_m: float = Field(1.2, gt=0, description="clearance threshold of time_personal_s "
                              "[m]")
    ttc_horizon_s: float = Field(10.0, gt=0, description="time-to-collision cap [s]")
    track_eval_range_m: float = Field(8.0, gt=0, description="tracking quality is scored on "
                                      "pedestrians and tracks within this range of the robot "
                                      "[m]")
    track_match_m: float = Field(1.0, gt=0, description="CLEAR MOT match threshold [m] "
                                 "(tracking is scored at up to 2 Hz)")
    max_restart_search_m: float = Field(3.0, gt=0, description="how far from the goal a "
                                        "restart may put the robot [m]")
    restart_horizon_s: float = Field(2.0, ge=0, description="a restart pose must stay clear "
                                     "of the walking pedestrians this long [s]")


class EvalConfig(BaseModel):
    """One configuration (one stored run), fully resolved."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    planner: str = Field(description="planner name or module:Class")
    planner_params: dict[str, Any] = Field(default_factory=dict,
                                           description="the planner's full, validated Params")
    planner_data: dict[str, str] = Field(default_factory=dict,
                                         description="digests of the planner's data, e.g. "
                                         "its weight file's sha256 (Planner.data_digest)")
    world: str = Field(description="built-in or generated world name, or the scenario name of "
                       "a world from a file (navkit.eval.runner.world_label)")
    world_digest: str = Field(description="hash of the scenario's content")
    peds: int = Field(ge=0, le=MAX_PEDS, description="crowd size")
    perception: Perception = "mht"
    goals: int = Field(25, ge=1, description="legs per trial (goals of the sequence)")
    seed: int = Field(0, ge=0, le=MAX_SEED,
                      description="base seed; trial i uses SeedSequence(seed, spawn_key=(i,))")
    protocol: ProtocolConfig = ProtocolConfig()

    @model_validator(mode="after")
    def _json(self) -> EvalConfig:
        try:
            json.dumps(self.planner_params, sort_keys=True)
        except TypeError as exc:
            raise ValueError(f"planner parameters must be plain data: {exc}") from None
        return self

    def canonical_json(self) -> str:
        data = self.model_dump(mode="json")
        if not data["planner_data"]:  # planners without data keep the ids they always had
            del data["planner_data"]
        return json.dumps(data, sort_keys=True, separators=(",", ":"))

    @property
    def run_id(self) -> str:
        """12 hex digits identifying this configuration."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:12]


def scenario_digest(scenario: Scenario) -> str:
    """Short hash (16 hex digits) of a scenario's content: its JSON without the keys left at
    their defaults, so that a new optional scenario key never changes the digest (or the run
    id) of a world that does not use it. A change of a default is a change of navkit, like a
    change of its code: stored runs follow navkit's version, not the digest (docs/evaluation.md,
    the store)."""
    return hashlib.sha256(scenario.model_dump_json(exclude_defaults=True).encode()
                          ).hexdigest()[:16]


__all__ = ["EvalConfig", "PERCEPTION_MODES", "Perception", "ProtocolConfig", "scenario_digest"]
