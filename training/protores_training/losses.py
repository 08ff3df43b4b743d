"""Training losses (the paper's terms and scales).

Terms, each a scalar, with default scales ``position x100``, ``rotation/look-at x1``:

* ``gpd_position`` / ``fk_position``: mean squared error (over joints and the 3
  coordinates, m²) of the GPD's unconstrained positions / the FK positions. Each is the
  sum of a *deterministic* part (every joint, weight 1) and a *randomised* part (the
  joints that carry a position effector, weighted by the effector's loss weight ``W``
  and normalised by the sum of those weights), so strict effectors pull hardest.
* ``local_rotation``: mean geodesic angle (radians) over all local rotations.
* ``world_rotation``: geodesic angle between the predicted world rotation of each
  rotation-effector joint and the true one, ``W``-weighted mean.
* ``look_at``: angle (radians) between the predicted aiming axis ``Ĝ_j d`` and the unit
  vector from the predicted joint position to the effector's target, ``W``-weighted.

A term with nothing to score (no rotation effector in the batch, say) is exactly 0.
Conventions: right-handed, Y up, metres; matrices act on column vectors.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Dict

import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch
from protores.networks import ModelOutput
from protores.rotations import geodesic_angle

__all__ = [
    "LossScales",
    "weighted_mean",
    "position_loss",
    "world_rotation_loss",
    "look_at_loss",
    "vector_angle",
    "protores_loss",
]


@dataclass
class LossScales:
    """Multipliers of the terms in the total (the paper's defaults)."""

    gpd_position: float = 100.0
    fk_position: float = 100.0
    local_rotation: float = 1.0
    world_rotation: float = 1.0
    look_at: float = 1.0

    def to_dict(self) -> Dict[str, float]:
        return asdict(self)


def weighted_mean(values: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """``sum(w v) / sum(w)``; exactly 0 when every weight is 0."""
    total = weights.sum()
    return (values * weights).sum() / total.clamp_min(1e-12) if bool(total > 0) else values.sum() * 0.0


def _gather(values: torch.Tensor, joint_ids: torch.Tensor) -> torch.Tensor:
    rows = torch.arange(values.shape[0], device=values.device).unsqueeze(-1)
    return values[rows, joint_ids]


def position_loss(predicted: torch.Tensor, target: torch.Tensor, effectors: EffectorBatch,
                  loss_weights: torch.Tensor) -> torch.Tensor:
    """Deterministic + randomised position MSE (m²) of ``(B, J, 3)`` positions."""
    squared = (predicted - target).pow(2).mean(dim=-1)  # (B, J)
    deterministic = squared.mean()
    at_effectors = _gather(squared, effectors.joint_ids)  # (B, N)
    w = loss_weights * effectors.mask(POSITION).to(loss_weights.dtype)
    return deterministic + weighted_mean(at_effectors, w)


def world_rotation_loss(predicted_global: torch.Tensor, true_global: torch.Tensor,
                        effectors: EffectorBatch, loss_weights: torch.Tensor) -> torch.Tensor:
    """``W``-weighted geodesic angle at the rotation-effector joints (radians)."""
    angle = geodesic_angle(_gather(predicted_global, effectors.joint_ids),
                           _gather(true_global, effectors.joint_ids))
    w = loss_weights * effectors.mask(ROTATION).to(loss_weights.dtype)
    return weighted_mean(angle, w)


def vector_angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle in ``[0, π]`` between vectors ``(..., 3)`` by ``atan2(|a×b|, a·b)``.

    Accurate near 0 and π (unlike ``arccos``); the tiny constant keeps the norm's
    gradient finite when the vectors are parallel.
    """
    cross = torch.cross(a, b, dim=-1)
    sin = torch.sqrt((cross * cross).sum(dim=-1) + 1e-20)
    return torch.atan2(sin, (a * b).sum(dim=-1))


def look_at_loss(predicted_global_rotations: torch.Tensor, predicted_positions: torch.Tensor,
                 effectors: EffectorBatch, loss_weights: torch.Tensor) -> torch.Tensor:
    """``W``-weighted angle between each look-at joint's aim and its target (radians)."""
    rotation = _gather(predicted_global_rotations, effectors.joint_ids)
    position = _gather(predicted_positions, effectors.joint_ids)
    aim = (rotation @ effectors.look_at_directions.unsqueeze(-1)).squeeze(-1)
    wanted = effectors.look_at_targets - position
    wanted = wanted / wanted.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    w = loss_weights * effectors.mask(LOOK_AT).to(loss_weights.dtype)
    return weighted_mean(vector_angle(aim, wanted), w)


def protores_loss(output: ModelOutput, true_local: torch.Tensor, true_global_rotations: torch.Tensor,
                  true_global_positions: torch.Tensor, effectors: EffectorBatch,
                  loss_weights: torch.Tensor, scales: LossScales = LossScales()) -> Dict[str, torch.Tensor]:
    """All terms (unscaled) plus ``"total"`` (the scaled sum) as a dict of scalars."""
    terms = {
        "gpd_position": position_loss(output.gpd_positions, true_global_positions, effectors, loss_weights),
        "fk_position": position_loss(output.global_positions, true_global_positions, effectors, loss_weights),
        "local_rotation": geodesic_angle(output.local_rotations, true_local).mean(),
        "world_rotation": world_rotation_loss(output.global_rotations, true_global_rotations,
                                              effectors, loss_weights),
        "look_at": look_at_loss(output.global_rotations, output.global_positions, effectors, loss_weights),
    }
    scale = scales.to_dict()
    terms["total"] = sum(scale[name] * value for name, value in terms.items())
    return terms
