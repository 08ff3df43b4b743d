"""Training batches: pose augmentation and random effectors (the paper's Algorithm 1).

For each batch of ground-truth poses:

1. **Augment** (on the fly): mirror left/right with probability ``mirror_probability``
   (:func:`protores.kinematics.mirror_pose`, then positions recomputed by FK on the
   *training* skeleton, because a captured rig is never exactly symmetric and the
   network must learn poses that skeleton can reach), then turn the pose about the
   vertical (Y) axis by a uniform random angle.
2. **Effector count** ``N ~ U{min_effectors..max_effectors}``, the same for the whole
   batch; per item, ``N`` joints drawn without replacement, types uniform over
   position/rotation/look-at, except that the first ``min_positions`` are positions
   (the authors' choice, so every training request has a positional anchor).
3. **Tolerance** per effector: ``Lambda ~ U[0, 1]``, ``sigma = sigma_max · Lambda^eta``
   and loss weight ``W = min(max_weight, 1 / sigma)`` (``max_weight`` = 1 /
   :data:`protores.effectors.TOLERANCE_FLOOR`, the floor refinement adds to tolerances).
4. **Noise** with std ``sigma``: position ``g + sigma·n``; rotation ``Psi · G`` with
   ``Psi`` from Euler angles ``~ N(0, sigma²)``; look-at: a random unit local direction
   ``d``, a distance ``|N(0, lookat_distance_std²)| + 1e-3``, target
   ``g + distance · G d + sigma·n`` — so a look-at's tolerance is metres at the target
   (refinement reads it the same way).

Conventions: right-handed, Y up, metres; matrices act on column vectors; 6D = first two
matrix columns. All randomness comes from the ``torch.Generator`` passed in, so a seed
makes a batch repeatable.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Dict, Optional, Tuple

import numpy as np
import torch

from protores.effectors import POSITION, ROTATION, TOLERANCE_FLOOR, TOLERANCE_MAX, EffectorBatch
from protores.kinematics import forward_kinematics, mirror_pose, rotate_pose_about_vertical
from protores.rotations import euler_to_matrix, matrix_to_rotation_6d, quaternion_to_matrix
from protores.skeleton import Skeleton

__all__ = [
    "SamplingConfig",
    "TrainingBatch",
    "tolerance_from_lambda",
    "loss_weight_from_tolerance",
    "augment_poses",
    "sample_effector_count",
    "sample_effectors",
    "make_training_batch",
    "PoseTensors",
]


@dataclass
class SamplingConfig:
    """Algorithm 1's settings (the authors' defaults)."""

    min_effectors: int = 3
    max_effectors: int = 16
    min_positions: int = 3
    sigma_max: float = TOLERANCE_MAX
    eta: float = 13.0
    max_weight: float = 1.0 / TOLERANCE_FLOOR  # 1000: refinement's floor is the same constant
    lookat_distance_std: float = 5.0
    mirror_probability: float = 0.5
    rotate_vertical: bool = True

    def to_dict(self) -> Dict:
        return asdict(self)


@dataclass
class PoseTensors:
    """A batch of ground-truth poses (float32 tensors).

    ``local_rotations (B, J, 3, 3)``, ``root_positions (B, 3)``,
    ``global_rotations (B, J, 3, 3)``, ``global_positions (B, J, 3)``.
    """

    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    global_rotations: torch.Tensor
    global_positions: torch.Tensor


@dataclass
class TrainingBatch:
    """Ground truth plus sampled effectors and their per-effector loss weights ``(B, N)``."""

    poses: PoseTensors
    effectors: EffectorBatch
    loss_weights: torch.Tensor


def tolerance_from_lambda(lam: torch.Tensor, sigma_max: float = TOLERANCE_MAX, eta: float = 13.0) -> torch.Tensor:
    """``sigma = sigma_max · lam^eta``: most effectors nearly strict, a few loose."""
    return sigma_max * lam.pow(eta)


def loss_weight_from_tolerance(sigma: torch.Tensor, max_weight: float = 1.0 / TOLERANCE_FLOOR) -> torch.Tensor:
    """``W = min(max_weight, 1 / sigma)`` (``sigma = 0`` gives ``max_weight``)."""
    return torch.where(sigma > 0, 1.0 / sigma.clamp_min(1e-30), torch.full_like(sigma, max_weight)).clamp(max=max_weight)


def poses_from_arrays(local_quaternions: np.ndarray, root_positions: np.ndarray,
                      skeleton: Skeleton) -> PoseTensors:
    """Ground-truth :class:`PoseTensors` from dataset arrays (quaternions ``xyzw``)."""
    local = quaternion_to_matrix(torch.as_tensor(local_quaternions, dtype=torch.float32))
    root = torch.as_tensor(root_positions, dtype=torch.float32)
    g_rot, g_pos = forward_kinematics(local, root, skeleton.offsets, skeleton.parents)
    return PoseTensors(local, root, g_rot, g_pos)


def augment_poses(local_rotations: torch.Tensor, root_positions: torch.Tensor, skeleton: Skeleton,
                  generator: torch.Generator, mirror_probability: float = 0.5,
                  rotate_vertical: bool = True) -> PoseTensors:
    """Randomly mirrored and Y-rotated copies of a pose batch, with FK recomputed."""
    b = local_rotations.shape[0]
    local, root = local_rotations, root_positions
    if mirror_probability > 0:
        flip = torch.rand(b, generator=generator) < mirror_probability
        if bool(flip.any()):
            m_local, m_root = mirror_pose(local[flip], root[flip], skeleton)
            local, root = local.clone(), root.clone()
            local[flip], root[flip] = m_local, m_root
    if rotate_vertical:
        angle = torch.rand(b, generator=generator) * (2.0 * math.pi)
        local, root = rotate_pose_about_vertical(local, root, angle.to(local.dtype))
    g_rot, g_pos = forward_kinematics(local, root, skeleton.offsets, skeleton.parents)
    return PoseTensors(local, root, g_rot, g_pos)


def sample_effector_count(generator: torch.Generator, config: SamplingConfig, num_joints: int) -> int:
    """``N ~ U{min_effectors..max_effectors}``, capped at the joint count."""
    high = min(config.max_effectors, num_joints)
    low = min(config.min_effectors, high)
    return int(torch.randint(low, high + 1, (1,), generator=generator))


def _gather(values: torch.Tensor, joint_ids: torch.Tensor) -> torch.Tensor:
    """``values (B, J, ...)`` at ``joint_ids (B, N)`` → ``(B, N, ...)``."""
    rows = torch.arange(values.shape[0], device=values.device).unsqueeze(-1)
    return values[rows, joint_ids]


def sample_effectors(poses: PoseTensors, num_effectors: int, generator: torch.Generator,
                     config: SamplingConfig) -> Tuple[EffectorBatch, torch.Tensor]:
    """Random effectors on the given poses; returns ``(effectors, loss_weights (B, N))``."""
    g_rot, g_pos = poses.global_rotations, poses.global_positions
    b, j = g_pos.shape[:2]
    n = num_effectors
    if not 1 <= n <= j:
        raise ValueError(f"num_effectors must be in 1..{j}, got {n}")
    # Joints without replacement: the first n of a random permutation per item.
    joint_ids = torch.rand(b, j, generator=generator).argsort(dim=1)[:, :n]
    types = torch.randint(0, 3, (b, n), generator=generator)
    types[:, : min(config.min_positions, n)] = POSITION

    lam = torch.rand(b, n, generator=generator)
    sigma = tolerance_from_lambda(lam, config.sigma_max, config.eta)
    weights = loss_weight_from_tolerance(sigma, config.max_weight)

    joint_pos = _gather(g_pos, joint_ids)  # (B, N, 3)
    joint_rot = _gather(g_rot, joint_ids)  # (B, N, 3, 3)
    s = sigma.unsqueeze(-1)

    noisy_position = joint_pos + s * torch.randn(b, n, 3, generator=generator)
    euler = s * torch.randn(b, n, 3, generator=generator)
    noisy_rotation = euler_to_matrix(euler, "XYZ") @ joint_rot
    direction = torch.randn(b, n, 3, generator=generator)
    direction = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    distance = torch.randn(b, n, 1, generator=generator).abs() * config.lookat_distance_std + 1e-3
    aim = (joint_rot @ direction.unsqueeze(-1)).squeeze(-1)
    target = joint_pos + distance * aim + s * torch.randn(b, n, 3, generator=generator)

    zeros = torch.zeros_like(noisy_position)
    kind = types.unsqueeze(-1)
    data = torch.where(kind == POSITION, torch.cat((noisy_position, zeros), dim=-1),
                       torch.where(kind == ROTATION, matrix_to_rotation_6d(noisy_rotation),
                                   torch.cat((target, direction), dim=-1)))
    effectors = EffectorBatch(joint_ids, types, data.float(), sigma.float(), torch.ones(b, n))
    return effectors, weights.float()


def make_training_batch(local_quaternions: np.ndarray, root_positions: np.ndarray, skeleton: Skeleton,
                        generator: torch.Generator, config: Optional[SamplingConfig] = None,
                        num_effectors: Optional[int] = None, augment: bool = True) -> TrainingBatch:
    """One training (or validation) batch from dataset rows.

    ``num_effectors`` fixes N (else it is drawn from ``generator``); ``augment=False``
    skips mirroring and vertical rotation (used for the fixed validation set).
    """
    config = config or SamplingConfig()
    local = quaternion_to_matrix(torch.as_tensor(local_quaternions, dtype=torch.float32))
    root = torch.as_tensor(root_positions, dtype=torch.float32)
    if augment:
        poses = augment_poses(local, root, skeleton, generator, config.mirror_probability,
                              config.rotate_vertical)
    else:
        g_rot, g_pos = forward_kinematics(local, root, skeleton.offsets, skeleton.parents)
        poses = PoseTensors(local, root, g_rot, g_pos)
    if num_effectors is None:
        num_effectors = sample_effector_count(generator, config, skeleton.num_joints)
    effectors, loss_weights = sample_effectors(poses, num_effectors, generator, config)
    return TrainingBatch(poses, effectors, loss_weights)
