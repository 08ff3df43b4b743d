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
:class:`~protores.errors.ProtoresError` naming the file and saying what to do, in this
module's words: a library's message is never passed on (torch's own refusal of a pickled
file suggests loading it with ``weights_only=False``, which would run the file's code).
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
    "load_weights",
    "load_tensors",
    "file_sha256",
]

CHECKPOINT_FORMAT = "protores.checkpoint/1"
# The model shipped inside the package (weights default.pt + metadata default.json).
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "models" / "default.pt"
REQUIRED_FIELDS = ("format", "architecture", "config", "skeleton")

PathLike = Union[str, os.PathLike]

# How to write a file this module reads, for the refusals that need it.
HOW_TO_WRITE = ("a checkpoint's .pt holds only tensors: write it with "
                "protores.checkpoint.save_checkpoint(path, model, metadata), which saves "
                "torch.save(model.state_dict(), 'FILE.pt') and the metadata as FILE.json")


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
    state = load_weights(weights_path)
    _check_fits(state, model, weights_path, meta_path)
    model.load_state_dict(state, strict=True)
    model.to(device)
    model.eval()
    return model, meta


def load_tensors(path: PathLike, how_to_write: str, what: str = "checkpoint weights"):
    """What ``torch.load(path, weights_only=True)`` reads (tensors, numbers, strings and
    containers of them; nothing in the file runs), with refusals in this module's words:
    a file of pickled Python objects is refused as not plain, a damaged one as unreadable,
    each followed by ``how_to_write`` (how to make a file that loads)."""
    try:
        return torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a damaged file
        # torch's refusal of a pickled object (its message advises weights_only=False)
        if "weights_only" in str(exc) or "WeightsUnpickler" in str(exc):
            raise ProtoresError(f"{path}: refused: not a plain weights file (it holds pickled Python objects, "
                                f"and loading those can run code); {how_to_write}") from None
        raise ProtoresError(f"{path}: cannot read {what}: not a complete file written by torch.save "
                            f"(truncated, damaged or another kind of file); {how_to_write}") from None


def load_weights(path: PathLike) -> Dict[str, torch.Tensor]:
    """The tensors of a weights file (``torch.load(weights_only=True)``: nothing in the file
    runs), checked to be finite.

    Raises :class:`ProtoresError` naming the file: refused if it holds pickled Python
    objects (code could run on loading), unreadable if it is damaged or not a torch file,
    refused if a tensor holds NaN or infinity.
    """
    path = Path(path)
    state = load_tensors(path, HOW_TO_WRITE)
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        raise ProtoresError(f"{path}: expected a state dict of tensors (names to tensors); {HOW_TO_WRITE}")
    for name, tensor in state.items():
        # What a diverged run writes: it would load, run and answer NaN.
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            bad = int((~torch.isfinite(tensor)).sum())
            raise ProtoresError(f"{path}: tensor '{name}' holds {bad} non-finite value(s) "
                                "(NaN or infinity: a diverged training run?); refusing to load it")
    return state


def _check_fits(state: Dict[str, torch.Tensor], model: nn.Module, weights_path: Path, meta_path: Path) -> None:
    """Raise a :class:`ProtoresError` listing what differs if ``state`` does not fit ``model``
    (names missing, names extra, shapes) — the model ``meta_path`` describes."""
    expected = model.state_dict()
    missing = [name for name in expected if name not in state]
    extra = [name for name in state if name not in expected]
    shapes = [f"{name} {tuple(state[name].shape)} where the model has {tuple(tensor.shape)}"
              for name, tensor in expected.items() if name in state and state[name].shape != tensor.shape]
    problems = []
    for label, names in (("missing", missing), ("not in the model", extra), ("other shapes", shapes)):
        if names:
            shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
            problems.append(f"{label}: {shown}")
    if problems:
        raise ProtoresError(f"{weights_path}: weights do not fit the model described in {meta_path.name} "
                            f"({'; '.join(problems)}): the .pt and .json are from different checkpoints?")
