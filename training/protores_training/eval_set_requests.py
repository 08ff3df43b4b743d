"""What both eval-set makers build on: the skeleton's landmarks and limb groups, effector
rows collected per pose and packed padded, and the JSON writer of their metadata.

The makers are :mod:`.eval_set_maker` (the paper's files) and :mod:`.scenario_maker`
(the editing scenarios). Conventions: right-handed, Y up, metres.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List

import numpy as np

from protores.skeleton import Skeleton, find_joint

__all__ = ["find_landmarks", "limb_groups", "write_json", "position_row", "RequestBuilder"]


def find_landmarks(skeleton: Skeleton) -> Dict[str, int]:
    """Joint indices of the eval sets' landmarks, found by name patterns.

    Works for CMU (hip, chest, neck, head, lHand, rFoot, …) and Bandai (Hips, Chest,
    Neck, Head, Hand_L, Foot_R, …) names. ``hips`` is the root.
    """
    return {
        "hips": 0,
        "chest": find_joint(skeleton, r"chest|spine2|upperchest"),
        "neck": find_joint(skeleton, r"neck"),
        "head": find_joint(skeleton, r"^head$|head$"),
        "left_hand": find_joint(skeleton, r"hand", "left"),
        "right_hand": find_joint(skeleton, r"hand", "right"),
        "left_foot": find_joint(skeleton, r"foot", "left"),
        "right_foot": find_joint(skeleton, r"foot", "right"),
    }


def limb_groups(skeleton: Skeleton) -> List[List[int]]:
    """Partition the joints into limb groups from the hierarchy alone.

    Each leaf's chain runs up from the leaf to just below the nearest joint with several
    children (arms, legs, neck-head). Joints on no such chain (the trunk: root, spine)
    join the chain of the one leaf whose joints have no left/right twin (the head), or
    form their own group if there is none. Groups are ordered by their first joint.
    """
    parents = skeleton.parents
    child_count = [0] * skeleton.num_joints
    for p in parents[1:]:
        child_count[p] += 1
    paired = {j for pair in skeleton.mirror_pairs for j in pair}
    chains: List[List[int]] = []
    for leaf in range(skeleton.num_joints):
        if child_count[leaf]:
            continue
        chain = [leaf]
        j = parents[leaf]
        while j >= 0 and child_count[j] == 1:
            chain.append(j)
            j = parents[j]
        chains.append(sorted(chain))
    assigned = {j for chain in chains for j in chain}
    trunk = [j for j in range(skeleton.num_joints) if j not in assigned]
    if trunk:
        central = [c for c in chains if not any(j in paired for j in c)]
        if len(central) == 1:
            central[0].extend(trunk)
            central[0].sort()
        else:
            chains.append(trunk)
    return sorted(chains, key=lambda c: c[0])


def write_json(path: Path, data: Dict) -> None:
    """``data`` as indented JSON with sorted keys (the same data, the same bytes)."""
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")


def position_row(position: np.ndarray) -> np.ndarray:
    """A position effector's 6-value data row: the point, then zeros."""
    return np.concatenate((position, np.zeros(3)))


class RequestBuilder:
    """Collects effector rows for P poses of one file, then packs them padded to N."""

    def __init__(self, num_poses: int):
        self.rows: List[List[tuple]] = [[] for _ in range(num_poses)]

    def add(self, pose: int, joint: int, kind: int, data: np.ndarray) -> None:
        self.rows[pose].append((joint, kind, np.asarray(data, dtype=np.float64)))

    def shuffle(self, rng: np.random.Generator) -> None:
        # Order carries no meaning; shuffling keeps "positions first" from looking like one.
        self.rows = [[r[k] for k in rng.permutation(len(r))] for r in self.rows]

    def arrays(self) -> Dict[str, np.ndarray]:
        n = max(len(r) for r in self.rows)
        p = len(self.rows)
        joint_ids = np.zeros((p, n), dtype=np.int64)
        types = np.zeros((p, n), dtype=np.int64)
        data = np.zeros((p, n, 6), dtype=np.float32)
        weights = np.zeros((p, n), dtype=np.float32)
        for i, rows in enumerate(self.rows):
            for k, (joint, kind, row) in enumerate(rows):
                joint_ids[i, k], types[i, k], data[i, k], weights[i, k] = joint, kind, row, 1.0
        return {
            "joint_ids": joint_ids,
            "types": types,
            "data": data,
            "tolerances": np.zeros((p, n), dtype=np.float32),
            "weights": weights,
        }
