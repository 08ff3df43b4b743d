"""Checkpoint files: a plain tensor state dict plus JSON metadata.

A checkpoint named ``FILE`` is the pair

* ``FILE.pt`` — the model's ``state_dict()`` (tensors only) written by ``torch.save``
  and read with ``torch.load(..., weights_only=True)``, so loading never runs code from
  the file (this works on every torch >= 1.13);
* ``FILE.json`` — metadata: ``format``, ``architecture`` (a name in
  :data:`protores.networks.ARCHITECTURES`), ``config`` (the model's settings), ``skeleton``
  (:meth:`protores.skeleton.Skeleton.to_dict`), ``weights_sha256`` (of ``FILE.pt``),
  ``data_manifest_sha256``, ``training_command``, ``steps``, ``batch_size``,
  ``metrics`` and ``project_version`` (whatever the trainer knows; only the first four
  are required to load).

Every failure to load (missing file, truncated or corrupt weights, a JSON that is not a
checkpoint, weights that do not fit the described model) is a
:class:`~protores.errors.ProtoresError` naming the file.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Dict, Tuple, Union

import torch
from torch import nn

from . import __version__
from .errors import ProtoresError
from .files import file_sha256  # re-exported: training and tests import it from here
from .jsonfile import read_json
from .networks import ARCHITECTURES, find_architecture
from .skeleton import Skeleton, SkeletonError

__all__ = [
    "CHECKPOINT_FORMAT",
    "DEFAULT_CHECKPOINT",
    "checkpoint_paths",
    "save_checkpoint",
    "load_checkpoint",
    "read_metadata",
    "file_sha256",
]

CHECKPOINT_FORMAT = "protores.checkpoint/1"
# The model shipped inside the package (weights default.pt + metadata default.json).
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "models" / "default.pt"
REQUIRED_FIELDS = ("format", "architecture", "config", "skeleton")

PathLike = Union[str, os.PathLike]


def checkpoint_paths(path: PathLike) -> Tuple[Path, Path]:
    """``(weights .pt, metadata .json)`` for ``path`` given with or without a suffix."""
    path = Path(path)
    if path.suffix in (".pt", ".json"):
        path = path.with_suffix("")
    return path.with_name(path.name + ".pt"), path.with_name(path.name + ".json")


def _plain_state_dict(model: nn.Module) -> Dict[str, torch.Tensor]:
    # Unwrap DDP and detach to plain CPU tensors so the file holds nothing but tensors.
    module = getattr(model, "module", model)
    return {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}


def save_checkpoint(path: PathLike, model: nn.Module, metadata: Dict) -> Tuple[Path, Path]:
    """Write ``model``'s weights and ``metadata`` as ``path.pt`` + ``path.json``.

    ``metadata`` must name ``architecture`` and ``config``; ``skeleton`` may be a
    :class:`Skeleton` or its dict (taken from ``model.skeleton`` when absent). Files are
    written to temporaries and renamed, so a crash never leaves a half-written pair.
    Returns the two paths.
    """
    weights_path, meta_path = checkpoint_paths(path)
    weights_path.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(metadata)
    module = getattr(model, "module", model)
    skeleton = meta.get("skeleton", getattr(module, "skeleton", None))
    if isinstance(skeleton, Skeleton):
        skeleton = skeleton.to_dict()
    if skeleton is None:
        raise ValueError("checkpoint metadata needs a skeleton")
    for key in ("architecture", "config"):
        if key not in meta:
            raise ValueError(f"checkpoint metadata needs {key!r}")
    meta["skeleton"] = skeleton
    meta["format"] = CHECKPOINT_FORMAT
    meta.setdefault("project_version", __version__)

    tmp_weights = weights_path.with_name(weights_path.name + ".tmp")
    torch.save(_plain_state_dict(model), tmp_weights)
    meta["weights_sha256"] = file_sha256(tmp_weights)
    tmp_meta = meta_path.with_name(meta_path.name + ".tmp")
    tmp_meta.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    os.replace(tmp_weights, weights_path)
    os.replace(tmp_meta, meta_path)
    return weights_path, meta_path


def read_metadata(path: PathLike) -> Dict:
    """The JSON metadata of checkpoint ``path`` (checked for the required fields)."""
    _, meta_path = checkpoint_paths(path)
    if not meta_path.is_file():
        raise ProtoresError(f"{meta_path}: checkpoint metadata file not found")
    meta = read_json(meta_path, "checkpoint metadata")
    if not isinstance(meta, dict):
        raise ProtoresError(f"{meta_path}: expected a JSON object")
    missing = [k for k in REQUIRED_FIELDS if k not in meta]
    if missing:
        raise ProtoresError(f"{meta_path}: not a ProtoRes checkpoint (missing field(s) {', '.join(missing)})")
    if meta["format"] != CHECKPOINT_FORMAT:
        raise ProtoresError(f"{meta_path}: unsupported checkpoint format {meta['format']!r} "
                            f"(this version reads {CHECKPOINT_FORMAT!r})")
    return meta


def _architecture(name: str, meta_path: Path):
    cls = find_architecture(name)
    if cls is None:
        raise ProtoresError(f"{meta_path}: field 'architecture': unknown architecture {name!r} "
                            f"(known: {sorted(ARCHITECTURES)})")
    return cls


def load_checkpoint(path: PathLike, device: Union[str, torch.device] = "cpu") -> Tuple[nn.Module, Dict]:
    """Rebuild the model saved at ``path``; returns ``(model in eval mode, metadata)``."""
    weights_path, meta_path = checkpoint_paths(path)
    meta = read_metadata(path)
    if not weights_path.is_file():
        raise ProtoresError(f"{weights_path}: checkpoint weights file not found")
    expected = meta.get("weights_sha256")
    if expected and file_sha256(weights_path) != expected:
        raise ProtoresError(f"{weights_path}: weights do not match {meta_path.name} "
                            "(sha256 differs: truncated, corrupt or from another checkpoint)")
    try:
        skeleton = Skeleton.from_dict(meta["skeleton"])
    except (SkeletonError, TypeError, ValueError) as exc:
        raise ProtoresError(f"{meta_path}: field 'skeleton': {exc}") from None
    cls = _architecture(str(meta["architecture"]), meta_path)
    try:
        model = cls(dict(meta["config"]), skeleton)
    except ProtoresError as exc:
        raise ProtoresError(f"{meta_path}: field 'config': {exc}") from None
    try:
        state = torch.load(str(weights_path), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a damaged file
        raise ProtoresError(f"{weights_path}: cannot read checkpoint weights ({type(exc).__name__}: {exc})") from None
    if not isinstance(state, dict):
        raise ProtoresError(f"{weights_path}: expected a state dict of tensors")
    for name, tensor in state.items():
        # What a diverged run writes: it would load, run and answer NaN.
        if isinstance(tensor, torch.Tensor) and tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            bad = int((~torch.isfinite(tensor)).sum())
            raise ProtoresError(f"{weights_path}: tensor '{name}' holds {bad} non-finite value(s) "
                                "(NaN or infinity: a diverged training run?); refusing to load it")
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        raise ProtoresError(f"{weights_path}: weights do not fit the model described in "
                            f"{meta_path.name}: {' '.join(first[:3])}") from None
    model.to(device)
    model.eval()
    return model, meta
