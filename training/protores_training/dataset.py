"""Pose datasets on disk: the format and its loader (what training and evaluation read).

The builder (``protores data build``) is :mod:`protores_training.dataset_builder`.
A dataset folder holds:

* ``skeleton.json`` — the :class:`protores.skeleton.Skeleton` of the kept joints.
* ``manifest.json`` — source files (sha256, frame counts, split), options used, counts.
* ``train.npz``, ``val.npz``, ``test.npz`` — one split each, with

  - ``local_rotations`` ``(F, J, 4)`` float32 quaternions ``(x, y, z, w)``, ``w >= 0``
    (each joint in its parent's frame; the root's is its world rotation),
  - ``root_positions`` ``(F, 3)`` float32, metres,
  - ``global_positions`` ``(F, J, 3)`` float32, metres (FK of the two above, computed
    in float64 before rounding),
  - ``clip_ids`` ``(F,)`` int32, the index of the frame's clip in ``manifest["clips"]``,
  - ``source_frames`` ``(F,)`` float64, the frame's index in its BVH file (fractional
    when interpolated), so every stored frame can be traced back to its source line.

Conventions: right-handed, Y up, metres (see :mod:`protores.rotations`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Union

import numpy as np

from protores.errors import ProtoresError
from protores.jsonfile import read_json
from protores.skeleton import Skeleton, SkeletonError

from .npzfile import read_npz

__all__ = ["PoseSplit", "load_split", "SPLITS", "ARRAY_FIELDS", "STORED_FIELDS", "DATASET_FORMAT"]

DATASET_FORMAT = "protores.dataset/1"

SPLITS = ("train", "val", "test")
# field name -> (dtype kind, trailing shape with "J" for the joint count)
ARRAY_FIELDS = {
    "local_rotations": ("f", ("J", 4)),
    "root_positions": ("f", (3,)),
    "global_positions": ("f", ("J", 3)),
    "clip_ids": ("i", ()),
}
# Every array a split file holds, in the order the builder writes them.
STORED_FIELDS = tuple(ARRAY_FIELDS) + ("source_frames",)


@dataclass
class PoseSplit:
    """One split of a dataset, as numpy arrays (see the module docstring for shapes)."""

    skeleton: Skeleton
    local_rotations: np.ndarray
    root_positions: np.ndarray
    global_positions: np.ndarray
    clip_ids: np.ndarray
    manifest: Dict
    source_frames: Optional[np.ndarray] = None  # (F,) float64 frame index in the BVH file

    @property
    def num_frames(self) -> int:
        return int(self.local_rotations.shape[0])


def _read_json(path: Path) -> Dict:
    return read_json(path, missing_hint="is this a folder made by 'protores data build'?")


def load_split(data_dir: Union[str, Path], split: str) -> PoseSplit:
    """Load split ``"train"``, ``"val"`` or ``"test"`` of the dataset in ``data_dir``.

    Raises :class:`ProtoresError` naming the file and field when anything is missing or
    has the wrong shape or type.
    """
    data_dir = Path(data_dir)
    if split not in SPLITS:
        raise ProtoresError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    if not data_dir.is_dir():
        raise ProtoresError(f"{data_dir}: no such dataset folder")
    skeleton_path = data_dir / "skeleton.json"
    try:
        skeleton = Skeleton.from_dict(_read_json(skeleton_path))
    except SkeletonError as exc:
        raise ProtoresError(f"{skeleton_path}: {exc}") from None
    manifest = _read_json(data_dir / "manifest.json")

    path = data_dir / f"{split}.npz"
    if not path.is_file():
        raise ProtoresError(f"{path}: missing")
    arrays = read_npz(path, "make the dataset again with 'protores data build'",
                      names=tuple(ARRAY_FIELDS) + ("source_frames",))

    num_joints = skeleton.num_joints
    frames = None
    for name, (kind, trailing) in ARRAY_FIELDS.items():
        if name not in arrays:
            raise ProtoresError(f"{path}: lacks the array {name!r}")
        array = arrays[name]
        expected = tuple(num_joints if d == "J" else d for d in trailing)
        if array.dtype.kind != kind or array.shape[1:] != expected:
            raise ProtoresError(
                f"{path}: {name!r} has shape {array.shape} dtype {array.dtype};"
                f" expected (F, {', '.join(map(str, expected))}) of kind {kind!r}"
            )
        if frames is None:
            frames = array.shape[0]
        elif array.shape[0] != frames:
            raise ProtoresError(f"{path}: {name!r} has {array.shape[0]} frames, others {frames}")
    return PoseSplit(
        skeleton=skeleton,
        local_rotations=arrays["local_rotations"],
        root_positions=arrays["root_positions"],
        global_positions=arrays["global_positions"],
        clip_ids=arrays["clip_ids"],
        manifest=manifest,
        source_frames=arrays.get("source_frames"),
    )
