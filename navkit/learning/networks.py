"""The DRL-VO networks: the original ``paper`` architecture and a CPU-sized ``compact`` one.

The backbone follows the original DRL-VO implementation's "full" policy network (Xie & Dames,
T-RO 2023; a ResNet of bottleneck blocks after He et al., "Deep Residual Learning for Image
Recognition", CVPR 2016), on the 3 x 80 x 80 image of :mod:`navkit.learning.features`:

- stem: conv 3x3 (3 -> C0, no bias), BN, ReLU, max-pool 3x3 stride 1;
- layer1: two bottleneck blocks (expansion 2) of width W1 -> 2 W1 channels;
- layer2: one bottleneck block of width W2, stride 2 -> 2 W2 channels, then an extra
  bottleneck whose skip is a 1x1 stride-2 projection (+ BN) of layer1's output;
- layer3: one bottleneck block of width W3, stride 2 -> 2 W3 channels, then an extra
  bottleneck whose skip is a 1x1 stride-4 projection (+ BN) of the stem's output;
- global average pool, concatenate the 2-D sub-goal, FC -> 256 + ReLU: the features.

Every convolution is followed by batch normalisation. On the 256 features sit the actor
(FC 256 + tanh -> 2 action means, a state-independent log standard deviation) and the critic
(FC 128 + tanh -> 1 value), as in the original's stable-baselines3 ``net_arch``.

Variants (:data:`NETWORKS`):

- ``paper``: C0 = 64, widths (64, 128, 256), stem stride 1: the original, 2.63 M parameters
  with the actor and critic, about 4.8 GFLOP a forward pass (a GPU network);
- ``compact``: the same topology with a strided stem (conv stride 2 and max-pool stride 2, as
  in a standard ResNet stem: 20 x 20 after the stem, 10 x 10 after layer2, 5 x 5 after
  layer3) and an eighth of the widths, C0 = 8, widths (8, 16, 32): 0.16 M parameters with
  actor and critic (most of them in the FC layers) and about 5 MFLOP a forward pass,
  trainable on a shared two-core CPU.

:class:`ActorCritic` is the whole policy. The supervised CNN baseline (``cnn``) is trained as
the mean-action path of the same module (features -> actor MLP -> means, an MSE fit of the
expert's normalised actions), so that PPO starts from exactly the CNN's behaviour; the IROS
2021 CNN had a single FC 514 -> 2 head instead (``head="linear"`` builds that one).

torch is imported when this module is; import it lazily from code that does not need it.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from navkit.learning.features import CHANNELS, DEFAULT, FLAT_SIZE, IMAGE_SIZE, DRLVOFeatures


@dataclass(frozen=True)
class NetworkSpec:
    """Widths of one backbone variant."""

    name: str
    stem_channels: int
    widths: tuple[int, int, int]
    stem_stride: int = 1
    pool_stride: int = 1
    expansion: int = 2
    feature_dim: int = 256
    actor_hidden: int = 256
    critic_hidden: int = 128
    encoder: str = "resnet"
    """``resnet``: :class:`Backbone` on the 3 x 80 x 80 image; ``split``: :class:`SplitEncoder`
    (then ``stem_channels`` and ``widths`` are its pedestrian-grid channels and its
    (lidar conv 1, lidar conv 2, pedestrian conv 2 and 3) channels); ``set``:
    :class:`SetEncoder` (``widths[:2]`` its lidar convolution's channels, the pedestrians
    through ``set_points`` and ``set_width``)"""
    near_m: float | None = None
    """``split`` only: also feed the lidar convolution each lidar value's nearness
    (:class:`Nearness`, zero beyond ``near_m`` [m]); None: the scaled ranges alone"""
    set_points: int = 24
    """``set`` only: the occupied pedestrian cells read, nearest the robot first [-]"""
    set_width: int = 64
    """``set`` only: width of the per-cell MLP and of the pooled pedestrian features [-]"""

    def to_dict(self) -> dict:
        return asdict(self)


NETWORKS: dict[str, NetworkSpec] = {
    "paper": NetworkSpec("paper", 64, (64, 128, 256), stem_stride=1),
    "compact": NetworkSpec("compact", 8, (8, 16, 32), stem_stride=2, pool_stride=2),
    "cpu": NetworkSpec("cpu", 16, (32, 64, 32), encoder="split"),
    "cpu-near": NetworkSpec("cpu-near", 16, (32, 64, 32), encoder="split", near_m=3.0),
    "cpu-set": NetworkSpec("cpu-set", 16, (32, 64, 32), encoder="set"),
}


def network_spec(name: str) -> NetworkSpec:
    """The named variant; unknown names raise ValueError listing the known ones."""
    if name not in NETWORKS:
        raise ValueError(f"unknown network {name!r}; known: {', '.join(sorted(NETWORKS))}")
    return NETWORKS[name]


class MaxPool3(nn.Module):
    """Max-pool 3x3 with padding 1 and stride 1 or 2 (``nn.MaxPool2d(3, stride, 1)``).

    At inference (no gradient) it is computed as two separable 3-tap maxima (then every other
    row and column for stride 2): the same function, many times faster on a CPU than the
    generic kernel. With gradients it is ``F.max_pool2d``: the backward of the chained
    ``torch.maximum`` (``masked_fill_``, ``where``, comparisons) took ~45 % of a PPO update of
    the compact network, ``F.max_pool2d`` halves the update (docs/learning.md)."""

    def __init__(self, stride: int = 1):
        super().__init__()
        if stride not in (1, 2):
            raise ValueError("MaxPool3 supports stride 1 or 2")
        self.stride = stride

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.is_grad_enabled() and x.requires_grad:
            return nn.functional.max_pool2d(x, 3, self.stride, 1)
        p = nn.functional.pad(x, (1, 1, 1, 1), value=float("-inf"))
        h = torch.maximum(torch.maximum(p[:, :, :-2], p[:, :, 1:-1]), p[:, :, 2:])
        out = torch.maximum(torch.maximum(h[..., :-2], h[..., 1:-1]), h[..., 2:])
        return out if self.stride == 1 else out[:, :, ::2, ::2]


def _conv_bn(cin: int, cout: int, k: int, stride: int = 1) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2, bias=False),
            nn.BatchNorm2d(cout)]


class Bottleneck(nn.Module):
    """1x1 -> 3x3 (stride) -> 1x1 convolutions with BN, and a residual connection; the skip
    is a 1x1 projection (+ BN) when the shape changes."""

    def __init__(self, cin: int, width: int, stride: int = 1, expansion: int = 2):
        super().__init__()
        cout = width * expansion
        self.body = nn.Sequential(*_conv_bn(cin, width, 1), nn.ReLU(inplace=True),
                                  *_conv_bn(width, width, 3, stride), nn.ReLU(inplace=True),
                                  *_conv_bn(width, cout, 1))
        self.skip: nn.Module = (nn.Sequential(*_conv_bn(cin, cout, 1, stride))
                                if stride != 1 or cin != cout else nn.Identity())
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.relu(self.body(x) + self.skip(x))


class ExtraBottleneck(nn.Module):
    """A bottleneck without its own skip: its residual is a projection of an earlier tensor
    (the original's long skips from layer1 and from the stem)."""

    def __init__(self, channels: int, width: int, skip_in: int, skip_stride: int):
        super().__init__()
        self.body = nn.Sequential(*_conv_bn(channels, width, 1), nn.ReLU(inplace=True),
                                  *_conv_bn(width, width, 3), nn.ReLU(inplace=True),
                                  *_conv_bn(width, channels, 1))
        self.project = nn.Sequential(*_conv_bn(skip_in, channels, 1, skip_stride))
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor, earlier: torch.Tensor) -> torch.Tensor:
        return self.relu(self.body(x) + self.project(earlier))


class Backbone(nn.Module):
    """Image (B, 3, 80, 80) -> pooled features (B, 2 W3)."""

    def __init__(self, spec: NetworkSpec):
        super().__init__()
        c0 = spec.stem_channels
        w1, w2, w3 = spec.widths
        e = spec.expansion
        self.stem = nn.Sequential(*_conv_bn(CHANNELS, c0, 3, spec.stem_stride),
                                  nn.ReLU(inplace=True),
                                  MaxPool3(spec.pool_stride))
        self.layer1 = nn.Sequential(Bottleneck(c0, w1, 1, e), Bottleneck(w1 * e, w1, 1, e))
        self.layer2 = Bottleneck(w1 * e, w2, 2, e)
        self.extra2 = ExtraBottleneck(w2 * e, w2, w1 * e, 2)
        self.layer3 = Bottleneck(w2 * e, w3, 2, e)
        self.extra3 = ExtraBottleneck(w3 * e, w3, c0, 4)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.out_dim = w3 * e

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        s = self.stem(image)
        x1 = self.layer1(s)
        x2 = self.extra2(self.layer2(x1), x1)
        x3 = self.extra3(self.layer3(x2), s)
        return torch.flatten(self.pool(x3), 1)


class Nearness(nn.Module):
    """Lidar rows (B, R, S) scaled ``r / 15 - 1`` -> (B, 2 R, S): the rows, then each value's
    nearness ``max(0, 1 - r / near_m)``. The scaling squeezes the last metres before an
    obstacle into a sliver of the input (0.3 m and 0.5 m differ by 0.013); the nearness
    spreads the first ``near_m`` over [0, 1]. A fixed function of the paper's observation,
    not an input of its own."""

    def __init__(self, near_m: float, range_scale: float = 30.0):
        super().__init__()
        self.near_m, self.half_scale = float(near_m), range_scale / 2.0

    def forward(self, rows: torch.Tensor) -> torch.Tensor:
        r = (rows + 1.0) * self.half_scale
        return torch.cat([rows, torch.clamp(1.0 - r / self.near_m, min=0.0)], dim=1)


def lidar_layers(rows: int, l1: int, l2: int) -> list[nn.Module]:
    """The lidar rows as a 1-D signal of ``rows`` channels over the sectors: conv k5 s2 to
    ``l1`` channels, conv k3 s2 to ``l2``, each with ReLU, flattened (80 sectors -> 20)."""
    return [nn.Conv1d(rows, l1, 5, stride=2, padding=2), nn.ReLU(inplace=True),
            nn.Conv1d(l1, l2, 3, stride=2, padding=1), nn.ReLU(inplace=True), nn.Flatten()]


class SplitEncoder(nn.Module):
    """A CPU-shaped encoder of the same DRL-VO image (the ``cpu`` network).

    The image's lidar channel is the 20 lidar rows (10 scans x minimum and mean of 80 sectors)
    tiled four times; this encoder reads the 20 rows once, as a 1-D signal of 20 channels
    over the 80 sectors (conv k5 s2 -> 40, conv k3 s2 -> 20: the sector neighbourhoods a
    2-D 3x3 stack sees, without the three copies). The two pedestrian velocity grids
    (80 x 80 at 0.25 m, mostly zero) go through a 4 x 4 stride-4 convolution (1 m cells,
    20 x 20), then two 3 x 3 stride-2 convolutions (10 x 10, 5 x 5). Both are flattened, so
    the FC layer keeps where a return or a pedestrian is (no global pooling). No batch
    normalisation: PPO's update sees the same function as its rollout. With
    ``spec.near_m`` the lidar convolution also reads the rows' :class:`Nearness`.
    """

    def __init__(self, spec: NetworkSpec, lidar_rows: int = 20):
        super().__init__()
        l1, l2, p2 = spec.widths
        p1 = spec.stem_channels
        self.lidar_rows = lidar_rows
        near = [] if spec.near_m is None else [Nearness(spec.near_m)]
        self.lidar = nn.Sequential(*near, *lidar_layers(lidar_rows * (1 + len(near)), l1, l2))
        self.peds = nn.Sequential(nn.Conv2d(2, p1, 4, stride=4), nn.ReLU(inplace=True),
                                  nn.Conv2d(p1, p2, 3, stride=2, padding=1),
                                  nn.ReLU(inplace=True),
                                  nn.Conv2d(p2, p2, 3, stride=2, padding=1),
                                  nn.ReLU(inplace=True), nn.Flatten())
        sectors = IMAGE_SIZE
        self.out_dim = l2 * (sectors // 4) + p2 * (IMAGE_SIZE // 16) ** 2

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        lidar = image[:, 0, :self.lidar_rows, :]
        return torch.cat([self.lidar(lidar.contiguous()), self.peds(image[:, 1:].contiguous())],
                         dim=1)


class SetInput(NamedTuple):
    """The ``cpu-set`` network's input in parts: what its encoder reads of the flat
    observation, without the 80 x 80 images it is carried in. Lidar rows (B, 20, 80) scaled as
    in the image, the pedestrian points (B, K, 6) and their mask (B, K) (:func:`set_points`),
    the sub-goal (B, 2); float32 tensors (the mask bool). The PPO update and the rollouts feed
    this instead of rebuilding and re-reading 19,202 floats a sample."""

    lidar: torch.Tensor
    points: torch.Tensor
    mask: torch.Tensor
    goal: torch.Tensor


def set_encoder_points(model: object) -> int | None:
    """The K of a policy's set encoder (whose inputs can be a :class:`SetInput`); None for a
    policy without one (another encoder, an A1 network)."""
    spec = getattr(model, "spec", None)
    return spec.set_points if getattr(spec, "encoder", None) == "set" else None


@functools.lru_cache(maxsize=1)
def _cell_geometry() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(centres (n*n, 2) [m], distances (n*n,) [m], ranks (n*n,)) of the pedestrian grid's
    cells in the robot frame (:func:`navkit.learning.features.pedestrian_cells` inverted);
    a cell's rank is its place in the order of distance, equal distances by cell index, so
    that the points of a grid are one set on every path."""
    n, cell = DEFAULT.grid_cells, DEFAULT.cell_size
    rows, cols = torch.meshgrid(torch.arange(n), torch.arange(n), indexing="ij")
    x = (rows.flatten().float() + 0.5) * cell
    y = n * cell / 2 - (cols.flatten().float() + 0.5) * cell
    dist = torch.hypot(x, y)
    rank = torch.empty_like(dist)
    rank[torch.argsort(dist, stable=True)] = torch.arange(dist.numel(), dtype=dist.dtype)
    return torch.stack([x, y], dim=1), dist, rank


def set_points(counts: np.ndarray, cells: np.ndarray, velocities: np.ndarray, k: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """The set encoder's points of B samples' occupied pedestrian cells, in numpy: (points
    (B, k, 6) float32, mask (B, k) bool), the same values as
    :meth:`SetEncoder.pedestrian_points` of the grids bit for bit.

    ``counts`` (B,): occupied cells a sample; ``cells`` (N,): their flat indices ``row * n +
    col``, grouped by sample in order; ``velocities`` (N, 2) float32: the grids' values there.
    Of each sample the ``k`` cells of lowest rank (nearest the robot) become points (x / 10,
    y / 10, vx, vy, d / 10, closing speed) at the cell centres, nearest first."""
    xy_all, dist_all, rank_all = (t.numpy() for t in _cell_geometry())
    b = len(counts)
    counts = np.asarray(counts, dtype=np.int64)
    sample = np.repeat(np.arange(b), counts)
    order = np.lexsort((rank_all[cells], sample))
    cells, vel, sample = cells[order], velocities[order], sample[order]
    slot = np.arange(len(cells)) - np.repeat(np.cumsum(counts) - counts, counts)
    keep = slot < k
    cells, vel, sample, slot = cells[keep], vel[keep], sample[keep], slot[keep]
    xy = xy_all[cells]
    d = dist_all[cells][:, None]
    closing = -(xy * vel).sum(-1, keepdims=True) / d
    pts = np.zeros((b, k, 6), dtype=np.float32)
    pts[sample, slot] = np.concatenate([xy / np.float32(10.0), vel, d / np.float32(10.0),
                                        closing], axis=1)
    mask = np.zeros((b, k), dtype=bool)
    mask[sample, slot] = True
    return pts, mask


def grid_points(grids: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`set_points` of one sample's pedestrian grids (2, n, n) float32: (points (1, k,
    6), mask (1, k))."""
    v = grids.reshape(2, -1)
    cells = np.flatnonzero(np.abs(v).sum(0) > 0)
    return set_points(np.array([len(cells)]), cells, v[:, cells].T, k)


def set_input(lidar: np.ndarray, grids: np.ndarray, goal: np.ndarray, k: int) -> SetInput:
    """The :class:`SetInput` (batch 1) of one decision's features: lidar rows (20, 80),
    pedestrian grids (2, n, n) and sub-goal (2,), float32."""
    pts, mask = grid_points(grids, k)
    return SetInput(torch.from_numpy(np.asarray(lidar, np.float32)[None]),
                    torch.from_numpy(pts), torch.from_numpy(mask),
                    torch.from_numpy(np.asarray(goal, np.float32)[None]))


class SetEncoder(nn.Module):
    """The ``cpu-set`` encoder: the lidar rows as in :class:`SplitEncoder`, the pedestrian
    grids read as a set of points (after Zaheer et al., "Deep Sets", NeurIPS 2017).

    Of the two velocity grids' occupied cells (a non-zero velocity) the ``spec.set_points``
    nearest the robot become points (x / 10, y / 10, vx, vy, distance / 10, closing speed)
    at their cell centres [m / 10 and the grids' velocity units]; an MLP of ``spec.set_width``
    maps each, and the features are their maximum (empty slots count as zero) and their
    mean. A velocity obstacle is a union over pedestrians of a function of one pedestrian's
    relative position and velocity; a max over per-pedestrian features is that shape, where
    strided convolutions must learn it from where in the grid a pedestrian falls. The same
    observation as the paper's, read differently.
    """

    def __init__(self, spec: NetworkSpec, lidar_rows: int = 20):
        super().__init__()
        l1, l2, _ = spec.widths
        self.lidar_rows, self.points = lidar_rows, spec.set_points
        self.lidar = nn.Sequential(*lidar_layers(lidar_rows, l1, l2))
        w = spec.set_width
        self.point = nn.Sequential(nn.Linear(6, w), nn.ReLU(inplace=True), nn.Linear(w, w),
                                   nn.ReLU(inplace=True))
        xy, dist, rank = _cell_geometry()
        self.register_buffer("cell_xy", xy.clone(), persistent=False)
        self.register_buffer("cell_dist", dist.clone(), persistent=False)
        self.register_buffer("cell_rank", rank.clone(), persistent=False)
        self.out_dim = l2 * (IMAGE_SIZE // 4) + 2 * w

    def pedestrian_points(self, grids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(points (B, K, 6), mask (B, K)) of the grids (B, 2, n, n): the K occupied cells
        nearest the robot, nearest first (empty slots zero and masked out).

        At batch 1, float32, without gradients and not while tracing (a planner's decision)
        the points come from :func:`set_points`: the same values in about half the time of
        the batched path's two dozen tensor operations (a trace would keep numpy's result as
        a constant)."""
        if (grids.shape[0] == 1 and grids.dtype == torch.float32
                and not torch.is_grad_enabled() and not torch.jit.is_tracing()):
            pts, mask = grid_points(grids[0].numpy(), self.points)
            return torch.from_numpy(pts), torch.from_numpy(mask)
        v = grids.flatten(2).transpose(1, 2)  # (B, n*n, 2)
        occupied = v.abs().sum(-1) > 0
        score = torch.where(occupied, -self.cell_rank, torch.full_like(self.cell_rank, -1e9))
        top, idx = torch.topk(score, self.points, dim=1)
        mask = top > -1e8
        xy = self.cell_xy[idx]
        vel = torch.gather(v, 1, idx.unsqueeze(-1).expand(-1, -1, 2))
        d = self.cell_dist[idx].unsqueeze(-1)
        closing = -(xy * vel).sum(-1, keepdim=True) / d
        pts = torch.cat([xy / 10.0, vel, d / 10.0, closing], dim=-1)
        return pts * mask.unsqueeze(-1), mask

    def encode(self, lidar: torch.Tensor, points: torch.Tensor, mask: torch.Tensor
               ) -> torch.Tensor:
        """The encoder's features of lidar rows (B, 20, 80) and pedestrian points."""
        f = self.point(points) * mask.unsqueeze(-1)
        count = mask.sum(1, keepdim=True).clamp(min=1)
        return torch.cat([self.lidar(lidar), f.max(dim=1).values, f.sum(1) / count], dim=1)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        lidar = image[:, 0, :self.lidar_rows, :].contiguous()
        return self.encode(lidar, *self.pedestrian_points(image[:, 1:]))


ENCODERS: dict[str, type[nn.Module]] = {"split": SplitEncoder, "set": SetEncoder}


def split_flat(obs: torch.Tensor, size: int = IMAGE_SIZE) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat observations (B, 3 size^2 + 2) -> image (B, 3, size, size), sub-goal (B, 2)."""
    n = CHANNELS * size * size
    return obs[:, :n].reshape(-1, CHANNELS, size, size), obs[:, n:n + 2]


class FeatureNet(nn.Module):
    """Flat observation -> the 256 policy features: backbone, concat sub-goal, FC + ReLU."""

    def __init__(self, spec: NetworkSpec):
        super().__init__()
        self.spec = spec
        self.backbone = (Backbone(spec) if spec.encoder == "resnet"
                         else ENCODERS[spec.encoder](spec))
        self.fc = nn.Sequential(nn.Linear(self.backbone.out_dim + 2, spec.feature_dim),
                                nn.ReLU(inplace=True))
        self.out_dim = spec.feature_dim

    def forward(self, obs: torch.Tensor | SetInput) -> torch.Tensor:
        """Features (B, 256) of flat observations (B, 19202), or of a :class:`SetInput`
        (the ``set`` encoder only)."""
        if isinstance(obs, SetInput):
            enc = self.backbone.encode(obs.lidar, obs.points, obs.mask)
            return self.fc(torch.cat([enc, obs.goal], dim=1))
        image, goal = split_flat(obs)
        return self.fc(torch.cat([self.backbone(image), goal], dim=1))


class ActorCritic(nn.Module):
    """The DRL-VO policy: features, actor (means and a state-independent log std), critic.

    ``critic=False`` leaves the value head out (the supervised CNN needs none).
    """

    def __init__(self, network: str | NetworkSpec = "compact", critic: bool = True,
                 log_std_init: float = -1.0):
        super().__init__()
        spec = network_spec(network) if isinstance(network, str) else network
        self.spec = spec
        self.features = FeatureNet(spec)
        self.pi = nn.Sequential(nn.Linear(spec.feature_dim, spec.actor_hidden), nn.Tanh())
        self.action = nn.Linear(spec.actor_hidden, 2)
        self.log_std = nn.Parameter(torch.full((2,), float(log_std_init)))
        self.has_critic = critic
        if critic:
            self.vf = nn.Sequential(nn.Linear(spec.feature_dim, spec.critic_hidden), nn.Tanh())
            self.value = nn.Linear(spec.critic_hidden, 1)

    def forward(self, obs: torch.Tensor | SetInput) -> torch.Tensor:
        """The mean actions (B, 2) (unclipped; the action space is [-1, 1]^2) of flat
        observations or, for the ``set`` encoder, a :class:`SetInput`."""
        return self.action(self.pi(self.features(obs)))

    def act_value(self, obs: torch.Tensor | SetInput) -> tuple[torch.Tensor, torch.Tensor]:
        if not self.has_critic:
            raise RuntimeError("this ActorCritic was built without a critic")
        f = self.features(obs)
        return self.action(self.pi(f)), self.value(self.vf(f)).squeeze(-1)

    # what PPO (navkit.learning.ppo) asks of a policy
    def policy_head(self, feats: torch.Tensor) -> torch.Tensor:
        """The mean actions (B, 2) from the features."""
        return self.action(self.pi(feats))

    def log_prob(self, mean: torch.Tensor, actions: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor]:
        """(log-density (B,), entropy (B,)) of ``actions`` (B, 2) under the Gaussian of mean
        ``mean`` and the state-independent standard deviation."""
        log_std = self.log_std
        logp = (-0.5 * ((actions - mean) / log_std.exp()) ** 2 - log_std
                - 0.5 * math.log(2 * math.pi)).sum(-1)
        entropy = (log_std + 0.5 * (1.0 + math.log(2 * math.pi))).sum().expand(mean.shape[0])
        return logp, entropy

    def imitation_loss(self, mean: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        """The imitation term: the squared distance of the means to the teacher's normalised
        actions, summed over the two and averaged over the batch."""
        return ((mean - labels) ** 2).sum(-1).mean()

    def critic_value(self, obs: torch.Tensor, feats: torch.Tensor) -> torch.Tensor:
        """Values (B,): the critic head on the policy's features, gradient stopped (value
        regression does not move the features the actor relies on)."""
        return self.value(self.vf(feats.detach())).squeeze(-1)

    def critic_parameters(self) -> list[nn.Parameter]:
        return list(self.vf.parameters()) + list(self.value.parameters())


class LinearHeadCNN(nn.Module):
    """The IROS 2021 CNN: features' backbone, concat sub-goal, a single FC -> 2."""

    def __init__(self, network: str | NetworkSpec = "compact"):
        super().__init__()
        spec = network_spec(network) if isinstance(network, str) else network
        self.backbone = Backbone(spec)
        self.head = nn.Linear(self.backbone.out_dim + 2, 2)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        image, goal = split_flat(obs)
        return self.head(torch.cat([self.backbone(image), goal], dim=1))


def fuse_batchnorm(module: nn.Module) -> nn.Module:
    """Fold every BatchNorm that directly follows a convolution in an ``nn.Sequential`` into
    the convolution (inference only: call on a module in eval mode; modifies it in place)."""
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    if module.training:
        raise ValueError("fuse_batchnorm needs a module in eval mode")
    for child in module.modules():
        if not isinstance(child, nn.Sequential):
            continue
        names = list(child._modules)
        for a, b in zip(names[:-1], names[1:], strict=True):
            conv, bn = child._modules[a], child._modules[b]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                child._modules[a] = fuse_conv_bn_eval(conv, bn)
                child._modules[b] = nn.Identity()
    return module


def cpu_capability() -> str:
    """The CPU's vector capability as torch sees it, with its bfloat16 support, e.g.
    ``AVX2, no native bfloat16`` or ``AVX512, AVX512-BF16, AMX``."""
    cap = str(torch.backends.cpu.get_cpu_capability())
    native = [name for name, ok in (("AVX512-BF16", _cpu_flag("_is_avx512_bf16_supported")),
                                    ("AMX", _cpu_flag("_is_amx_tile_supported"))) if ok]
    return ", ".join([cap, *native]) if native else f"{cap}, no native bfloat16"


def _cpu_flag(name: str) -> bool:
    fn = getattr(torch.cpu, name, None)
    return bool(fn()) if fn is not None else False


def cpu_runs_bfloat16() -> bool:
    """Whether the CPU runs bfloat16 natively (AVX512-BF16 or AMX); without it bfloat16 is
    emulated and slower than float32 (about 2x on an AVX2 CPU)."""
    return _cpu_flag("_is_avx512_bf16_supported") or _cpu_flag("_is_amx_tile_supported")


_WARNED: list[bool] = []


def _warn_bfloat16_fallback() -> None:
    if not _WARNED:
        _WARNED.append(True)
        warnings.warn("precision=bfloat16 needs native bfloat16 (AVX512-BF16 or AMX); this "
                      f"CPU has {torch.backends.cpu.get_cpu_capability()}: using float32",
                      RuntimeWarning, stacklevel=3)


def for_inference(model: nn.Module, precision: str = "float32", force: bool = False
                  ) -> Callable[[torch.Tensor], torch.Tensor]:
    """A batch-1 inference function of ``model`` (eval mode; float32 input (1, 19202), float32
    output), in ``precision``:

    - ``"float32"``: the module itself (eager; on the compact network TorchScript is slower);
    - ``"bfloat16"``: weights converted to bfloat16 in place, channels-last, traced and frozen
      with TorchScript (``torch.jit.freeze`` + ``optimize_for_inference``: oneDNN kernels,
      AMX / AVX512-BF16 where the CPU has them, fused convolution + ReLU). On this machine's
      2 cores the paper network takes about 16 ms instead of 46 ms in float32 eager (27 ms
      with autocast, 24 ms with bfloat16 weights run eagerly); actions differ from float32 by
      about 1e-2. TorchScript is deprecated in torch 2.x in favour of ``torch.compile``, which
      reaches about 10 ms here but compiles for about 30 s per process: too slow for a
      planner's reset, so TorchScript's deprecation warnings are silenced here.
      Only where the CPU runs bfloat16 natively (:func:`cpu_runs_bfloat16`); elsewhere the
      module itself (float32) after one warning, unless ``force`` (the benchmark).
    """
    if precision == "float32":
        return model
    if precision != "bfloat16":
        raise ValueError(f"unknown precision {precision!r}; known: bfloat16, float32")
    if model.training:
        raise ValueError("for_inference needs a module in eval mode")
    if not force and not cpu_runs_bfloat16():
        _warn_bfloat16_fallback()
        return model
    model = model.to(torch.bfloat16).to(memory_format=torch.channels_last)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        traced = torch.jit.trace(model, torch.zeros(1, FLAT_SIZE, dtype=torch.bfloat16))
        frozen = torch.jit.optimize_for_inference(torch.jit.freeze(traced))

    def run(obs: torch.Tensor) -> torch.Tensor:
        return frozen(obs.to(torch.bfloat16)).float()

    return run


class _SetInputPolicy(nn.Module):
    """A policy called with its :class:`SetInput`'s four tensors (what a trace takes)."""

    def __init__(self, policy: nn.Module):
        super().__init__()
        self.policy = policy

    def forward(self, lidar: torch.Tensor, points: torch.Tensor, mask: torch.Tensor,
                goal: torch.Tensor) -> torch.Tensor:
        return self.policy(SetInput(lidar, points, mask, goal))


def decision_function(model: nn.Module, precision: str = "float32"
                      ) -> Callable[[DRLVOFeatures], torch.Tensor]:
    """Batch-1 inference of a DRL-VO policy (eval mode) on one decision's features: its
    output (1, 2) float32 (call it without gradients).

    For a ``set`` encoder in float32: a frozen TorchScript trace of the policy on its
    :class:`SetInput` (:func:`set_input`), the eager module's outputs bit for bit in about
    0.4 ms against 1.0 ms (docs/learning.md, "Benchmarks"): at batch 1 the eager module's time
    goes to dispatching its few dozen operations, not to their arithmetic. The points come
    from :func:`set_points` outside the trace, so the trace holds no data as constants.
    Otherwise :func:`for_inference` in ``precision`` on the flat observation."""
    k = set_encoder_points(model)
    if k is None or precision != "float32":
        run = for_inference(model, precision)
        return lambda f: run(torch.from_numpy(f.flat())[None])

    if model.training:
        raise ValueError("decision_function needs a module in eval mode")
    example = set_input(np.zeros((DEFAULT.lidar_rows, DEFAULT.sectors), np.float32),
                        np.zeros((2, DEFAULT.grid_cells, DEFAULT.grid_cells), np.float32),
                        np.zeros(2, np.float32), k)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        frozen = torch.jit.freeze(torch.jit.trace(_SetInputPolicy(model).eval(), tuple(example)))
    return lambda f: frozen(*set_input(f.lidar, f.peds, f.goal, k))


def count_parameters(module: nn.Module) -> int:
    """Trainable parameters (BN running statistics excluded)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


__all__ = ["ActorCritic", "Backbone", "Bottleneck", "ExtraBottleneck", "FeatureNet",
           "LinearHeadCNN", "MaxPool3", "NETWORKS", "NetworkSpec", "Nearness", "SetEncoder",
           "SetInput", "SplitEncoder", "count_parameters", "cpu_capability",
           "cpu_runs_bfloat16", "decision_function", "for_inference", "fuse_batchnorm",
           "grid_points", "network_spec", "set_encoder_points", "set_input", "set_points",
           "split_flat"]
