"""``protores evalset make --scenarios editing``: the editing-scenario eval set.

The paper's eval sets (:mod:`protores_training.eval_set_maker`) ask for 5–12 effectors
the ground-truth pose meets. An animator's first minute looks different — one hand, a
hand dragged with the feet pinned, a target out of reach, the head looking around — and
these files freeze those situations on poses of one dataset split (normally ``test``),
in the same format (:mod:`protores_training.eval_sets`, ``docs/eval-set-format.md``)
plus the additive arrays ``sequence_ids``, ``step_indices`` and ``focus_effector``.

Files (every effector strict: tolerance 0, weight 1; "pinned feet" = the position and
the world rotation of both foot joints, from the test pose):

* ``sparse-hand``, ``sparse-head``, ``sparse-hips``, ``sparse-foot``: one positional
  effector (a hand or a foot: the side drawn per pose), target = the test pose's joint;
  ``sparse-two``: two (both hands, or one hand and the head, drawn per pose).
* ``drag``: feet pinned and a hand or the head (drawn per sequence) moved in
  :data:`DRAG_STEPS` steps along a gently curved path (a quadratic Bézier) from where it
  is in the test pose to a target 10–40 cm away in a random direction. Every point of
  the path is reachable without moving the hips (head) or the shoulder (hand): within
  :data:`REACH_MARGIN` of the chain's length from them.
* ``unreachable``: feet pinned and one hand's target at :data:`UNREACHABLE_FACTOR` × the
  arm's reach (the rest-pose chain length from the arm's top joint, CMU ``rShldr``, to
  the hand) from that joint, in a random direction on the hand's side of the body. Out
  of the arm's reach, but often within the body's: leaning brings many of them in.
* ``unreachable-far``: the same directions, the target pushed out until no pose with the
  feet pinned can reach it — farther from each pinned foot than the chain from that foot
  to the hand (through the hips) by :data:`FAR_MARGIN` — about 3 m from the shoulder.
* ``look-around``: feet pinned and a head look-at whose target goes once round a
  horizontal circle of radius :data:`LOOK_AROUND_RADIUS` at the head's height, centred
  on the head, in :data:`LOOK_AROUND_STEPS` steps from where the head looks.

Poses: a seeded subset of the split's *grounded* frames — the lowest foot joint (ankle
or toe) between :data:`GROUNDED_RANGE` metres of the floor y = 0 — so a grounded answer
to a sparse request exists (the CMU test split also climbs and jumps). Same split,
options and seed give byte-identical files.

Conventions: right-handed, Y up, metres, quaternions ``(x, y, z, w)``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION
from protores.errors import ProtoresError
from protores.files import file_sha256
from protores.kinematics import forward_kinematics
from protores.posing import foot_joints
from protores.rotations import matrix_to_rotation_6d, quaternion_to_matrix
from protores.skeleton import Skeleton

from .eval_set_requests import RequestBuilder, find_landmarks, limb_groups, write_json
from .eval_sets import ARRAY_ORDER, EVAL_SET_FORMAT, INDEX_FILE, OPTIONAL_ARRAYS, skeleton_sha256
from .npzfile import write_npz_deterministic

__all__ = [
    "SCENARIO_SETS",
    "SCENARIO_KINDS",
    "EDITING_FILES",
    "make_editing_eval_set",
    "foot_joints",
    "limb_top",
    "chain_length",
    "rest_positions",
    "rest_forward",
    "DEFAULT_SCENARIO_POSES",
]

SCENARIO_SETS = ("editing",)
# File kinds of scenario files (the paper's are random, five_point, six_point, look_at).
SCENARIO_KINDS = ("sparse", "drag", "unreachable", "look_around")
EDITING_FILES = ("sparse-hand", "sparse-head", "sparse-hips", "sparse-foot", "sparse-two",
                 "drag", "unreachable", "look-around", "unreachable-far")

DEFAULT_SCENARIO_POSES = 200  # poses per sparse / unreachable file
DRAG_SEQUENCES, DRAG_STEPS = 20, 30
LOOK_AROUND_SEQUENCES, LOOK_AROUND_STEPS = 10, 36
DRAG_LENGTH_RANGE = (0.10, 0.40)  # metres from the start to the final target
DRAG_BEND_MAX = 0.25  # Bézier control point offset from the chord's middle, × the chord
REACH_MARGIN = 0.9  # drag targets within this fraction of the chain length from its top
UNREACHABLE_FACTOR = 1.5
FAR_MARGIN = 0.10  # metres beyond the whole chain from a pinned foot to the hand
LOOK_AROUND_RADIUS = 2.0  # metres
GROUNDED_RANGE = (-0.05, 0.10)  # lowest foot joint's height, metres, for a pose to be used
MIN_TARGET_HEIGHT = 0.15  # metres: no target under (or at) the floor
_MAX_TRIES = 200
_PASSES = 5  # times the drag goes through the pose set looking for reachable paths


# ---------------------------------------------------------------- skeleton geometry
def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """``(J, 3)`` joint positions of the rest pose (identity local rotations, root at 0)."""
    positions = np.zeros((skeleton.num_joints, 3))
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            positions[j] = positions[p] + skeleton.offsets[j]
    return positions


def rest_forward(skeleton: Skeleton) -> np.ndarray:
    """The rest pose's facing, a horizontal unit vector: from the feet to the toes
    (CMU: +Z), +Z when the feet have no children. Rest world frames are the identity, so
    this is also each joint's local "forward" in the rest pose."""
    rest = rest_positions(skeleton)
    lm = find_landmarks(skeleton)
    ahead = np.zeros(3)
    for foot in (lm["left_foot"], lm["right_foot"]):
        for child in skeleton.children(foot):
            ahead += rest[child] - rest[foot]
    ahead[1] = 0.0
    norm = np.linalg.norm(ahead)
    return ahead / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])


def limb_top(skeleton: Skeleton, joint: int) -> int:
    """The top joint of ``joint``'s limb group (a hand's: the arm's first joint, CMU
    ``rShldr``; the head's: the root)."""
    for group in limb_groups(skeleton):
        if joint in group:
            return min(group)
    raise ProtoresError(f"joint {joint} is in no limb group")


def chain_length(skeleton: Skeleton, top: int, joint: int) -> float:
    """Sum of the rest bone lengths from ``top`` down to ``joint`` (metres)."""
    lengths = skeleton.bone_lengths()
    total, k = 0.0, joint
    while k != top:
        if k < 0:
            raise ProtoresError(f"joint {top} is not above joint {joint}")
        total += float(lengths[k])
        k = skeleton.parents[k]
    return total


# ---------------------------------------------------------------- sampling helpers
def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _position_row(p: np.ndarray) -> np.ndarray:
    return np.concatenate((p, np.zeros(3)))


def _pins(builder: RequestBuilder, row: int, feet: Sequence[int], positions: np.ndarray,
          rotations_6d: np.ndarray, pose: int) -> None:
    for foot in feet:
        builder.add(row, foot, POSITION, _position_row(positions[pose, foot]))
        builder.add(row, foot, ROTATION, rotations_6d[pose, foot])


class _Scenario:
    """One file's rows: requests plus, per row, the pose it came from and the sequence."""

    def __init__(self, rows: int):
        self.builder = RequestBuilder(rows)
        self.poses = np.zeros(rows, dtype=np.int64)  # index into the pose subset
        self.sequence_ids = np.zeros(rows, dtype=np.int64)
        self.step_indices = np.zeros(rows, dtype=np.int64)
        self.focus = np.full(rows, -1, dtype=np.int64)


def _drag_path(start: np.ndarray, anchor: np.ndarray, radius: float, steps: int,
               rng: np.random.Generator) -> Optional[np.ndarray]:
    """``(steps, 3)`` points of a random gently curved path from ``start`` (excluded) to a
    target 10–40 cm away, every point within ``radius`` of ``anchor`` and above
    :data:`MIN_TARGET_HEIGHT`; ``None`` if :data:`_MAX_TRIES` draws found none."""
    t = np.arange(1, steps + 1, dtype=np.float64)[:, None] / steps
    for _ in range(_MAX_TRIES):
        direction = _unit(rng)
        length = rng.uniform(*DRAG_LENGTH_RANGE)
        end = start + length * direction
        normal = np.cross(direction, _unit(rng))
        normal /= max(np.linalg.norm(normal), 1e-12)
        control = 0.5 * (start + end) + rng.uniform(0.0, DRAG_BEND_MAX) * length * normal
        path = (1 - t) ** 2 * start + 2 * t * (1 - t) * control + t ** 2 * end
        if np.all(np.linalg.norm(path - anchor, axis=1) <= radius) and np.all(path[:, 1] >= MIN_TARGET_HEIGHT):
            return path
    return None


# ---------------------------------------------------------------- the files
def _sparse(choices: Sequence[Sequence[int]], positions: np.ndarray, rng: np.random.Generator) -> _Scenario:
    """Per pose, the positions of one joint set drawn from ``choices``."""
    scenario = _Scenario(positions.shape[0])
    for i in range(positions.shape[0]):
        joints = choices[int(rng.integers(len(choices)))] if len(choices) > 1 else choices[0]
        for j in joints:
            scenario.builder.add(i, j, POSITION, _position_row(positions[i, j]))
        scenario.poses[i] = i
    return scenario


def _drag(skeleton: Skeleton, feet: Sequence[int], movers: Sequence[int], positions: np.ndarray,
          rotations_6d: np.ndarray, sequences: int, steps: int, rng: np.random.Generator) -> _Scenario:
    scenario = _Scenario(sequences * steps)
    order = rng.permutation(positions.shape[0])
    row, used = 0, 0
    # Each pose once in a random order; a small pose set is gone through again (new draws).
    for pose in np.tile(order, _PASSES):
        if used == sequences:
            break
        mover = int(movers[int(rng.integers(len(movers)))])
        top = limb_top(skeleton, mover)
        radius = REACH_MARGIN * chain_length(skeleton, top, mover)
        path = _drag_path(positions[pose, mover], positions[pose, top], radius, steps, rng)
        if path is None:
            continue
        for k in range(steps):
            _pins(scenario.builder, row, feet, positions, rotations_6d, pose)
            scenario.builder.add(row, mover, POSITION, _position_row(path[k]))
            scenario.poses[row], scenario.sequence_ids[row], scenario.step_indices[row] = pose, used, k
            scenario.focus[row] = 2 * len(feet)
            row += 1
        used += 1
    if used < sequences:
        raise ProtoresError(f"found reachable drag paths on only {used} of the {sequences} sequences asked for")
    return scenario


def _unreachable(skeleton: Skeleton, feet: Sequence[int], hands: Sequence[int], positions: np.ndarray,
                 rotations: np.ndarray, rotations_6d: np.ndarray, rng: np.random.Generator,
                 far: bool = False) -> _Scenario:
    rest = rest_positions(skeleton)
    scenario = _Scenario(positions.shape[0])
    for i in range(positions.shape[0]):
        hand = int(hands[int(rng.integers(len(hands)))])
        top = limb_top(skeleton, hand)
        reach = chain_length(skeleton, top, hand)
        parent = skeleton.parents[top]
        # The hand's side of the body: the rest hand's horizontal offset from the root,
        # turned by the world rotation of the arm's parent (the chest) in this pose.
        side = rest[hand] - rest[0]
        side[1] = 0.0
        side = rotations[i, max(parent, 0)] @ (side / np.linalg.norm(side))
        shoulder = positions[i, top]
        distance = UNREACHABLE_FACTOR * reach
        if far:
            # |s + r d - f| >= r - |s - f| > chain(f -> hand) + margin for every pinned foot f.
            distance = max(distance, max(
                np.linalg.norm(shoulder - positions[i, f]) + chain_length(skeleton, 0, f)
                + chain_length(skeleton, 0, hand) + FAR_MARGIN for f in feet))
        for _ in range(_MAX_TRIES):
            direction = _unit(rng)
            target = shoulder + distance * direction
            if direction @ side >= 0.0 and target[1] >= MIN_TARGET_HEIGHT:
                break
        else:
            raise ProtoresError(f"pose {i}: no outward unreachable target above the floor")
        _pins(scenario.builder, i, feet, positions, rotations_6d, i)
        scenario.builder.add(i, hand, POSITION, _position_row(target))
        scenario.poses[i], scenario.focus[i] = i, 2 * len(feet)
    return scenario


def _look_around(skeleton: Skeleton, feet: Sequence[int], head: int, positions: np.ndarray,
                 rotations: np.ndarray, rotations_6d: np.ndarray, sequences: int, steps: int,
                 rng: np.random.Generator) -> _Scenario:
    forward = rest_forward(skeleton)
    scenario = _Scenario(sequences * steps)
    poses = rng.choice(positions.shape[0], size=sequences, replace=False)
    row = 0
    for s, pose in enumerate(poses):
        aim = rotations[pose, head] @ forward
        if math.hypot(aim[0], aim[2]) < 1e-3:  # looking straight up or down: use the hips' facing
            aim = rotations[pose, 0] @ forward
        start = math.atan2(aim[0], aim[2])
        turn = 1.0 if rng.integers(2) == 0 else -1.0
        centre = positions[pose, head]
        for k in range(steps):
            angle = start + turn * 2.0 * math.pi * (k + 1) / steps
            target = centre + LOOK_AROUND_RADIUS * np.array([math.sin(angle), 0.0, math.cos(angle)])
            _pins(scenario.builder, row, feet, positions, rotations_6d, pose)
            scenario.builder.add(row, head, LOOK_AT, np.concatenate((target, forward)))
            scenario.poses[row], scenario.sequence_ids[row], scenario.step_indices[row] = pose, s, k
            scenario.focus[row] = 2 * len(feet)
            row += 1
    return scenario


def make_editing_eval_set(
    data_dir: Union[str, Path],
    out_dir: Union[str, Path],
    split: str = "test",
    seed: int = 0,
    max_poses: int = DEFAULT_SCENARIO_POSES,
    drag_sequences: int = DRAG_SEQUENCES,
    drag_steps: int = DRAG_STEPS,
    look_around_sequences: int = LOOK_AROUND_SEQUENCES,
    look_around_steps: int = LOOK_AROUND_STEPS,
) -> List[Path]:
    """Write the editing-scenario files (:data:`EDITING_FILES`) for ``split`` of the
    dataset in ``data_dir`` into ``out_dir``; returns the ``.npz`` paths written."""
    from .dataset import load_split  # training-side loader; imported here to keep CLI help fast

    data_dir, out_dir = Path(data_dir), Path(out_dir)
    for name, value in (("--max-poses", max_poses), ("drag sequences", drag_sequences), ("drag steps", drag_steps),
                        ("look-around sequences", look_around_sequences), ("look-around steps", look_around_steps)):
        if value < 1:
            raise ProtoresError(f"{name} must be at least 1, got {value}")
    pose_split = load_split(data_dir, split)
    skeleton = pose_split.skeleton
    lm = find_landmarks(skeleton)
    feet_all = foot_joints(skeleton)
    heights = pose_split.global_positions[:, feet_all, 1].min(axis=1) if pose_split.num_frames else np.zeros(0)
    grounded = np.flatnonzero((heights >= GROUNDED_RANGE[0]) & (heights <= GROUNDED_RANGE[1]))
    if grounded.size == 0:
        raise ProtoresError(f"{data_dir}/{split}.npz: no frame has its lowest foot joint within "
                            f"{GROUNDED_RANGE} m of the floor")
    needed = max(drag_sequences, look_around_sequences)
    if grounded.size < needed:
        raise ProtoresError(f"{data_dir}/{split}.npz: {grounded.size} grounded frames, fewer than the {needed} sequences asked for")
    rng = np.random.default_rng(seed)
    if grounded.size > max_poses:
        frame_indices = np.sort(rng.choice(grounded, size=max_poses, replace=False))
    else:
        frame_indices = grounded
    local_q = pose_split.local_rotations[frame_indices].astype(np.float32)
    root = pose_split.root_positions[frame_indices].astype(np.float32)
    true_positions = pose_split.global_positions[frame_indices].astype(np.float32)
    global_rot, _ = forward_kinematics(quaternion_to_matrix(torch.from_numpy(local_q).double()),
                                       torch.from_numpy(root).double(), skeleton.offsets, skeleton.parents)
    rotations = global_rot.numpy()
    rotations_6d = matrix_to_rotation_6d(global_rot).numpy()
    positions = true_positions.astype(np.float64)

    feet = [lm["left_foot"], lm["right_foot"]]
    hands = [lm["left_hand"], lm["right_hand"]]
    head = lm["head"]
    n = lambda joints: [skeleton.names[j] for j in joints]  # noqa: E731
    reach = {skeleton.names[h]: chain_length(skeleton, limb_top(skeleton, h), h) for h in hands}

    # name, kind, file number (its generator's), build, header extras
    specs: List[Tuple[str, str, int, Callable[[np.random.Generator], _Scenario], Dict]] = [
        ("sparse-hand", "sparse", 200, lambda r: _sparse([[h] for h in hands], positions, r),
         {"joints": n(hands), "asks": "one hand's position (the side drawn per pose)"}),
        ("sparse-head", "sparse", 201, lambda r: _sparse([[head]], positions, r),
         {"joints": n([head]), "asks": "the head's position"}),
        ("sparse-hips", "sparse", 202, lambda r: _sparse([[lm["hips"]]], positions, r),
         {"joints": n([lm["hips"]]), "asks": "the hips' (root's) position"}),
        ("sparse-foot", "sparse", 203, lambda r: _sparse([[f] for f in feet], positions, r),
         {"joints": n(feet), "asks": "one foot's position (the side drawn per pose)"}),
        ("sparse-two", "sparse", 204, lambda r: _sparse([hands, [hands[0], head], [hands[1], head]], positions, r),
         {"joints": n(hands + [head]), "asks": "two positions: both hands, or one hand and the head (drawn per pose)"}),
        ("drag", "drag", 205,
         lambda r: _drag(skeleton, feet, hands + [head], positions, rotations_6d, drag_sequences, drag_steps, r),
         {"joints": n(hands + [head]), "pinned": n(feet), "steps": drag_steps, "sequences": drag_sequences,
          "drag_length_range_m": list(DRAG_LENGTH_RANGE), "drag_bend_max": DRAG_BEND_MAX,
          "reach_margin": REACH_MARGIN,
          "asks": "feet pinned (position + rotation); one hand or the head (drawn per sequence) moved along a "
                  "quadratic Bezier path, step k of n at t = (k + 1) / n, from its place in the test pose to a "
                  "target 10-40 cm away, every point within reach_margin x the chain length of the hips (head) "
                  "or the arm's top joint (hand)"}),
        ("unreachable", "unreachable", 206,
         lambda r: _unreachable(skeleton, feet, hands, positions, rotations, rotations_6d, r),
         {"joints": n(hands), "pinned": n(feet), "reach_factor": UNREACHABLE_FACTOR,
          "arm_reach_m": reach, "arm_top_joints": {skeleton.names[h]: skeleton.names[limb_top(skeleton, h)] for h in hands},
          "asks": "feet pinned (position + rotation); one hand's target at reach_factor x the arm's rest chain "
                  "length from the arm's top joint, in a random direction on the hand's side: out of the arm's "
                  "reach, often within the body's (by leaning)"}),
        ("look-around", "look_around", 207,
         lambda r: _look_around(skeleton, feet, head, positions, rotations, rotations_6d, look_around_sequences,
                                look_around_steps, r),
         {"joints": n([head]), "pinned": n(feet), "steps": look_around_steps, "sequences": look_around_sequences,
          "radius_m": LOOK_AROUND_RADIUS, "look_direction": [float(v) for v in rest_forward(skeleton)],
          "asks": "feet pinned (position + rotation); a head look-at (local direction = the rest facing) whose "
                  "target goes once round a horizontal circle of radius_m about the head at its height, step k "
                  "of n at (k + 1) / n of the turn from where the head looks, the turn's sense drawn per sequence"}),
        ("unreachable-far", "unreachable", 208,
         lambda r: _unreachable(skeleton, feet, hands, positions, rotations, rotations_6d, r, far=True),
         {"joints": n(hands), "pinned": n(feet), "far_margin_m": FAR_MARGIN, "arm_reach_m": reach,
          "arm_top_joints": {skeleton.names[h]: skeleton.names[limb_top(skeleton, h)] for h in hands},
          "asks": "feet pinned (position + rotation); one hand's target in a random direction on the hand's side "
                  "from the arm's top joint, at least reach_factor x the arm's reach away and far enough that it is "
                  "farther from each pinned foot than the chain from that foot to the hand plus far_margin_m: no "
                  "pose with the feet pinned reaches it", "reach_factor": UNREACHABLE_FACTOR}),
    ]

    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = pose_split.manifest if isinstance(pose_split.manifest, dict) else {}
    common = {
        "format": EVAL_SET_FORMAT,
        "scenarios": "editing",
        "dataset": str(manifest.get("name") or data_dir.name),
        "seed": int(seed),
        "split": split,
        "max_poses": int(max_poses),
        "num_poses": int(len(frame_indices)),
        "skeleton_sha256": skeleton_sha256(skeleton),
        "source_manifest_sha256": file_sha256(data_dir / "manifest.json"),
        "pose_filter": (f"frames whose lowest foot joint ({', '.join(n(feet_all))}) is between "
                        f"{GROUNDED_RANGE[0]} and {GROUNDED_RANGE[1]} m above the floor y = 0"),
        "foot_joints": n(feet_all),
        "conventions": "right-handed, Y up, metres; quaternions (x, y, z, w); data rows as protores.effectors",
    }
    written, index_files = [], []
    for name, kind, number, build, extras in specs:
        scenario = build(np.random.default_rng([seed, number]))
        arrays = scenario.builder.arrays()
        poses = scenario.poses
        arrays.update(local_rotations=local_q[poses], root_positions=root[poses],
                      global_positions=true_positions[poses], frame_indices=frame_indices[poses].astype(np.int64))
        order = list(ARRAY_ORDER)
        if kind in ("drag", "look_around"):
            arrays.update(sequence_ids=scenario.sequence_ids, step_indices=scenario.step_indices)
        if kind != "sparse":
            arrays["focus_effector"] = scenario.focus
        order += [k for k in OPTIONAL_ARRAYS if k in arrays]
        npz_path = out_dir / f"{name}.npz"
        write_npz_deterministic(npz_path, {k: arrays[k] for k in order}, compress=True)
        header = dict(common, **extras, name=name, kind=kind, num_effectors=int(arrays["joint_ids"].shape[1]),
                      num_requests=int(len(poses)), npz_sha256=file_sha256(npz_path),
                      ground_truth_meets_requests=kind == "sparse",
                      current_pose=("previous_step" if kind in ("drag", "look_around") else "none"))
        # The per-row ground truth of a scenario file is the test pose it started from;
        # only the sparse files' requests are met by it.
        write_json(out_dir / f"{name}.json", header)
        index_files.append({"name": name, "kind": kind, "num_effectors": header["num_effectors"],
                            "num_requests": header["num_requests"]})
        written.append(npz_path)
    write_json(out_dir / INDEX_FILE, dict(
        common, files=index_files, landmarks={k: skeleton.names[v] for k, v in lm.items()},
        limb_groups=[n(g) for g in limb_groups(skeleton)], skeleton=skeleton.to_dict()))
    return written
