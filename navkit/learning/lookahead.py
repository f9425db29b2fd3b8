"""Lookahead labels: DAgger rounds whose labels at the learner's critical decisions come from
the simulation itself.

The learner drives every leg and the teacher (:data:`~navkit.learning.imitation.TEACHER`)
labels every decision, as in a DAgger round (Ross, Gordon & Bagnell, AISTATS 2011). At a
*critical* decision, one with a true pedestrian's centre within
:attr:`LookaheadConfig.near_m` of the robot's, the running trial is forked
(:meth:`~navkit.eval.protocol.Trial.fork`) once per candidate command. Each fork holds its
candidate for :attr:`~LookaheadConfig.hold_s`, then lets the learner drive for the rest of
:attr:`~LookaheadConfig.horizon_s`. The forks share the crowd's random streams (common random
numbers), so they differ by the candidate only. A fork's score (:func:`branch_score`): a
counted collision :data:`CONTACT_SCORE` (a little lower the earlier it came), the goal
:data:`GOAL_SCORE`, else the metres gained towards the goal.

The teacher's command is tried first. Only when it ends in a contact are the learner's own
command and :attr:`~LookaheadConfig.candidates` tried; the one that avoids the contact with
the best score becomes the label, recorded :attr:`~LookaheadConfig.repeat` times. When none
avoids it, the teacher's label stays. This is one step of approximate policy iteration with
the learner as the base policy, the rollout algorithm of Bertsekas, Tsitsiklis & Wu (J.
Heuristics 1997), used as DAgger's expert where the teacher's own command fails.

The relabelled decisions are few (about 750 of 40,000 in a round of 16 trials), and a fit
over a whole run's samples does not see them unless they are repeated. Weighted alike, the
teacher's labels at the same decisions drive worse (docs/learning.md, "Session 22" and
"Session 23").
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from navkit.contract import Command
from navkit.learning.imitation import (
    TEACHER,
    LabellingPlanner,
    TrialSpec,
    learner_planner,
    trial_task,
    write_shard,
)

if TYPE_CHECKING:
    from navkit.contract import Observation
    from navkit.eval.protocol import Trial
    from navkit.planners.base import Planner

GOAL_SCORE = 5.0
"""score of a fork that reaches the goal within the horizon"""
CONTACT_SCORE = -10.0
"""score of a fork that ends in a counted collision at the horizon's end; one that ends
earlier scores 0.01 less per decision it came earlier"""
LOST = -5.0
"""a fork scoring at most this ended in a contact"""


@dataclasses.dataclass(frozen=True)
class LookaheadConfig:
    """How a lookahead round labels (defaults: sessions 22-23, docs/learning.md)."""

    near_m: float = 2.0
    """a decision is critical when a true pedestrian's centre is within this [m] of the
    robot's"""
    hold_s: float = 0.5
    """how long a fork holds its candidate command [s]"""
    horizon_s: float = 3.0
    """how long a fork runs in all [s]; the learner drives after the hold"""
    candidates: tuple[tuple[float, float], ...] = (
        (0.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.25, 0.8), (0.25, -0.8), (0.5, 0.0))
    """the commands ``(v [m/s], w [rad/s])`` tried, with the learner's own, when the
    teacher's ends in a contact: stop, turn on the spot, turn slowly, straight on"""
    repeat: int = 10
    """how many times a relabelled decision is recorded"""

    def __post_init__(self) -> None:
        if not 0.0 < self.hold_s <= self.horizon_s:
            raise ValueError(f"lookahead: need 0 < hold_s <= horizon_s, got {self.hold_s}, "
                             f"{self.horizon_s}")
        if self.repeat < 1 or self.near_m <= 0.0:
            raise ValueError(f"lookahead: need repeat >= 1 and near_m > 0, got "
                             f"{self.repeat}, {self.near_m}")


def branch_score(trial: Trial, leg: int, command: tuple[float, float], learner: Planner,
                 cfg: LookaheadConfig) -> float:
    """The score of holding ``command`` for ``cfg.hold_s`` on a fork of ``trial`` (in leg
    ``leg``) and letting ``learner`` drive for the rest of ``cfg.horizon_s``; a fork whose
    leg ends in an error (the learner's non-finite command, say) is a RuntimeError."""
    from navkit.eval.protocol import Decision

    fork = trial.fork()
    period = fork.dt * fork.ctrl_every
    hold = max(1, round(cfg.hold_s / period))
    horizon = max(hold, round(cfg.horizon_s / period))
    goal = fork.goals[leg % len(fork.goals)]
    start = math.hypot(*(fork.snap.robot_pose[:2] - goal))
    steps = fork.leg_steps(leg, False)
    k = 0
    try:
        obs = next(steps)
        for k in range(horizon):
            cmd = Command(*command) if k < hold else learner.act(obs)
            obs = steps.send(Decision(cmd, 0.0))
    except StopIteration as stop:
        res = stop.value
        if res.outcome == "success":
            return GOAL_SCORE
        if res.outcome == "collision":
            return CONTACT_SCORE - 0.01 * (horizon - k)
        if res.outcome != "timeout":
            raise RuntimeError(f"lookahead branch of leg {leg} ended {res.outcome}: "
                               f"{res.error}") from None
    else:
        steps.close()
    return start - math.hypot(*(fork.snap.robot_pose[:2] - goal))


class LookaheadLabelling(LabellingPlanner):
    """The learner drives; every decision is recorded with the teacher's label, or at a
    critical decision where the teacher's command ends in a contact, with the lookahead's
    (module docstring). Needs the running trial: ``run_trial(..., trial_to=rec.attach)``.
    Not registered."""

    def __init__(self, teacher: Planner, learner: Planner, seed: int,
                 cfg: LookaheadConfig | None = None, teacher_view: str = "mht"):
        super().__init__(teacher, learner, 0.0, seed, teacher_view=teacher_view)
        self.cfg = cfg or LookaheadConfig()
        self.trial: Trial | None = None
        #: critical decisions, those among them where the teacher's command ended in a
        #: contact, and those relabelled
        self.branched = self.teacher_contacts = self.relabelled = 0
        #: how often each candidate became the label (the learner's own: "learner")
        self.chosen: dict[str, int] = {}

    def attach(self, trial: Trial) -> None:
        """The running trial (``run_trial``'s ``trial_to``)."""
        self.trial = trial

    def act(self, obs: Observation) -> Command:
        if self.trial is None:
            raise RuntimeError("LookaheadLabelling without its trial: run the trial with "
                               "trial_to=rec.attach")
        label = self.labels.label(obs)
        assert self.learner is not None
        drive = self.learner.act(obs)
        look = self.lookahead(label, drive) if self.critical() else None
        for _ in range(self.cfg.repeat if look is not None else 1):
            self._record(obs, look if look is not None else label)
        return drive

    def critical(self) -> bool:
        """Whether a true pedestrian's centre is within ``near_m`` of the robot's."""
        snap = self.trial.snap
        if not len(snap.ped_positions):
            return False
        gap = np.hypot(*(snap.ped_positions - snap.robot_pose[:2]).T)
        return bool(gap.min() < self.cfg.near_m)

    def lookahead(self, label: Command, drive: Command) -> Command | None:
        """The lookahead's label at this decision, or None where the teacher's stays."""
        leg = len(self.legs_driven_by) - 1
        cfg = self.cfg
        self.branched += 1
        if branch_score(self.trial, leg, (label.v, label.w), self.learner, cfg) > LOST:
            return None
        self.teacher_contacts += 1
        # each distinct command is forked once: a fork is a deterministic function of it,
        # and the teacher's own has just ended in a contact
        tried = {(label.v, label.w)}
        named = []
        for name, c in [("learner", (drive.v, drive.w))] + [
                (f"{v:g},{w:g}", (v, w)) for v, w in cfg.candidates]:
            if c not in tried:
                tried.add(c)
                named.append((name, c))
        scores = [branch_score(self.trial, leg, c, self.learner, cfg) for _, c in named]
        if max(scores, default=LOST) <= LOST:  # none tried, or none avoids the contact
            return None
        best = int(np.argmax(scores))
        self.relabelled += 1
        self.chosen[named[best][0]] = self.chosen.get(named[best][0], 0) + 1
        return Command(*named[best][1])


def lookahead_trial(job: tuple[TrialSpec, str | None, float, str],
                    cfg: LookaheadConfig | None = None, teacher_view: str = "mht"
                    ) -> dict[str, Any]:
    """Worker of :func:`~navkit.learning.imitation.collect`: one training trial driven by the
    learner in ``job`` (its ``beta`` must be 0) with lookahead labels -> a shard file and its
    record (with the counts of :class:`LookaheadLabelling`). Its decisions run forks, so
    the evaluation's wall-clock limits on a planner are lifted."""
    from navkit.eval.limits import WallLimits
    from navkit.eval.protocol import resolve_planner, run_trial

    spec, learner_weights, beta, out = job
    if learner_weights is None or beta != 0.0:
        raise ValueError("a lookahead round needs a learner driving every leg (beta 0)")
    rec = LookaheadLabelling(resolve_planner(TEACHER)(), learner_planner(learner_weights),
                             spec.seed, cfg, teacher_view)
    task = dataclasses.replace(trial_task(spec), limits=WallLimits(None, None))
    result = run_trial(task, planner=rec, truth_to=rec.labels.truth_to, trial_to=rec.attach)
    return write_shard(rec, result, spec, out) | {
        "branched": rec.branched, "teacher_contacts": rec.teacher_contacts,
        "relabelled": rec.relabelled, "chosen": rec.chosen}


__all__ = ["CONTACT_SCORE", "GOAL_SCORE", "LOST", "LookaheadConfig", "LookaheadLabelling",
           "branch_score", "lookahead_trial"]
