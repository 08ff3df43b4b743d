"""Which strict effectors cannot be met together: positions further apart than the bones
between their joints (demoted before iterating), and pins (a joint with both a strict
position and a strict rotation, which outrank a single target when one must give)."""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..effectors import POSITION, ROTATION, EffectorBatch
from .objective import _numpy
from .tables import _path_lengths


def out_of_reach(effectors: EffectorBatch, strict: np.ndarray, offsets, parents,
                 pins: Optional[np.ndarray] = None) -> np.ndarray:
    """``(B, N)`` strict position effectors to demote before iterating: two strict
    positions further apart than the bones between their joints (plus 1 mm) cannot both
    be met, so one is demoted — not a pin (see :func:`_pinned`) if it can be helped, then
    the one in the most such pairs, then the furthest out — until no such pair is left
    among the rest."""
    b, n = strict.shape
    types = _numpy(effectors.types, np.int64).reshape(b, n)
    positions = strict & (types == POSITION)
    demote = np.zeros_like(strict)
    if positions.sum(axis=1).max(initial=0) < 2:
        return demote
    joints = _numpy(effectors.joint_ids, np.int64).reshape(b, n)
    pins = _pinned(effectors, strict) if pins is None else pins
    targets = _numpy(effectors.data).reshape(b, n, 6)[..., :3]
    apart = np.sqrt(((targets[:, :, None] - targets[:, None]) ** 2).sum(axis=-1))  # (B, N, N)
    reach = _path_lengths(tuple(int(p) for p in parents), offsets)[joints[:, :, None], joints[:, None, :]]
    excess = np.where(positions[:, :, None] & positions[:, None, :], apart - reach - 1e-3, 0.0)
    excess = np.maximum(excess, 0.0)
    for _ in range(n):
        conflicts = excess > 0
        if not conflicts.any():
            break
        # not a pin (see _pinned) first, then most conflicts, then the largest excess
        score = conflicts.sum(axis=2) * 1e6 + excess.sum(axis=2) + np.where(pins, 0.0, 1e12)
        score = np.where(conflicts.any(axis=2), score, -1.0)
        worst = score.argmax(axis=1)
        rows = np.flatnonzero(conflicts.any(axis=(1, 2)))
        demote[rows, worst[rows]] = True
        excess[rows, worst[rows], :] = 0.0
        excess[rows, :, worst[rows]] = 0.0
    return demote


def _pinned(effectors: EffectorBatch, strict: np.ndarray) -> np.ndarray:
    """``(B, N)`` strict effectors on a joint that carries both a strict position and a
    strict rotation (a pin, as an editor's pinned foot)."""
    b, n = strict.shape
    types = _numpy(effectors.types, np.int64).reshape(b, n)
    joints = _numpy(effectors.joint_ids, np.int64).reshape(b, n)
    same = joints[:, :, None] == joints[:, None, :]
    has_position = (same & (strict & (types == POSITION))[:, None, :]).any(axis=2)
    has_rotation = (same & (strict & (types == ROTATION))[:, None, :]).any(axis=2)
    return strict & has_position & has_rotation
