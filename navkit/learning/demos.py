"""Labelled samples, stored compactly: what the imitation stages and PPO's rollouts record.

A sample is the learner's DRL-VO observation of one decision and a normalised action (the
teacher's label, :mod:`navkit.learning.imitation`). Storage (:class:`DemoBuffer`, ``.npz``
shards read by :class:`DemoSet`): the lidar rows (20 x 80, float16), the sub-goal, the
occupied pedestrian cells as a sparse list, the action and the episode (leg) index;
:meth:`DemoSet.batch` rebuilds the flat network input.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navkit.learning.features import DRLVOFeatures, flat_from_parts


class DemoBuffer:
    """Accumulates (features, action) pairs compactly."""

    def __init__(self) -> None:
        self.lidar: list[np.ndarray] = []
        self.goal: list[np.ndarray] = []
        self.action: list[np.ndarray] = []
        self.episode: list[int] = []
        self.ped_counts: list[int] = []
        self.ped_rc: list[np.ndarray] = []
        self.ped_v: list[np.ndarray] = []
        self.current_episode = 0

    def __len__(self) -> int:
        return len(self.action)

    def add(self, f: DRLVOFeatures, action: np.ndarray) -> None:
        self.lidar.append(f.lidar.astype(np.float16))
        self.goal.append(np.asarray(f.goal, dtype=np.float32))
        self.action.append(np.asarray(action, dtype=np.float32))
        self.episode.append(self.current_episode)
        occ = np.argwhere((f.peds[0] != 0) | (f.peds[1] != 0))
        self.ped_counts.append(occ.shape[0])
        self.ped_rc.append(occ.astype(np.int16))
        self.ped_v.append(f.peds[:, occ[:, 0], occ[:, 1]].T.astype(np.float32))

    def arrays(self) -> dict[str, np.ndarray]:
        offsets = np.zeros(len(self.ped_counts) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum(self.ped_counts)
        return {"lidar": np.stack(self.lidar) if self.lidar else np.zeros((0, 20, 80),
                                                                           np.float16),
                "goal": np.asarray(self.goal, dtype=np.float32).reshape(-1, 2),
                "action": np.asarray(self.action, dtype=np.float32).reshape(-1, 2),
                "episode": np.asarray(self.episode, dtype=np.int32),
                "ped_offsets": offsets,
                "ped_rc": (np.concatenate(self.ped_rc) if self.ped_rc
                           else np.zeros((0, 2), np.int16)).reshape(-1, 2),
                "ped_v": (np.concatenate(self.ped_v) if self.ped_v
                          else np.zeros((0, 2), np.float32)).reshape(-1, 2)}


class DemoSet:
    """Samples loaded from one or more ``.npz`` shards (written from :meth:`DemoBuffer.arrays`)."""

    def __init__(self, arrays: dict[str, np.ndarray], grid_cells: int = 80):
        self.lidar = arrays["lidar"]
        self.goal = arrays["goal"]
        self.action = arrays["action"]
        self.episode = arrays["episode"]
        self.ped_offsets = arrays["ped_offsets"]
        self.ped_rc = arrays["ped_rc"]
        self.ped_v = arrays["ped_v"]
        self.grid_cells = grid_cells

    @classmethod
    def load(cls, paths: Sequence[Path | str]) -> DemoSet:
        return cls.merge([dict(np.load(p)) for p in paths])

    @classmethod
    def merge(cls, parts: Sequence[dict[str, np.ndarray]]) -> DemoSet:
        """One set of the shards' arrays (as :meth:`DemoBuffer.arrays` wrote them), episodes
        renumbered in order."""
        if not parts:
            raise ValueError("no demonstration files given")
        if len(parts) == 1:
            return cls(parts[0])
        out: dict[str, np.ndarray] = {}
        ep_base = 0
        ped_base = 0
        offs = [np.zeros(1, dtype=np.int64)]
        for p in parts:
            p = dict(p)
            p["episode"] = p["episode"] + ep_base
            ep_base = int(p["episode"].max()) + 1 if len(p["episode"]) else ep_base
            offs.append(p["ped_offsets"][1:] + ped_base)
            ped_base += int(p["ped_offsets"][-1])
            for k in ("lidar", "goal", "action", "episode", "ped_rc", "ped_v"):
                out.setdefault(k, []).append(p[k])  # type: ignore[arg-type]
        merged = {k: np.concatenate(v) for k, v in out.items()}  # type: ignore[arg-type]
        merged["ped_offsets"] = np.concatenate(offs)
        return cls(merged)

    def __len__(self) -> int:
        return int(self.action.shape[0])

    def split(self, val_share: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Train and validation sample indices, split by whole episodes."""
        eps = np.unique(self.episode)
        rng = np.random.default_rng(seed)
        rng.shuffle(eps)
        n_val = max(1, int(round(val_share * len(eps)))) if len(eps) > 1 else 0
        val_eps = set(eps[:n_val].tolist())
        is_val = np.array([e in val_eps for e in self.episode.tolist()], dtype=bool)
        return np.flatnonzero(~is_val), np.flatnonzero(is_val)

    def cells(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The occupied pedestrian cells of samples ``idx``: (counts (B,), the sample of each
        cell (N,), its (row, col) (N, 2) int64, its velocity (N, 2) float32), grouped by
        sample in the order of ``idx``."""
        idx = np.asarray(idx, dtype=np.int64)
        lo, hi = self.ped_offsets[idx], self.ped_offsets[idx + 1]
        counts = hi - lo
        total = int(counts.sum())
        row = np.repeat(np.arange(len(idx)), counts)
        src = np.repeat(lo - np.cumsum(counts) + counts, counts) + np.arange(total)
        return counts, row, self.ped_rc[src].astype(np.int64), self.ped_v[src]

    def peds(self, idx: np.ndarray) -> np.ndarray:
        """The pedestrian grids (B, 2, n, n) of samples ``idx``, rebuilt from the sparse
        cells."""
        n = self.grid_cells
        out = np.zeros((len(idx), 2, n, n), dtype=np.float32)
        _, row, rc, v = self.cells(idx)
        out[row, 0, rc[:, 0], rc[:, 1]] = v[:, 0]
        out[row, 1, rc[:, 0], rc[:, 1]] = v[:, 1]
        return out

    def batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(flat observations (B, 19202) float32, actions (B, 2)) of samples ``idx``."""
        idx = np.asarray(idx)
        flat = flat_from_parts(self.lidar[idx].astype(np.float32), self.peds(idx),
                               self.goal[idx])
        return flat, self.action[idx]

    def network_input(self, idx: np.ndarray, points: int | None = None) -> Any:
        """The network input of samples ``idx`` as tensors: the flat observations, or with
        ``points`` (the set encoder's K) its :class:`~navkit.learning.networks.SetInput`,
        computed from the stored cells without the images (the same features, bit for bit,
        at a fraction of the cost)."""
        import torch

        if points is None:
            return torch.from_numpy(self.batch(idx)[0])
        from navkit.learning.networks import SetInput, set_points

        idx = np.asarray(idx)
        counts, _, rc, v = self.cells(idx)
        pts, mask = set_points(counts, rc[:, 0] * self.grid_cells + rc[:, 1], v, points)
        return SetInput(torch.from_numpy(self.lidar[idx].astype(np.float32)),
                        torch.from_numpy(pts), torch.from_numpy(mask),
                        torch.from_numpy(self.goal[idx]))


__all__ = ["DemoBuffer", "DemoSet"]
