"""Constant tables of one skeleton (depth order, chains) and of one call's settings, cached."""
from __future__ import annotations

from functools import lru_cache
from typing import Dict, List, NamedTuple, Tuple, Union

import numpy as np
import torch

from .settings import RefineSettings


class _SkeletonTables(NamedTuple):
    """Constant index tables derived from ``parents`` (cached per skeleton).

    Inside the solver joints are kept in *depth order* (root, then every joint of depth
    1, then 2, …) so each tree level is a contiguous slice and FK is one batched product
    per level.
    """

    order: np.ndarray  # (J,) joint at each depth-ordered slot
    slot_of_joint: np.ndarray  # (J,) depth-ordered slot of each joint
    level_bounds: List[Tuple[int, int]]  # per depth >= 1: its slice of slots
    level_parents: List[Union[slice, np.ndarray]]  # per depth >= 1: each joint's parent slot (a slice
    # where those are consecutive or all one slot: basic indexing is cheaper than fancy indexing)
    chains: np.ndarray  # (J, C) slots at or above each slot, padded with the slot itself
    chain_mask: np.ndarray  # (J, C) float64, 0 on padding
    chain_columns: np.ndarray  # (J, 3C + 4) parameter columns of each chain, the root's, then P (residual)


@lru_cache(maxsize=16)
def _skeleton_tables(parents: Tuple[int, ...]) -> _SkeletonTables:
    num_joints = len(parents)
    depth = [0] * num_joints
    for j in range(1, num_joints):
        depth[j] = depth[parents[j]] + 1
    order = sorted(range(num_joints), key=lambda j: (depth[j], j))
    slot = {joint: s for s, joint in enumerate(order)}
    bounds, level_parents = [], []
    start = 1
    for d in range(1, max(depth) + 1):
        members = [j for j in order if depth[j] == d]
        sources = [slot[parents[j]] for j in members]
        if all(p == sources[0] for p in sources):
            level_parents.append(slice(sources[0], sources[0] + 1))  # broadcast over the level
        elif sources == list(range(sources[0], sources[0] + len(sources))):
            level_parents.append(slice(sources[0], sources[0] + len(sources)))
        else:
            level_parents.append(np.array(sources, dtype=np.int64))
        bounds.append((start, start + len(members)))
        start += len(members)
    chain_length = max(depth) + 1
    chains = np.zeros((num_joints, chain_length), dtype=np.int64)
    chain_mask = np.zeros((num_joints, chain_length))
    for joint in range(num_joints):
        s, up, c = slot[joint], joint, 0
        while up >= 0:
            chains[s, c], chain_mask[s, c] = slot[up], 1.0
            up, c = parents[up], c + 1
        chains[s, c:] = s  # padding repeats the slot; its mask is 0
    num_params = 3 * num_joints + 3
    chain_columns = np.concatenate(((3 * chains[:, :, None] + np.arange(3)).reshape(num_joints, -1),
                                    np.broadcast_to(np.arange(3 * num_joints, num_params + 1), (num_joints, 4))),
                                   axis=1)
    return _SkeletonTables(np.array(order), np.array([slot[j] for j in range(num_joints)]),
                           bounds, level_parents, chains, chain_mask, chain_columns)


_CONSTANTS_CACHE: Dict[tuple, Tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _constants(tables: _SkeletonTables, offsets, settings: "RefineSettings"
               ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(offset_frames (J, 4, 4), prior precision (P,), step limits (J + 1, 1))``, cached
    by the offsets' values (read without conversion: a CPU tensor's numpy view is free)."""
    raw = offsets.detach().cpu().numpy() if torch.is_tensor(offsets) else np.asarray(offsets)
    key = (id(tables), raw.dtype.str, raw.shape, raw.tobytes(), settings)
    found = _CONSTANTS_CACHE.get(key)
    if found is None:
        offsets = np.asarray(raw, dtype=np.float64)
        num_joints = offsets.shape[0]
        offset_frames = np.zeros((num_joints, 4, 4))
        offset_frames[:, :3, 3] = offsets[tables.order]
        offset_frames[:, 3, 3] = 1.0
        prior = np.concatenate((np.full(3 * num_joints, 1.0 / settings.rotation_prior_std ** 2),
                                np.full(3, 1.0 / settings.root_prior_std ** 2)))
        limits = np.array([settings.max_joint_step] * num_joints + [settings.max_root_step])[:, None]
        if len(_CONSTANTS_CACHE) > 32:
            _CONSTANTS_CACHE.clear()
        found = _CONSTANTS_CACHE[key] = (offset_frames, prior, limits)
    return found


@lru_cache(maxsize=64)
def _batch_index(batch_size: int, num_effectors: int) -> np.ndarray:
    """``(B·N,)`` pose index of each flattened effector row (read-only, cached)."""
    index = np.repeat(np.arange(batch_size), num_effectors)
    index.flags.writeable = False
    return index


_PATH_CACHE: Dict[tuple, np.ndarray] = {}


def _path_lengths(parents: Tuple[int, ...], offsets) -> np.ndarray:
    """``(J, J)`` metres along the tree between every two joints (the sum of the bone
    lengths on the path): no pose puts two joints further apart than this."""
    raw = offsets.detach().cpu().numpy() if torch.is_tensor(offsets) else np.asarray(offsets)
    key = (parents, raw.dtype.str, raw.tobytes())
    found = _PATH_CACHE.get(key)
    if found is None:
        lengths = np.sqrt((np.asarray(raw, dtype=np.float64) ** 2).sum(axis=1))
        num_joints = len(parents)
        to_root = np.zeros(num_joints)
        ancestors = []
        for joint, parent in enumerate(parents):
            to_root[joint] = lengths[joint] + (to_root[parent] if parent >= 0 else 0.0)
            ancestors.append(({joint} | ancestors[parent]) if parent >= 0 else {joint})
        found = np.zeros((num_joints, num_joints))
        for a in range(num_joints):
            for b in range(num_joints):
                common = max(ancestors[a] & ancestors[b], key=lambda j: to_root[j])
                found[a, b] = to_root[a] + to_root[b] - 2.0 * to_root[common]
        if len(_PATH_CACHE) > 16:
            _PATH_CACHE.clear()
        _PATH_CACHE[key] = found
    return found
