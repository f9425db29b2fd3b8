"""A candidate: the mean action of several DRL-VO weight files (session 25, measured).

``navkit eval -p 'docs/experiments-s25/ensemble.py:Ensemble[files=a.pt+b.pt+c.pt]' --world
lobby --peds 35 --seed 20000000 --trials 12 --workers 2``. Each decision runs every file's
network (drlvo, drl or cnn weights) on the same DRL-VO observation and drives the mean of
their deterministic actions a in [-1, 1]^2, scaled as ``drlvo`` scales one (v = (a0 + 1) / 2
* 0.5 m/s, w = 2 a1 rad/s). Averaging independent fits removes the part of each fit's error
that the others do not share (an ensemble of imitation policies, as in Menda, Driggs-Campbell
& Kochenderfer's EnsembleDAgger, IROS 2019). The files' sha256 are part of the run's key.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from navkit.contract import Command
from navkit.learning.weight_files import WeightsError, load_policy, sha256_file
from navkit.planners.base import Planner, PlannerParams, get_planner

#: the planners whose weight files read the DRL-VO observation
MEMBER_KINDS = ("drlvo", "drl", "cnn")


def _member(path: str) -> Planner:
    """The learned planner (drlvo, drl or cnn) that runs ``path``, chosen by the file's kind;
    :class:`WeightsError` names the file when it is unreadable or of another kind."""
    _, _, info = load_policy(path)
    kind = str(info["kind"])
    if kind not in MEMBER_KINDS:
        raise WeightsError(f"{path} holds {kind!r} weights; an ensemble takes "
                           f"{', '.join(MEMBER_KINDS)}")
    return get_planner(kind)(weights=path)


class Ensemble(Planner, name="drlvo-ensemble"):
    """The mean action of the learned planners' weight files ``files``."""

    class Params(PlannerParams):
        files: str = Field(..., description="weight files joined by '+' [paths]")

    def _files(self) -> list[str]:
        return [f for f in self.params.files.split("+") if f]

    def data_digest(self) -> dict[str, str]:
        return {f"weights_sha256_{k}": sha256_file(f) for k, f in enumerate(self._files())}

    def __init__(self, params=None, /, **overrides):
        super().__init__(params, **overrides)
        # read and checked once, before the first leg, like a learned planner's own file
        self.members_ = [_member(f) for f in self._files()]

    def reset(self, robot, goal, *, seed=None):
        super().reset(robot, goal, seed=seed)
        for m in self.members_:
            m.reset(robot, goal, seed=seed)

    def act(self, obs):
        a = np.mean([m.policy_action(obs) for m in self.members_], axis=0)
        p = self.members_[0].params
        v, w = obs.robot.clip(float((a[0] + 1.0) * 0.5 * p.v_scale), float(a[1] * p.w_scale))
        return Command(v, w)
