"""Eval sets: the frozen accuracy test files that ``protores eval`` scores, and their reader.

An eval set is a folder made once from a dataset split (normally ``test``) with a fixed
seed (``protores evalset make``, :mod:`protores_training.eval_set_maker`) and then never
changed, so every method is scored on exactly the same requests. (They are not the
speed scripts ``benchmarks/bench_*.py``; the repository's CMU eval sets live in
``eval_sets/cmu-test/`` and ``eval_sets/cmu-editing/``.) The format is documented in
``docs/eval-set-format.md``; in short, each file ``NAME.npz`` holds an
:class:`~protores.effectors.EffectorBatch` (``joint_ids``, ``types``, ``data``,
``tolerances``, ``weights``) plus the ground-truth pose (``local_rotations`` xyzw,
``root_positions``, ``global_positions``) and ``frame_indices`` into the split;
``NAME.json`` is its header, and ``eval_set.json`` (:data:`INDEX_FILE`) lists the files
with the skeleton they belong to. Editing-scenario files
(:mod:`protores_training.scenario_maker`) may add the arrays of :data:`OPTIONAL_ARRAYS`
(``sequence_ids``, ``step_indices``, ``focus_effector``); a file without them loads as
before.

Conventions: right-handed, Y up, metres, quaternions ``(x, y, z, w)``.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Union

import numpy as np
import torch

from protores.effectors import EffectorBatch
from protores.errors import ProtoresError
from protores.jsonfile import read_json
from protores.skeleton import Skeleton, SkeletonError

from .npzfile import read_npz

__all__ = [
    "EVAL_SET_FORMAT",
    "INDEX_FILE",
    "ARRAY_ORDER",
    "OPTIONAL_ARRAYS",
    "EvalFile",
    "load_eval_set",
    "load_eval_file",
    "skeleton_sha256",
    "read_eval_json",
]

EVAL_SET_FORMAT = "protores.eval_set/1"
INDEX_FILE = "eval_set.json"
# What folders made before the format had its name hold instead (refused, with a way out).
_EARLIER_INDEX_FILE = "benchmark.json"
# The arrays of one file, in the order the maker writes them.
ARRAY_ORDER = (
    "joint_ids",
    "types",
    "data",
    "tolerances",
    "weights",
    "local_rotations",
    "root_positions",
    "global_positions",
    "frame_indices",
)
# Additive arrays (each ``(P,)`` int64, written after :data:`ARRAY_ORDER` when present):
# ``sequence_ids`` and ``step_indices`` put the rows of a sequence file (a drag, a sweep)
# in order; ``focus_effector`` is the column of the effector a scenario is about (the
# dragged one, the swept look-at, the out-of-reach hand), -1 where none.
OPTIONAL_ARRAYS = ("sequence_ids", "step_indices", "focus_effector")


def skeleton_sha256(skeleton: Skeleton) -> str:
    """sha256 of the skeleton's canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(skeleton.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class EvalFile:
    """One frozen eval-set file: requests plus the ground-truth poses they came from.

    ``effectors`` is float32 on the CPU; ``local_rotations`` ``(P, J, 4)`` xyzw,
    ``root_positions`` ``(P, 3)``, ``global_positions`` ``(P, J, 3)`` are float32 numpy
    arrays (metres); ``header`` is the file's JSON header. ``sequence_ids``,
    ``step_indices`` and ``focus_effector`` (``(P,)`` int64) are ``None`` unless the file
    stores them (:data:`OPTIONAL_ARRAYS`).
    """

    name: str
    header: Dict
    effectors: EffectorBatch
    local_rotations: np.ndarray
    root_positions: np.ndarray
    global_positions: np.ndarray
    frame_indices: np.ndarray
    sequence_ids: Optional[np.ndarray] = None
    step_indices: Optional[np.ndarray] = None
    focus_effector: Optional[np.ndarray] = None

    @property
    def num_poses(self) -> int:
        return int(self.root_positions.shape[0])

    @property
    def is_sequence(self) -> bool:
        """Whether the rows are steps of sequences (solved in order, each from the last)."""
        return self.sequence_ids is not None and self.step_indices is not None

    def subset(self, count: int) -> "EvalFile":
        """The first ``count`` poses (for quick checks)."""
        e = self.effectors
        return EvalFile(
            self.name,
            self.header,
            EffectorBatch(e.joint_ids[:count], e.types[:count], e.data[:count], e.tolerances[:count], e.weights[:count]),
            self.local_rotations[:count],
            self.root_positions[:count],
            self.global_positions[:count],
            self.frame_indices[:count],
            *(None if a is None else a[:count] for a in (self.sequence_ids, self.step_indices, self.focus_effector)),
        )


def read_eval_json(path: Path) -> Dict:
    """An eval set's JSON (index or header); a missing file says how to make one."""
    return read_json(path, missing_hint="make the folder with 'protores evalset make'")


def load_eval_file(npz_path: Union[str, Path], skeleton: Optional[Skeleton] = None) -> EvalFile:
    """Read one eval-set ``.npz`` and its ``.json`` header, checking shapes and ids."""
    npz_path = Path(npz_path)
    header = read_eval_json(npz_path.with_suffix(".json"))
    if header.get("format") != EVAL_SET_FORMAT:
        raise ProtoresError(f"{npz_path.with_suffix('.json')}: format {header.get('format')!r}, expected {EVAL_SET_FORMAT!r}")
    arrays = read_npz(npz_path, "make the eval set again with 'protores evalset make'")
    missing = [name for name in ARRAY_ORDER if name not in arrays]
    if missing:
        raise ProtoresError(f"{npz_path}: lacks the arrays {missing}")
    p, n = arrays["joint_ids"].shape
    expected = {"types": (p, n), "data": (p, n, 6), "tolerances": (p, n), "weights": (p, n),
                "root_positions": (p, 3), "frame_indices": (p,)}
    expected.update({name: (p,) for name in OPTIONAL_ARRAYS if name in arrays})
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise ProtoresError(f"{npz_path}: {name!r} has shape {arrays[name].shape}, expected {shape}")
    if skeleton is not None:
        j = skeleton.num_joints
        if arrays["local_rotations"].shape != (p, j, 4) or arrays["global_positions"].shape != (p, j, 3):
            raise ProtoresError(f"{npz_path}: pose arrays do not match the {j}-joint skeleton")
        if arrays["joint_ids"].size and (arrays["joint_ids"].min() < 0 or arrays["joint_ids"].max() >= j):
            raise ProtoresError(f"{npz_path}: 'joint_ids' outside 0..{j - 1}")
    effectors = EffectorBatch(
        torch.from_numpy(arrays["joint_ids"].astype(np.int64)),
        torch.from_numpy(arrays["types"].astype(np.int64)),
        torch.from_numpy(arrays["data"].astype(np.float32)),
        torch.from_numpy(arrays["tolerances"].astype(np.float32)),
        torch.from_numpy(arrays["weights"].astype(np.float32)),
    )
    return EvalFile(
        name=header.get("name", npz_path.stem),
        header=header,
        effectors=effectors,
        local_rotations=arrays["local_rotations"].astype(np.float32),
        root_positions=arrays["root_positions"].astype(np.float32),
        global_positions=arrays["global_positions"].astype(np.float32),
        frame_indices=arrays["frame_indices"],
        **{name: arrays[name].astype(np.int64) for name in OPTIONAL_ARRAYS if name in arrays},
    )


def load_eval_set(eval_set_dir: Union[str, Path]) -> "tuple[Dict, Skeleton, List[EvalFile]]":
    """Read an eval-set folder: ``(index, skeleton, files in index order)``."""
    eval_set_dir = Path(eval_set_dir)
    if not eval_set_dir.is_dir():
        raise ProtoresError(f"{eval_set_dir}: no such eval-set folder")
    if not (eval_set_dir / INDEX_FILE).exists() and (eval_set_dir / _EARLIER_INDEX_FILE).exists():
        raise ProtoresError(f"{eval_set_dir}: an eval set in the earlier format ({_EARLIER_INDEX_FILE}); make it "
                            "again with 'protores evalset make' (the same split, options and seed give the same "
                            "requests)")
    index = read_eval_json(eval_set_dir / INDEX_FILE)
    if index.get("format") != EVAL_SET_FORMAT:
        raise ProtoresError(f"{eval_set_dir / INDEX_FILE}: format {index.get('format')!r}, expected {EVAL_SET_FORMAT!r}")
    where = eval_set_dir / INDEX_FILE
    try:
        skeleton = Skeleton.from_dict(index["skeleton"])
    except KeyError:
        raise ProtoresError(f"{where}: field 'skeleton' missing") from None
    except (SkeletonError, TypeError, ValueError) as exc:  # ours, or a field of the wrong type
        raise ProtoresError(f"{where}: field 'skeleton': {exc}") from None
    entries = index.get("files")
    if not isinstance(entries, list) or not all(isinstance(e, dict) and isinstance(e.get("name"), str)
                                                for e in entries):
        raise ProtoresError(f"{where}: field 'files' must be a list of objects with a 'name'")
    files = [load_eval_file(eval_set_dir / f"{entry['name']}.npz", skeleton) for entry in entries]
    return index, skeleton, files
