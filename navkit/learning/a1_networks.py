"""The A1 network: the 1-D CNN of Guldenring et al. (IROS 2020) as an actor and a critic.

Encoder (the reference's raw-data policy, as the DRL-VO paper describes it): the 90 scan
sectors as a 1-D signal -> conv 32 k5 s2 -> ReLU -> conv 64 k3 s2 -> ReLU (no padding: 43,
then 21 positions) -> flatten (1,344) -> FC 256 + ReLU -> concatenate the 16 waypoint values
-> FC 128 + ReLU: the 128 features.

- ``a1-rd``: a linear layer on the features gives the logits of the 6 discrete actions
  (:data:`navkit.learning.a1.RD_ACTIONS`); the deterministic action is the arg-max.
- ``a1-rc``: a linear layer gives the means of a in [-1, 1]^2 with a state-independent log
  standard deviation; the deterministic action is the mean.
- the critic is a second encoder of the same shape with a linear value head. The reference's
  stable-baselines policy shared the encoder between actor and critic; separate networks keep
  value regression on returns of +-15 out of the actor's features (the same reasoning as the
  DRL-VO critic of :mod:`navkit.learning.ppo`) and cost little at this size.

The module offers what :func:`navkit.learning.ppo.train_ppo` asks of a policy
(``features``, ``policy_head``, ``log_prob``, ``imitation_loss``, ``critic_value``,
``critic_parameters``, ``act_value``) and ``forward`` (the head's output) for deployment.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

from navkit.learning.a1 import A1_KINDS, RD_ACTIONS

#: Name of the A1 network in weight files (``<kind>-cnn1d.pt``).
A1_NETWORK = "cnn1d"


@dataclass(frozen=True)
class A1Spec:
    """Sizes of the A1 network (the reference's)."""

    name: str = A1_NETWORK
    sectors: int = 90
    waypoint_values: int = 16
    conv1: int = 32
    conv2: int = 64
    fc1: int = 256
    fc2: int = 128

    def to_dict(self) -> dict:
        return asdict(self)


class A1Encoder(nn.Module):
    """Observation (B, sectors + waypoint values) -> features (B, fc2)."""

    def __init__(self, spec: A1Spec):
        super().__init__()
        self.sectors = spec.sectors
        self.conv = nn.Sequential(nn.Conv1d(1, spec.conv1, 5, stride=2), nn.ReLU(),
                                  nn.Conv1d(spec.conv1, spec.conv2, 3, stride=2), nn.ReLU(),
                                  nn.Flatten())
        n = ((spec.sectors - 5) // 2 + 1 - 3) // 2 + 1
        self.fc1 = nn.Sequential(nn.Linear(spec.conv2 * n, spec.fc1), nn.ReLU())
        self.fc2 = nn.Sequential(nn.Linear(spec.fc1 + spec.waypoint_values, spec.fc2),
                                 nn.ReLU())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        scan = obs[:, None, :self.sectors]
        x = self.fc1(self.conv(scan))
        return self.fc2(torch.cat([x, obs[:, self.sectors:]], dim=1))


class A1Network(nn.Module):
    """The A1-RD (categorical) or A1-RC (Gaussian) policy with its critic."""

    def __init__(self, kind: str, critic: bool = True, log_std_init: float = -0.5,
                 spec: A1Spec | None = None):
        super().__init__()
        if kind not in A1_KINDS:
            raise ValueError(f"unknown A1 kind {kind!r}; known: {', '.join(A1_KINDS)}")
        self.kind = kind
        self.spec = spec or A1Spec()
        self.discrete = kind == "a1-rd"
        self.encoder = A1Encoder(self.spec)
        self.head = nn.Linear(self.spec.fc2, len(RD_ACTIONS) if self.discrete else 2)
        if not self.discrete:
            self.log_std = nn.Parameter(torch.full((2,), float(log_std_init)))
        self.has_critic = critic
        if critic:
            self.critic = A1Encoder(self.spec)
            self.value = nn.Linear(self.spec.fc2, 1)

    @property
    def obs_size(self) -> int:
        return self.spec.sectors + self.spec.waypoint_values

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        return self.encoder(obs)

    def policy_head(self, feats: torch.Tensor) -> torch.Tensor:
        """Logits (B, 6) for RD, means (B, 2) for RC."""
        return self.head(feats)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(obs))

    def log_prob(self, out: torch.Tensor, actions: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor]:
        """(log-probability (B,), entropy (B,)) of ``actions`` (indices (B,) for RD, (B, 2)
        for RC) under the head's output ``out``."""
        if self.discrete:
            logp_all = torch.log_softmax(out, dim=-1)
            logp = logp_all.gather(1, actions.long().reshape(-1, 1)).squeeze(1)
            return logp, -(logp_all.exp() * logp_all).sum(-1)
        log_std = self.log_std.expand_as(out)
        logp = (-0.5 * ((actions - out) / log_std.exp()) ** 2 - log_std
                - 0.5 * math.log(2 * math.pi)).sum(-1)
        return logp, (log_std + 0.5 * (1.0 + math.log(2 * math.pi))).sum(-1)

    def imitation_loss(self, out: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        """The imitation term toward the teacher's actions: the cross-entropy of the logits
        and the teacher's discrete action (RD), the squared distance of the means to its
        normalised action (RC, as the DRL-VO policy's)."""
        if self.discrete:
            return nn.functional.cross_entropy(out, labels.long())
        return ((out - labels) ** 2).sum(-1).mean()

    def critic_value(self, obs: torch.Tensor, feats: torch.Tensor) -> torch.Tensor:
        """Values (B,) from the critic's own encoder (``feats`` unused: not shared)."""
        return self.value(self.critic(obs)).squeeze(-1)

    def critic_parameters(self) -> list[nn.Parameter]:
        return list(self.critic.parameters()) + list(self.value.parameters())

    def act_value(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if not self.has_critic:
            raise RuntimeError("this A1Network was built without a critic")
        return self.forward(obs), self.critic_value(obs, obs)


__all__ = ["A1Encoder", "A1Network", "A1Spec", "A1_NETWORK"]
