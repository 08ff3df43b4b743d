"""Small float64 numpy pieces: cross-product matrices, Rodrigues, 6D rows, level-batched FK."""
from __future__ import annotations

import numpy as np

from .tables import _SkeletonTables


# Maps axis-angle row vectors δ to their flattened cross-product matrices: skew(δ) = δ @ _SKEW.
_SKEW = np.array([
    [0, 0, 0, 0, 0, -1, 0, 1, 0],
    [0, 0, 1, 0, 0, 0, -1, 0, 0],
    [0, -1, 0, 1, 0, 0, 0, 0, 0],
], dtype=np.float64)
_EYE = np.eye(3)


def _skew(v: np.ndarray) -> np.ndarray:
    """``(..., 3)`` → ``(..., 3, 3)`` cross-product matrices ``S`` with ``S u = v × u``.

    For row vectors ``a × v = a @ S``, which is how the Jacobian below takes many cross
    products with one matrix product (far cheaper than ``np.cross`` at these sizes).
    """
    return (v @ _SKEW).reshape(v.shape + (3,))


def _unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` ``(K, 3)`` scaled to unit length (norms clamped at 1e-8, as
    :func:`protores.rotations.rotation_6d_to_matrix` does)."""
    return v / np.maximum(np.sqrt((v * v).sum(axis=1, keepdims=True)), 1e-8)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products ``a × b = a @ skew(b)`` of ``(K, 3)`` arrays (far cheaper
    than ``np.cross`` at this size)."""
    return (a[:, None, :] @ _skew(b))[:, 0]


def _rotation_6d_rows(d6: np.ndarray) -> np.ndarray:
    """:func:`protores.rotations.rotation_6d_to_matrix` of ``(K, 6)`` in float64 numpy,
    transposed: ``(K, 3, 3)`` whose rows are the matrix columns ``x, y, z`` (Gram–Schmidt:
    ``x = unit(a1)``, ``z = unit(x × a2)``, ``y = z × x``). Less than half the cost of
    the torch function at batch 1."""
    rows = np.empty((d6.shape[0], 3, 3))
    x = rows[:, 0] = _unit(d6[:, :3])
    z = rows[:, 2] = _unit(_cross_rows(x, d6[:, 3:]))
    rows[:, 1] = _cross_rows(z, x)
    return rows


def _exp(delta: np.ndarray) -> np.ndarray:
    """Rotation matrices ``exp(δ)`` ``(..., 3, 3)`` of axis-angle ``δ`` ``(..., 3)`` (Rodrigues).

    ``exp(δ) = I + (sin θ/θ) K + ((1 − cos θ)/θ²) K²`` with ``K = skew(δ)``;
    ``1 − cos θ`` is written ``2 sin²(θ/2)`` (no cancellation) and ``δ = 0`` gives
    exactly the identity.
    """
    theta = np.maximum(np.sqrt((delta * delta).sum(axis=-1)), 1e-12)[..., None, None]
    half = np.sin(0.5 * theta) / theta
    k = _skew(delta)
    return _EYE + (np.sin(theta) / theta) * k + (2.0 * half * half) * (k @ k)


def _forward_kinematics_3x4(local_rotations: np.ndarray, root_positions: np.ndarray,
                            offset_frames: np.ndarray, tables: _SkeletonTables) -> np.ndarray:
    """World transforms ``[G_j | p_j]`` ``(B, J, 3, 4)`` of a depth-ordered pose.

    Same result as :func:`protores.kinematics.forward_kinematics` (``G_j = G_parent ·
    [R_j | offset_j]``), restructured as one batched 3×4 · 4×4 product per tree level so
    an iteration costs a handful of array operations, not several per joint.
    ``offset_frames`` ``(J, 4, 4)`` is zero except ``[:3, 3] = offset`` and ``[3, 3] = 1``.
    """
    local = np.empty(local_rotations.shape[:2] + (4, 4))
    local[...] = offset_frames
    local[:, :, :3, :3] = local_rotations
    local[:, 0, :3, 3] = root_positions  # the root's frame is its world transform
    world = np.empty(local_rotations.shape[:2] + (3, 4))
    world[:, 0] = local[:, 0, :3]
    for (start, end), parent_slots in zip(tables.level_bounds, tables.level_parents):
        np.matmul(world[:, parent_slots], local[:, start:end], out=world[:, start:end])
    return world
