"""The weight files of the learned planners (:mod:`navkit.learning.policies`): reading and
verifying them, writing them, and their manifest.

Weight files (``navkit/learning/weights/<kind>-<network>.pt``) are torch files read with
``torch.load(weights_only=True)``: a dict with ``format``, ``kind``, ``network``, ``features``
(the :class:`~navkit.learning.features.FeatureConfig` used in training) and ``state_dict``
(an :class:`~navkit.learning.networks.ActorCritic`). ``manifest.json`` next to them records
each file's sha256, network, training configuration, steps, wall time and the evaluation
that selected it. Every file is verified before use (:func:`load_policy`): each record of
the archive against its CRC-32, every weight finite and of plausible magnitude, the shapes
against the network, the planner kind it was trained for, and its sha256 against any
manifest beside it that lists it. Any unreadable or mismatched file raises
:class:`WeightsError` naming the file.

torch is imported by the functions that read or write a file, not when this module is
imported.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from navkit.learning import WEIGHTS_DIR
from navkit.learning.a1 import A1_KINDS, A1ObservationConfig
from navkit.learning.features import FeatureConfig

FORMAT = "navkit.learning/1"
#: the network of the shipped default weights
DEFAULT_NETWORK = "cpu-set"
MANIFEST = "manifest.json"
KINDS = ("drlvo", "drl", "cnn", "a1-rd", "a1-rc")


class WeightsError(ValueError):
    """A weight file that cannot be used: missing, unreadable, corrupt or mismatched."""


def sha256_file(path: Path | str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_manifest(directory: Path | str = WEIGHTS_DIR) -> dict[str, Any]:
    """The manifest of a weights folder (``{"files": {}}`` when there is none)."""
    path = Path(directory) / MANIFEST
    if not path.exists():
        return {"files": {}}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise WeightsError(f"weights manifest {path} is unreadable: {exc}") from exc
    data.setdefault("files", {})
    return data


def write_manifest_entry(path: Path | str, entry: dict[str, Any]) -> None:
    """Record ``path`` (its sha256 added) in the manifest of its folder."""
    p = Path(path)
    man = read_manifest(p.parent)
    man["files"][p.name] = {"sha256": sha256_file(p), **entry}
    (p.parent / MANIFEST).write_text(json.dumps(man, indent=2, sort_keys=True) + "\n",
                                     encoding="utf-8")


def default_weights(kind: str, network: str) -> Path:
    return WEIGHTS_DIR / f"{kind}-{network}.pt"


def shipped_networks(kind: str) -> list[str]:
    """The networks navkit ships a ``kind`` weight file for (``<kind>-<network>.pt``)."""
    names = {p.stem[len(kind) + 1:] for p in WEIGHTS_DIR.glob(f"{kind}-*.pt")}
    return sorted(n for n in names if not n.startswith("barn-"))


def save_policy(model: Any, path: Path | str, kind: str, features: FeatureConfig,
                extra: dict[str, Any] | None = None) -> Path:
    """Write an ActorCritic as a weight file (no manifest entry; see write_manifest_entry)."""
    import torch

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    payload = {"format": FORMAT, "kind": kind, "network": model.spec.name,
               "critic": bool(model.has_critic), "features": features.to_dict(),
               "state_dict": state, "extra": dict(extra or {})}
    tmp = p.with_suffix(p.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(p)
    return p


#: a weight of a trained policy larger than this in magnitude is damage, not training
#: (the shipped networks' largest is about 1)
MAX_ABS_WEIGHT = 1e6


def check_manifests(path: Path) -> None:
    """Raise :class:`WeightsError` when ``path`` is listed, with another sha256, in any
    manifest beside it (``manifest*.json`` in its folder)."""
    digest = None
    for man_path in sorted(path.parent.glob("manifest*.json")):
        man = _read_json_manifest(man_path)
        entry = man["files"].get(path.name) if isinstance(man.get("files"), dict) else None
        if not isinstance(entry, dict):
            continue
        digest = digest or sha256_file(path)
        if entry.get("sha256") != digest:
            raise WeightsError(f"weights file {path} does not match the sha256 recorded in "
                               f"{man_path}: the file is corrupt or was replaced")


def _read_json_manifest(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise WeightsError(f"weights manifest {path} is unreadable: {exc}") from exc
    return data if isinstance(data, dict) else {}


def check_archive(path: Path) -> None:
    """Every record of a torch (zip) file against its CRC-32: bytes changed anywhere in the
    tensor data are found before the file is read (torch itself does not check)."""
    import zipfile

    if not zipfile.is_zipfile(path):
        return  # not a zip archive: torch.load reports it
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
    except (zipfile.BadZipFile, OSError, RuntimeError, ValueError, EOFError) as exc:
        raise WeightsError(f"weights file {path} is corrupt: {type(exc).__name__}: "
                           f"{str(exc).splitlines()[0][:200] if str(exc) else ''}") from exc
    if bad is not None:
        raise WeightsError(f"weights file {path} is corrupt: record {bad!r} fails its CRC "
                           "check (bytes were changed)")


def check_values(path: Path, state: Any) -> None:
    """Every tensor of a state dict finite and within :data:`MAX_ABS_WEIGHT`."""
    import torch

    if not isinstance(state, dict):
        raise WeightsError(f"weights file {path} is not a navkit policy file (its state_dict "
                           "is not a mapping)")
    for name, value in state.items():
        if not isinstance(value, torch.Tensor):
            raise WeightsError(f"weights file {path}: {name!r} is not a tensor")
        if not value.is_floating_point() or value.numel() == 0:
            continue
        v = value.detach().float()
        if not bool(torch.isfinite(v).all()):
            raise WeightsError(f"weights file {path}: tensor {name!r} holds non-finite "
                               "values (NaN or inf)")
        big = float(v.abs().max())
        if big > MAX_ABS_WEIGHT:
            raise WeightsError(f"weights file {path}: tensor {name!r} holds {big:.3g}, "
                               f"beyond {MAX_ABS_WEIGHT:g} in magnitude: the file is damaged")


def load_policy(path: Path | str, network: str | None = None, kind: str | None = None,
                check_manifest: bool = True) -> tuple[Any, Any, dict[str, Any]]:
    """(the policy in eval mode, its observation configuration, the file's payload without
    weights): an ActorCritic and its FeatureConfig for drlvo, drl and cnn, an
    :class:`~navkit.learning.a1_networks.A1Network` and its
    :class:`~navkit.learning.a1.A1ObservationConfig` for a1-rd and a1-rc.

    ``network`` / ``kind``, when given, must match the file's. Raises :class:`WeightsError`
    naming the file when it is missing, not a navkit weight file, corrupt (a record failing
    its CRC-32, a non-finite weight or one beyond :data:`MAX_ABS_WEIGHT`), of an unknown kind,
    of another architecture (shapes that do not fit the network), or (with
    ``check_manifest``) differs from the sha256 recorded in any manifest beside it.
    """
    import torch

    p = Path(path)
    if not p.is_file():
        raise WeightsError(f"weights file {p} not found")
    if check_manifest:
        check_manifests(p)
    check_archive(p)
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a damaged file
        raise WeightsError(f"weights file {p} is corrupt or not a torch file: "
                           f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise WeightsError(f"weights file {p} is not a navkit policy file (expected a dict "
                           f"with format {FORMAT!r})")
    if payload.get("kind") not in KINDS:
        raise WeightsError(f"weights file {p} holds weights of unknown kind "
                           f"{payload.get('kind')!r} (expected one of {', '.join(KINDS)})")
    file_net = str(payload.get("network"))
    if network is not None and file_net != network:
        raise WeightsError(f"weights file {p} holds a {file_net!r} network, but the "
                           f"{network!r} network was requested")
    if kind is not None and payload.get("kind") != kind:
        raise WeightsError(f"weights file {p} holds {payload.get('kind')!r} weights, not "
                           f"{kind!r}")
    check_values(p, payload.get("state_dict"))
    model, feats = _model_of(p, str(payload["kind"]), file_net, bool(payload.get("critic", True)),
                             dict(payload.get("features") or {}))
    try:
        model.load_state_dict(payload["state_dict"], strict=True)
    except (RuntimeError, KeyError, TypeError) as exc:
        msg = str(exc).replace("\n", " ")[:400]
        raise WeightsError(f"weights file {p} does not fit the {file_net!r} network: "
                           f"{msg}") from exc
    model.eval()
    info = {k: v for k, v in payload.items() if k != "state_dict"}
    return model, feats, info


def _model_of(path: Path, kind: str, network: str, critic: bool, features: dict[str, Any]
              ) -> tuple[Any, Any]:
    """(an untrained network of a weight file's kind and network, its observation
    configuration); :class:`WeightsError` for a network the kind does not have."""
    if kind in A1_KINDS:
        from navkit.learning.a1_networks import A1_NETWORK, A1Network

        if network != A1_NETWORK:
            raise WeightsError(f"weights file {path}: {kind} weights need the {A1_NETWORK!r} "
                               f"network, the file names {network!r}")
        return A1Network(kind, critic=critic), A1ObservationConfig.from_dict(features)
    from navkit.learning.networks import ActorCritic, network_spec

    try:
        spec = network_spec(network)
    except ValueError as exc:
        raise WeightsError(f"weights file {path}: {exc}") from exc
    return ActorCritic(spec, critic=critic), FeatureConfig.from_dict(features)


__all__ = ["FORMAT", "KINDS", "MAX_ABS_WEIGHT", "WeightsError", "check_archive",
           "check_manifests", "check_values", "default_weights", "load_policy",
           "read_manifest", "save_policy", "sha256_file", "write_manifest_entry"]
