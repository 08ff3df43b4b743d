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
    "joint_mirror_reflections",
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

    Three layouts compute it, picked by size: one pose without autograd (a served
    request) by pointer doubling, a few batched 4 x 4 products; from 2,048 poses without
    autograd elementwise with the batch innermost; otherwise one batched matmul per
    joint. They agree to float rounding.
    """
    offsets = _as_tensor(offsets, local_rotations)
    num_joints = local_rotations.shape[-3]
    if len(parents) != num_joints or offsets.shape[0] != num_joints:
        raise ValueError(
            f"pose has {num_joints} joints but the skeleton has {len(parents)} parents"
            f" and {offsets.shape[0]} offsets"
        )
    if _use_elementwise(local_rotations, root_positions):
        return _forward_kinematics_elementwise(local_rotations, root_positions, offsets, parents)
    if _use_doubling(local_rotations, root_positions):
        return _forward_kinematics_doubling(local_rotations, root_positions, offsets, parents)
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


# From this many poses on, CPU FK without autograd is faster elementwise (below).
_ELEMENTWISE_MIN_POSES = 2048


def _use_elementwise(local_rotations: torch.Tensor, root_positions: torch.Tensor) -> bool:
    """Whether :func:`_forward_kinematics_elementwise` is the faster path: large CPU
    batches with no gradient to track (its many small backward steps cost more than
    the batched matmuls' when training)."""
    needs_grad = torch.is_grad_enabled() and (local_rotations.requires_grad or root_positions.requires_grad)
    poses = local_rotations.numel() // max(1, 9 * local_rotations.shape[-3])
    return (
        local_rotations.device.type == "cpu"
        and not needs_grad
        and poses >= _ELEMENTWISE_MIN_POSES
        and root_positions.shape[:-1] == local_rotations.shape[:-3]
        and root_positions.dtype == local_rotations.dtype
    )


def _use_doubling(local_rotations: torch.Tensor, root_positions: torch.Tensor) -> bool:
    """Whether :func:`_forward_kinematics_doubling` is the faster path: one pose, no
    autograd (a served request). There the cost is the number of torch calls, and it
    makes a handful where the per-joint loop makes three per joint; from a few poses on its 4 x 4 products cost more than they save."""
    needs_grad = torch.is_grad_enabled() and (local_rotations.requires_grad or root_positions.requires_grad)
    return (not needs_grad and local_rotations.dim() >= 3 and local_rotations.numel() == 9 * local_rotations.shape[-3]
            and root_positions.numel() == 3 and root_positions.dtype == local_rotations.dtype)


def _doubling_steps(parents: Sequence[int]) -> Tuple[torch.Tensor, ...]:
    """Pointer-doubling schedule: per step, the frame each of the ``J + 1`` frames is
    composed with (frame ``J`` is the world, the identity, its own pointer), as CPU
    index tensors made once per skeleton."""
    key = tuple(int(p) for p in parents)
    steps = _DOUBLING_STEPS.get(key)
    if steps is None:
        world = len(key)
        pointer = [world if p < 0 else p for p in key] + [world]
        plan = []
        while any(p != world for p in pointer[:world]):
            with torch.inference_mode(False):  # cached: a plain tensor, whatever mode the first caller is in
                plan.append(torch.tensor(pointer))
            pointer = [pointer[p] for p in pointer]
        steps = _DOUBLING_STEPS[key] = tuple(plan)
    return steps


_DOUBLING_STEPS: dict = {}


def _forward_kinematics_doubling(local_rotations, root_positions, offsets, parents):
    """The same FK by pointer doubling over homogeneous 4 x 4 frames.

    Frame ``j`` starts as ``[R_j | offset_j]`` in its parent's frame (the root's
    ``[R_0 | root]`` in the world's) and points at its parent; each step composes every
    frame with the one it points at and the pointers jump twice as far, so a chain of
    depth ``D`` is done in ``ceil(log2(D + 1))`` batched products (3 for a humanoid's
    19 joints). The products associate differently from the per-joint loop: the same
    result to float rounding (a few 1e-7 in float32).
    """
    batch_shape = local_rotations.shape[:-3]
    num_joints = local_rotations.shape[-3]
    local = local_rotations.reshape(1, num_joints, 3, 3)
    translations = torch.cat((root_positions.reshape(1, 1, 3), offsets[1:].unsqueeze(0)), dim=1)
    last_row = local.new_tensor([0.0, 0.0, 0.0, 1.0]).expand(1, num_joints, 1, 4)
    frames = torch.cat((torch.cat((local, translations.unsqueeze(-1)), dim=-1), last_row), dim=-2)
    world = torch.eye(4, dtype=local.dtype, device=local.device).expand(1, 1, 4, 4)
    frames = torch.cat((frames, world), dim=1)
    for pointer in _doubling_steps(parents):
        frames = frames.index_select(1, pointer.to(local.device)) @ frames
    frames = frames[:, :num_joints, :3]
    return (frames[..., :3].reshape(batch_shape + (num_joints, 3, 3)),
            frames[..., 3].reshape(batch_shape + (num_joints, 3)))


def _forward_kinematics_elementwise(local_rotations, root_positions, offsets, parents):
    """The same FK with the batch as the innermost, contiguous axis.

    Each ``G_parent @ R_j`` becomes three broadcast multiply-adds over vectors of all
    poses instead of one tiny matmul per pose (about 1.3x faster for 4,096 poses on
    CPU); the layout changes are 2-D transposes.
    """
    batch_shape = local_rotations.shape[:-3]
    num_joints = local_rotations.shape[-3]
    flat = local_rotations.reshape(-1, num_joints * 9)
    local = flat.t().contiguous().reshape(num_joints, 3, 3, flat.shape[0])  # (J, 3, 3, B)
    rotations = [local[0]]
    positions = [root_positions.reshape(-1, 3).t()]  # (3, B)
    for j in range(1, num_joints):
        p = parents[j]
        parent, child = rotations[p], local[j]  # (3, 3, B)
        rotations.append(parent[:, 0, None] * child[None, 0] + parent[:, 1, None] * child[None, 1] + parent[:, 2, None] * child[None, 2])
        offset = offsets[j]
        position = torch.addcmul(positions[p], parent[:, 0], offset[0])
        position = torch.addcmul(position, parent[:, 1], offset[1])
        positions.append(torch.addcmul(position, parent[:, 2], offset[2]))
    global_rotations = torch.stack(rotations).reshape(num_joints * 9, -1).t().contiguous()
    global_positions = torch.stack(positions).reshape(num_joints * 3, -1).t().contiguous()
    return (
        global_rotations.reshape(batch_shape + (num_joints, 3, 3)),
        global_positions.reshape(batch_shape + (num_joints, 3)),
    )


def mirror_positions(positions: torch.Tensor, skeleton: Skeleton) -> torch.Tensor:
    """Mirror joint positions ``(..., J, 3)``: negate x and swap left/right twins."""
    perm = torch.as_tensor(skeleton.mirror_index, device=positions.device)
    mirrored = positions.index_select(-2, perm).clone()
    mirrored[..., 0] = -mirrored[..., 0]
    return mirrored


# The three axis reflections a joint's local frame may mirror by (x, y or z negated).
_AXIS_REFLECTIONS = np.array([np.diag([-1.0, 1.0, 1.0]), np.diag([1.0, -1.0, 1.0]), np.diag([1.0, 1.0, -1.0])])


def joint_mirror_reflections(skeleton: Skeleton) -> np.ndarray:
    """Per joint, the axis reflection ``T_j`` ``(J, 3, 3)`` of its local frame under
    left/right mirroring: the one that maps the twin's child offsets onto its own,
    ``T_j · offset(twin of c) ≈ offset(c)`` for every child ``c`` of ``j``.

    A rig whose local frames are aligned with the world (CMU) gets ``S = diag(−1, 1, 1)``
    everywhere; a rig whose bones run along a local axis (Bandai: along local X) gets
    the reflection of that rig's own left/right axis. A joint without children, or whose
    children do not tell, keeps its parent's reflection. A joint and its twin share one.
    """
    twin = skeleton.mirror_index
    offsets = skeleton.offsets
    reflections = np.empty((skeleton.num_joints, 3, 3))
    for j in range(skeleton.num_joints):
        children = [c for c in range(1, skeleton.num_joints) if skeleton.parents[c] in (j, twin[j])]
        errors = np.zeros(3)
        for c in children:
            # a child of j pairs with the twin of c, a child of j's twin
            own, other = (c, twin[c]) if skeleton.parents[c] == j else (twin[c], c)
            errors += np.abs(_AXIS_REFLECTIONS @ offsets[other] - offsets[own]).max(axis=1)
        informative = errors.max() - errors.min() > 1e-9
        if informative or j == 0:
            reflections[j] = _AXIS_REFLECTIONS[int(np.argmin(errors))]
        else:
            reflections[j] = reflections[skeleton.parents[j]]
    return reflections


def mirror_pose(
    local_rotations: torch.Tensor, root_positions: torch.Tensor, skeleton: Skeleton
) -> Tuple[torch.Tensor, torch.Tensor]:
    """Left/right mirror of a pose through the world YZ plane, on the same skeleton.

    The mirrored world frame of joint ``j``'s twin is ``S · G_j · T_j`` with
    ``S = diag(−1, 1, 1)`` and ``T_j`` the joint's frame reflection
    (:func:`joint_mirror_reflections`), so each local rotation becomes
    ``T_parent · R_j · T_j`` (the root's ``S · R_0 · T_0``), twins swap places and the
    root's x is negated. For world-aligned rigs (CMU) this is ``S R S``: negating the
    quaternion's y and z. Mirroring twice is the identity. FK of the result on
    ``skeleton`` is the mirror of FK of the input, up to the rig's own asymmetry.
    """
    dtype, device = local_rotations.dtype, local_rotations.device
    reflections = torch.as_tensor(joint_mirror_reflections(skeleton), dtype=dtype, device=device)
    parent_reflections = reflections[[0] + list(skeleton.parents[1:])].clone()
    parent_reflections[0] = MIRROR.to(dtype=dtype, device=device)
    perm = torch.as_tensor(skeleton.mirror_index, device=device)
    # joint j' (twin of j) gets T_parent(j) · R_j · T_j; T of a joint equals its twin's
    rotations = parent_reflections @ local_rotations.index_select(-3, perm) @ reflections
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
