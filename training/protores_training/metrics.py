"""Eval-set metrics: the paper's three, plus the errors an animator actually sees.

Conventions: right-handed, Y up, metres; rotation matrices act on column vectors.
Every function takes batched torch tensors (any float dtype; computed in float64) and is
pure. Per-pose values are returned so that results can be pooled over files exactly
(concatenate, then average) — :class:`MetricAccumulator` does that.

The paper's metrics (Table 1 of ProtoRes):

* ``root_mse`` (L_gpd-L2): mean over poses and the 3 coordinates of the squared root
  position error, m². The authors' code scores the root only, and so do we.
* ``fk_mse`` (L_ikd-L2): mean over poses, all joints and the 3 coordinates of the squared
  error of the FK joint positions, m².
* ``local_geodesic`` (L_loc-geo): mean geodesic angle over all local rotations, radians.

Animator-facing metrics (only effectors with weight > 0 count):

* ``position_effector_mm``: distance of each *strict* (tolerance 0) positional effector's
  joint from its target, millimetres; reported as mean, 95th percentile and max.
* ``rotation_effector_deg``: geodesic angle between a rotation effector's target and the
  joint's solved world rotation, degrees; mean, p95 and max.
* ``look_at_deg``: angle between the joint's solved aiming axis (world rotation times the
  local direction) and the unit vector from the joint to the target, degrees; mean, p95
  and max.

The posing metrics of the editing scenarios (grounding, drag coherence, naturalness) are
:mod:`protores_training.posing_metrics`.

The three effector errors are :func:`protores.effectors.effector_errors` (the measure
refinement reports too), in millimetres and degrees.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch, effector_errors
from protores.rotations import geodesic_angle

__all__ = [
    "root_squared_error",
    "fk_squared_error",
    "local_geodesic",
    "position_effector_errors_mm",
    "rotation_effector_errors_deg",
    "look_at_errors_deg",
    "PoseMetricSamples",
    "pose_metric_samples",
    "MetricAccumulator",
    "summarize",
    "METRIC_KEYS",
]

# Keys of a summary dict, in table order.
METRIC_KEYS = (
    "root_mse",
    "fk_mse",
    "local_geodesic",
    "position_effector_mm_mean",
    "position_effector_mm_p95",
    "rotation_effector_deg_mean",
    "look_at_deg_mean",
    "position_effector_mm_max",
    "rotation_effector_deg_p95",
    "rotation_effector_deg_max",
    "look_at_deg_p95",
    "look_at_deg_max",
)


def _f64(t: torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(t).detach().to(dtype=torch.float64, device="cpu")


def root_squared_error(pred_root: torch.Tensor, true_root: torch.Tensor) -> torch.Tensor:
    """Per-pose mean over the 3 coordinates of the squared root error, ``(B,)`` m²."""
    return ((_f64(pred_root) - _f64(true_root)) ** 2).mean(dim=-1)


def fk_squared_error(pred_positions: torch.Tensor, true_positions: torch.Tensor) -> torch.Tensor:
    """Per-pose mean over joints and coordinates of squared FK position error, ``(B,)`` m².

    Inputs are ``(B, J, 3)`` world joint positions.
    """
    return ((_f64(pred_positions) - _f64(true_positions)) ** 2).mean(dim=(-1, -2))


def local_geodesic(pred_local: torch.Tensor, true_local: torch.Tensor) -> torch.Tensor:
    """Per-pose mean geodesic angle over all local rotations ``(B, J, 3, 3)``, ``(B,)`` rad."""
    return geodesic_angle(_f64(pred_local), _f64(true_local)).mean(dim=-1)


def _errors_where(effectors: EffectorBatch, global_rotations: torch.Tensor, global_positions: torch.Tensor,
                  mask: torch.Tensor) -> torch.Tensor:
    """:func:`protores.effectors.effector_errors` (metres / radians) at ``mask``, flattened."""
    errors = effector_errors(_f64(global_rotations), _f64(global_positions), effectors.to("cpu"))
    return errors[mask.cpu()]


def position_effector_errors_mm(
    effectors: EffectorBatch, global_positions: torch.Tensor, strict_only: bool = True
) -> torch.Tensor:
    """Distances (mm) of positional effector joints from their targets, flattened ``(K,)``.

    ``global_positions`` are the solved ``(B, J, 3)`` positions in metres. With
    ``strict_only`` only tolerance-0 effectors count (the ones a user pins).
    """
    mask = effectors.mask(POSITION)
    if strict_only:
        mask &= effectors.tolerances == 0
    # Position errors need no rotations: identities stand in for them.
    rotations = torch.eye(3, dtype=torch.float64).expand(global_positions.shape[:-1] + (3, 3))
    return _errors_where(effectors, rotations, global_positions, mask) * 1000.0


def rotation_effector_errors_deg(effectors: EffectorBatch, global_rotations: torch.Tensor) -> torch.Tensor:
    """Angles (degrees) between rotation targets and solved world rotations, ``(K,)``.

    ``global_rotations`` are the solved ``(B, J, 3, 3)`` world rotation matrices.
    """
    positions = torch.zeros(global_rotations.shape[:-1], dtype=torch.float64)  # unused by rotation errors
    return torch.rad2deg(_errors_where(effectors, global_rotations, positions, effectors.mask(ROTATION)))


def look_at_errors_deg(
    effectors: EffectorBatch, global_rotations: torch.Tensor, global_positions: torch.Tensor
) -> torch.Tensor:
    """Angles (degrees) between each look-at joint's aiming axis and its target, ``(K,)``.

    The aiming axis is ``G_j · d`` (``d`` the effector's local unit direction); the wanted
    direction is the unit vector from the solved joint position to the target.
    """
    return torch.rad2deg(_errors_where(effectors, global_rotations, global_positions, effectors.mask(LOOK_AT)))


@dataclass
class PoseMetricSamples:
    """Raw per-pose and per-effector values for one batch; pooled by concatenation."""

    root_sq: np.ndarray
    fk_sq: np.ndarray
    local_geo: np.ndarray
    position_mm: np.ndarray
    rotation_deg: np.ndarray
    look_at_deg: np.ndarray


def pose_metric_samples(
    effectors: EffectorBatch,
    pred_root: torch.Tensor,
    pred_local: torch.Tensor,
    pred_global_rotations: torch.Tensor,
    pred_global_positions: torch.Tensor,
    true_root: torch.Tensor,
    true_local: torch.Tensor,
    true_global_positions: torch.Tensor,
) -> PoseMetricSamples:
    """All metric samples for a batch of solved poses against the ground truth.

    Rotations are matrices ``(B, J, 3, 3)``; positions ``(B, J, 3)`` metres.
    """
    return PoseMetricSamples(
        root_sq=root_squared_error(pred_root, true_root).numpy(),
        fk_sq=fk_squared_error(pred_global_positions, true_global_positions).numpy(),
        local_geo=local_geodesic(pred_local, true_local).numpy(),
        position_mm=position_effector_errors_mm(effectors, pred_global_positions).numpy(),
        rotation_deg=rotation_effector_errors_deg(effectors, pred_global_rotations).numpy(),
        look_at_deg=look_at_errors_deg(effectors, pred_global_rotations, pred_global_positions).numpy(),
    )


def _mean_or_none(values: np.ndarray) -> Optional[float]:
    return float(np.mean(values)) if values.size else None


def _p95_or_none(values: np.ndarray) -> Optional[float]:
    return float(np.percentile(values, 95)) if values.size else None


def _max_or_none(values: np.ndarray) -> Optional[float]:
    return float(np.max(values)) if values.size else None


def summarize(samples: PoseMetricSamples) -> Dict[str, Optional[float]]:
    """Reduce samples to the :data:`METRIC_KEYS` dict (``None`` where nothing to score).

    The p95 is numpy's default linear-interpolation percentile.
    """
    return {
        "root_mse": _mean_or_none(samples.root_sq),
        "fk_mse": _mean_or_none(samples.fk_sq),
        "local_geodesic": _mean_or_none(samples.local_geo),
        "position_effector_mm_mean": _mean_or_none(samples.position_mm),
        "position_effector_mm_p95": _p95_or_none(samples.position_mm),
        "rotation_effector_deg_mean": _mean_or_none(samples.rotation_deg),
        "look_at_deg_mean": _mean_or_none(samples.look_at_deg),
        "position_effector_mm_max": _max_or_none(samples.position_mm),
        "rotation_effector_deg_p95": _p95_or_none(samples.rotation_deg),
        "rotation_effector_deg_max": _max_or_none(samples.rotation_deg),
        "look_at_deg_p95": _p95_or_none(samples.look_at_deg),
        "look_at_deg_max": _max_or_none(samples.look_at_deg),
        "num_poses": int(samples.root_sq.size),
    }


@dataclass
class MetricAccumulator:
    """Collects :class:`PoseMetricSamples` (per file) and pools them on demand."""

    parts: List[PoseMetricSamples] = field(default_factory=list)

    def add(self, samples: PoseMetricSamples) -> None:
        self.parts.append(samples)

    def pooled(self) -> PoseMetricSamples:
        if not self.parts:
            empty = np.zeros(0)
            return PoseMetricSamples(empty, empty, empty, empty, empty, empty)
        return PoseMetricSamples(
            *(
                np.concatenate([getattr(p, name) for p in self.parts])
                for name in ("root_sq", "fk_sq", "local_geo", "position_mm", "rotation_deg", "look_at_deg")
            )
        )

    def summary(self) -> Dict[str, Optional[float]]:
        return summarize(self.pooled())

