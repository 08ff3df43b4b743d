"""``protores evalset make``: write a frozen eval set from a dataset split.

The format and its reader are :mod:`protores_training.eval_sets`. Files (all effectors
strict: tolerance 0, weight 1):

* ``random-06`` … ``random-12``: N effectors per pose; first one positional effector on a
  random joint of each limb group (see :func:`.eval_set_requests.limb_groups`), the rest on other distinct
  joints, each a position or a rotation with equal odds.
* ``five-point``: positions of chest, both hands, both feet (the FinalIK setup).
* ``six-point``: positions of hips, neck, both hands, both feet.
* ``look-at``: positions of hips, hands and feet plus a head look-at.

Same split, options and seed give byte-identical files (:mod:`.npzfile`). ``--scenarios
editing`` writes the editing-scenario files instead (:mod:`.scenario_maker`).

Conventions: right-handed, Y up, metres, quaternions ``(x, y, z, w)``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Sequence, Union

import numpy as np
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION
from protores.errors import ProtoresError
from protores.files import file_sha256
from protores.kinematics import forward_kinematics
from protores.rotations import matrix_to_rotation_6d, quaternion_to_matrix
from protores.skeleton import Skeleton

from .eval_set_requests import RequestBuilder, find_landmarks, limb_groups, position_row, write_json
from .eval_sets import ARRAY_ORDER, EVAL_SET_FORMAT, INDEX_FILE, skeleton_sha256
from .npzfile import write_npz_deterministic

__all__ = ["make_eval_set", "DEFAULT_MAX_POSES"]

RANDOM_EFFECTOR_COUNTS = tuple(range(6, 13))
DEFAULT_MAX_POSES = 1000
# Look-at target distance from the head, metres (uniform): near enough to be a real
# "look there", far enough that the aiming direction is well defined.
LOOK_AT_DISTANCE_RANGE = (0.5, 5.0)


def _random_requests(
    count: int,
    groups: List[List[int]],
    positions: np.ndarray,
    rotations_6d: np.ndarray,
    rng: np.random.Generator,
) -> RequestBuilder:
    """``count`` effectors per pose: one position per limb group, then positions/rotations."""
    num_poses, num_joints = positions.shape[:2]
    builder = RequestBuilder(num_poses)
    for i in range(num_poses):
        chosen = [int(rng.choice(group)) for group in groups[:count]]
        for j in chosen:
            builder.add(i, j, POSITION, position_row(positions[i, j]))
        others = np.array([j for j in range(num_joints) if j not in chosen])
        extra = rng.choice(others, size=min(count - len(chosen), len(others)), replace=False)
        for j in extra:
            if rng.integers(2) == 0:
                builder.add(i, int(j), POSITION, position_row(positions[i, j]))
            else:
                builder.add(i, int(j), ROTATION, rotations_6d[i, j])
    builder.shuffle(rng)
    return builder


def _fixed_position_requests(joints: Sequence[int], positions: np.ndarray) -> RequestBuilder:
    builder = RequestBuilder(positions.shape[0])
    for i in range(positions.shape[0]):
        for j in joints:
            builder.add(i, j, POSITION, position_row(positions[i, j]))
    return builder


def _look_at_requests(
    joints: Sequence[int],
    head: int,
    positions: np.ndarray,
    rotations: np.ndarray,
    rng: np.random.Generator,
) -> RequestBuilder:
    """Positions on ``joints`` plus a look-at on ``head`` along a random local axis.

    The local direction is uniform on the sphere; the target lies along the head's true
    aiming axis (``G_head · d``) at a uniform distance in :data:`LOOK_AT_DISTANCE_RANGE`,
    so the ground-truth pose satisfies it exactly.
    """
    builder = _fixed_position_requests(joints, positions)
    for i in range(positions.shape[0]):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        distance = rng.uniform(*LOOK_AT_DISTANCE_RANGE)
        target = positions[i, head] + distance * (rotations[i, head] @ direction)
        builder.add(i, head, LOOK_AT, np.concatenate((target, direction)))
    return builder


def make_eval_set(
    data_dir: Union[str, Path],
    out_dir: Union[str, Path],
    split: str = "test",
    seed: int = 0,
    max_poses: int = DEFAULT_MAX_POSES,
) -> List[Path]:
    """Write the eval-set files for ``split`` of the dataset in ``data_dir``.

    Returns the paths of the ``.npz`` files written (plus their headers and
    the index file beside them).
    """
    from .dataset import load_split  # training-side loader; imported here to keep CLI help fast

    data_dir, out_dir = Path(data_dir), Path(out_dir)
    if max_poses < 1:
        raise ProtoresError(f"--max-poses must be at least 1, got {max_poses}")
    pose_split = load_split(data_dir, split)
    skeleton = pose_split.skeleton
    if pose_split.num_frames == 0:
        raise ProtoresError(f"{data_dir}/{split}.npz: the split has no frames")
    landmarks = find_landmarks(skeleton)
    groups = limb_groups(skeleton)

    # One pose subset shared by every file, so files differ only in what is asked.
    rng = np.random.default_rng(seed)
    frames = pose_split.num_frames
    if frames > max_poses:
        frame_indices = np.sort(rng.choice(frames, size=max_poses, replace=False))
    else:
        frame_indices = np.arange(frames)
    local_q = pose_split.local_rotations[frame_indices].astype(np.float32)
    root = pose_split.root_positions[frame_indices].astype(np.float32)
    true_positions = pose_split.global_positions[frame_indices].astype(np.float32)
    global_rot, _ = forward_kinematics(
        quaternion_to_matrix(torch.from_numpy(local_q).double()),
        torch.from_numpy(root).double(),
        skeleton.offsets,
        skeleton.parents,
    )
    rotations = global_rot.numpy()
    rotations_6d = matrix_to_rotation_6d(global_rot).numpy()
    positions = true_positions.astype(np.float64)

    lm = landmarks
    five = [lm["chest"], lm["left_hand"], lm["right_hand"], lm["left_foot"], lm["right_foot"]]
    six = [lm["hips"], lm["neck"], lm["left_hand"], lm["right_hand"], lm["left_foot"], lm["right_foot"]]
    look = [lm["hips"], lm["left_hand"], lm["right_hand"], lm["left_foot"], lm["right_foot"]]

    # Each file has its own generator derived from (seed, file number): regenerating one
    # file never shifts another.
    specs = []
    for number, count in enumerate(RANDOM_EFFECTOR_COUNTS):
        specs.append((f"random-{count:02d}", "random", number,
                      lambda r, c=count: _random_requests(c, groups, positions, rotations_6d, r)))
    specs.append(("five-point", "five_point", 100, lambda r: _fixed_position_requests(five, positions)))
    specs.append(("six-point", "six_point", 101, lambda r: _fixed_position_requests(six, positions)))
    specs.append(("look-at", "look_at", 102,
                  lambda r: _look_at_requests(look, lm["head"], positions, rotations, r)))

    out_dir.mkdir(parents=True, exist_ok=True)
    manifest_path = data_dir / "manifest.json"
    manifest = pose_split.manifest if isinstance(pose_split.manifest, dict) else {}
    common = {
        "format": EVAL_SET_FORMAT,
        "dataset": str(manifest.get("name") or data_dir.name),
        "seed": int(seed),
        "split": split,
        "max_poses": int(max_poses),
        "num_poses": int(len(frame_indices)),
        "skeleton_sha256": skeleton_sha256(skeleton),
        "source_manifest_sha256": file_sha256(manifest_path),
        "conventions": "right-handed, Y up, metres; quaternions (x, y, z, w); data rows as protores.effectors",
    }
    written = []
    index_files = []
    for name, kind, number, build in specs:
        builder = build(np.random.default_rng([seed, number]))
        arrays = builder.arrays()
        arrays.update(
            local_rotations=local_q,
            root_positions=root,
            global_positions=true_positions,
            frame_indices=frame_indices.astype(np.int64),
        )
        npz_path = out_dir / f"{name}.npz"
        write_npz_deterministic(npz_path, {k: arrays[k] for k in ARRAY_ORDER}, compress=True)
        header = dict(common, name=name, kind=kind, num_effectors=int(arrays["joint_ids"].shape[1]),
                      npz_sha256=file_sha256(npz_path))
        if kind != "random":
            header["joints"] = [skeleton.names[j] for j in {"five_point": five, "six_point": six, "look_at": look}[kind]]
            if kind == "look_at":
                header["look_at_joint"] = skeleton.names[lm["head"]]
                header["look_at_distance_range_m"] = list(LOOK_AT_DISTANCE_RANGE)
        write_json(out_dir / f"{name}.json", header)
        index_files.append({"name": name, "kind": kind, "num_effectors": header["num_effectors"]})
        written.append(npz_path)
    write_json(
        out_dir / INDEX_FILE,
        dict(
            common,
            files=index_files,
            limb_groups=[[skeleton.names[j] for j in g] for g in groups],
            landmarks={k: skeleton.names[v] for k, v in landmarks.items()},
            skeleton=skeleton.to_dict(),
        ),
    )
    return written
