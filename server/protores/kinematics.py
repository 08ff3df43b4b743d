"""Forward kinematics and pose symmetries, batched over poses.

A pose is ``local_rotations`` ``(..., J, 3, 3)`` (each joint's rotation in its parent's
frame; the root's is its world rotation) and ``root_positions`` ``(..., 3)`` in metres.
Rotation matrices act on column vectors (see :mod:`protores.rotations`). World frame:
right-handed, Y up, metres.
"""
from __future__ import annotations

from typing import Sequence, Tuple, Union

import numpy as np
import torch

from .rotations import rotation_y
from .skeleton import Skeleton

__all__ = [
    "forward_kinematics",
    "mirror_pose",
    "mirror_positions",
    "rotate_pose_about_vertical",
    "MIRROR",
]

# Reflection through the YZ plane (x → −x): the left/right mirror of a Y-up rig whose
# character faces ±Z.
MIRROR = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))


def _as_tensor(x, like: torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x) if not torch.is_tensor(x) else x).to(
        dtype=like.dtype, device=like.device
    )


def forward_kinematics(
    local_rotations: torch.Tensor,
    root_positions: torch.Tensor,
    offsets: Union[torch.Tensor, np.ndarray],
    parents: Sequence[int],
) -> Tuple[torch.Tensor, torch.Tensor]:
    """Global rotations and positions from a batch of local poses.

    ``G_j = G_parent(j) · [R_j | offset_j]`` with the root placed at ``root_positions``.

    Args:
        local_rotations: ``(..., J, 3, 3)``.
        root_positions: ``(..., 3)``, metres.
        offsets: ``(J, 3)`` rest offsets in metres (the root's is ignored).
        parents: ``J`` parent indices in topological order, ``parents[0] == -1``.

    Returns:
        ``(global_rotations (..., J, 3, 3), global_positions (..., J, 3))``.
    """
    offsets = _as_tensor(offsets, local_rotations)
    num_joints = local_rotations.shape[-3]
    if len(parents) != num_joints or offsets.shape[0] != num_joints:
        raise ValueError(
            f"pose has {num_joints} joints but the skeleton has {len(parents)} parents"
            f" and {offsets.shape[0]} offsets"
        )
    batch_shape = local_rotations.shape[:-3]
    # Joint-major, contiguous copy: each joint's (B, 3, 3) block is then contiguous, so
    # the per-joint batched matmul does not gather strided matrices (about 1.3x faster).
    local = local_rotations.reshape(-1, num_joints, 3, 3).transpose(0, 1).contiguous()
    root = root_positions.expand(batch_shape + (3,)).reshape(-1, 3)
    rotations = [local[0]]
    positions = [root]
    for j in range(1, num_joints):
        p = parents[j]
        parent_rotation = rotations[p]
        rotations.append(torch.bmm(parent_rotation, local[j]))
        positions.append(positions[p] + parent_rotation @ offsets[j])
    return (
        torch.stack(rotations, dim=1).reshape(batch_shape + (num_joints, 3, 3)),
        torch.stack(positions, dim=1).reshape(batch_shape + (num_joints, 3)),
    )


def mirror_positions(positions: torch.Tensor, skeleton: Skeleton) -> torch.Tensor:
    """Mirror joint positions ``(..., J, 3)``: negate x and swap left/right twins."""
    perm = torch.as_tensor(skeleton.mirror_index, device=positions.device)
    mirrored = positions.index_select(-2, perm).clone()
    mirrored[..., 0] = -mirrored[..., 0]
    return mirrored


def mirror_pose(
    local_rotations: torch.Tensor, root_positions: torch.Tensor, skeleton: Skeleton
) -> Tuple[torch.Tensor, torch.Tensor]:
    """Left/right mirror of a pose through the YZ plane.

    Each local rotation becomes ``S R S`` with ``S = diag(−1, 1, 1)`` (for quaternions
    this negates the y and z components) and twins swap places; the root's x is negated.
    Mirroring twice is the identity. FK of the result on ``skeleton.mirrored()`` is the
    mirror of FK of the input on ``skeleton``.
    """
    s = MIRROR.to(dtype=local_rotations.dtype, device=local_rotations.device)
    perm = torch.as_tensor(skeleton.mirror_index, device=local_rotations.device)
    rotations = s @ local_rotations.index_select(-3, perm) @ s
    root = root_positions.clone()
    root[..., 0] = -root[..., 0]
    return rotations, root


def rotate_pose_about_vertical(
    local_rotations: torch.Tensor, root_positions: torch.Tensor, angle: torch.Tensor
) -> Tuple[torch.Tensor, torch.Tensor]:
    """Turn a pose about the world Y axis through the origin by ``angle`` radians.

    ``angle`` broadcasts against the batch shape (``(...)``). Only the root changes; FK
    of the result is FK of the input rotated by the same angle.
    """
    ry = rotation_y(torch.as_tensor(angle, dtype=local_rotations.dtype, device=local_rotations.device))
    ry = ry.expand(local_rotations.shape[:-3] + (3, 3))
    rotations = local_rotations.clone()
    rotations[..., 0, :, :] = ry @ local_rotations[..., 0, :, :]
    root = (ry @ root_positions.unsqueeze(-1)).squeeze(-1)
    return rotations, root
