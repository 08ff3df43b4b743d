"""The pieces every architecture shares: FC blocks, the blend-weighted row mean, the
translation-invariance centroid, and the output assembly (GPD root, 6D rotations, FK).

Conventions: right-handed, Y up, metres; matrices act on column vectors.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Tuple

import torch
from torch import nn

from ..effectors import LOOK_AT, POSITION, EffectorBatch
from ..kinematics import forward_kinematics
from ..rotations import rotation_6d_to_matrix
from ..skeleton import Skeleton

__all__ = [
    "ModelOutput",
    "FCBlock",
    "FCResidualStack",
    "IDENTITY_6D",
    "count_parameters",
    "weighted_mean_rows",
    "positional_centroid",
    "centre_effector_data",
    "attach_skeleton",
    "pose_from_decoders",
]

# 6D of the identity rotation: columns x = (1, 0, 0), y = (0, 1, 0).
IDENTITY_6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


@dataclass
class ModelOutput:
    """What every architecture returns (all float tensors on the model's device).

    Attributes:
        gpd_positions: ``(B, J, 3)`` the global position decoder's unconstrained joint
            positions, world frame, metres.
        local_rotations: ``(B, J, 3, 3)`` per joint in its parent's frame (root: world).
        root_positions: ``(B, 3)`` world, metres (the GPD's root position).
        global_rotations: ``(B, J, 3, 3)`` FK world rotations.
        global_positions: ``(B, J, 3)`` FK world positions of ``local_rotations`` placed
            at ``root_positions``.
    """

    gpd_positions: torch.Tensor
    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    global_rotations: torch.Tensor
    global_positions: torch.Tensor


def count_parameters(module: nn.Module) -> int:
    """Number of trainable scalars."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


class FCBlock(nn.Module):
    """One fully connected block with a forecast and (optionally) a backcast.

    ``h = act(Lin(in→w)(x))``, then ``L−1`` times ``h = act(Lin(w→w)(h))`` with dropout;
    forecast ``f = Lin(w→out)(h)``; backcast ``b = ReLU(h + Lin(in→w)(x))`` (width ``w``).
    The last block of a stack has no use for a backcast and is built without one, so
    every parameter receives a gradient (DDP requires that).
    """

    def __init__(self, in_dim: int, width: int, layers: int, out_dim: int,
                 dropout: float, negative_slope: float, with_backcast: bool = True):
        super().__init__()
        linears = [nn.Linear(in_dim, width)] + [nn.Linear(width, width) for _ in range(layers - 1)]
        self.linears = nn.ModuleList(linears)
        self.activation = nn.LeakyReLU(negative_slope)
        self.dropout = nn.Dropout(dropout)
        self.forecast = nn.Linear(width, out_dim)
        self.backcast_skip = nn.Linear(in_dim, width) if with_backcast else None

    def forward(self, x: torch.Tensor) -> Tuple[Optional[torch.Tensor], torch.Tensor]:
        h = x
        # Dropout is the identity in eval mode; skipping its call saves real time at batch 1.
        drop = self.training and self.dropout.p > 0
        for linear in self.linears:
            h = self.activation(linear(h))
            if drop:
                h = self.dropout(h)
        forecast = self.forecast(h)
        backcast = torch.relu(h + self.backcast_skip(x)) if self.backcast_skip is not None else None
        return backcast, forecast


class FCResidualStack(nn.Module):
    """Blocks in sequence; block ``r+1`` reads block ``r``'s backcast; forecasts summed."""

    def __init__(self, in_dim: int, width: int, layers: int, blocks: int, out_dim: int,
                 dropout: float, negative_slope: float):
        super().__init__()
        self.blocks = nn.ModuleList(
            FCBlock(in_dim if r == 0 else width, width, layers, out_dim, dropout,
                    negative_slope, with_backcast=r < blocks - 1)
            for r in range(blocks)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        total = None
        for block in self.blocks:
            x, forecast = block(x)
            total = forecast if total is None else total + forecast
        return total


def weighted_mean_rows(values: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Blend-weighted mean over the row axis: ``sum_i w_i v_i / sum_i w_i``.

    ``values (B, N, D)``, ``weights (B, N)`` → ``(B, D)``. Rows of weight 0 contribute
    nothing; an all-zero weight row gives 0 (not NaN). Scaling all weights of a row by
    any positive number leaves its mean unchanged (no floor on the sum: a floor made
    tiny weights shrink the mean towards 0).
    """
    total = (values * weights.unsqueeze(-1)).sum(dim=1)
    norm = weights.sum(dim=1, keepdim=True)
    return total / torch.where(norm > 0, norm, torch.ones_like(norm))


def positional_centroid(effectors: EffectorBatch) -> torch.Tensor:
    """``(B, 3)`` blend-weighted centroid of the ``POSITION`` targets (0 when none)."""
    position_weights = effectors.weights * (effectors.types == POSITION).to(effectors.weights.dtype)
    return weighted_mean_rows(effectors.data[..., :3], position_weights)


def centre_effector_data(effectors: EffectorBatch, centroid: torch.Tensor) -> torch.Tensor:
    """``(B, N, 6)`` data rows with ``centroid`` subtracted from position/look-at points."""
    is_point = (effectors.types == POSITION) | (effectors.types == LOOK_AT)
    shift = centroid.unsqueeze(1) * is_point.unsqueeze(-1).to(centroid.dtype)
    data = effectors.data
    return torch.cat((data[..., :3] - shift, data[..., 3:]), dim=-1)


def attach_skeleton(module: nn.Module, skeleton: Skeleton) -> int:
    """Give an architecture what :func:`pose_from_decoders` needs; returns ``J``.

    Sets ``skeleton``, ``parents`` and ``num_joints`` and registers the rest offsets as
    the float32 buffer ``offsets`` (saved in checkpoints, moved with the module).
    """
    module.skeleton = skeleton
    module.parents = list(skeleton.parents)
    module.num_joints = skeleton.num_joints
    module.register_buffer("offsets", torch.as_tensor(skeleton.offsets, dtype=torch.float32))
    return module.num_joints


def pose_from_decoders(gpd_positions: torch.Tensor, rotations_6d: torch.Tensor,
                       offsets: torch.Tensor, parents: List[int]) -> ModelOutput:
    """Assemble a :class:`ModelOutput` from world-frame GPD positions and 6D rotations.

    ``gpd_positions (B, J, 3)``, ``rotations_6d (B, J, 6)``; the root position is the
    GPD's root; global pose by FK. Shared by every architecture.
    """
    local_rotations = rotation_6d_to_matrix(rotations_6d)
    root_positions = gpd_positions[:, 0]
    global_rotations, global_positions = forward_kinematics(
        local_rotations, root_positions, offsets, parents
    )
    return ModelOutput(gpd_positions, local_rotations, root_positions, global_rotations, global_positions)
