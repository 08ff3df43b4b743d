"""Effectors: what a user asks of a pose, as Python objects and as padded tensors.

Three kinds (the integer is the model's type id and the wire enum's value minus one):

* ``POSITION`` (0): the joint's world position should be ``position`` (metres).
* ``ROTATION`` (1): the joint's world rotation should be ``rotation`` — a quaternion
  ``(x, y, z, w)``, normalised on the way in.
* ``LOOK_AT`` (2): the joint's local unit ``direction`` should point at the world point
  ``target`` (metres).

``tolerance`` is the noise std the model was trained with (0 = strict): metres for a
position, radians for a rotation, and **metres at the target** for a look-at (training
moves the look-at target by that much, so the aim may miss it by about that distance).
``weight`` (blend weight; 0 removes the effector, which is also how batches are padded)
go with every effector. Only the ratios of one request's weights matter: the solver
divides them by their largest (:meth:`EffectorBatch.with_relative_weights`), so 1e-12 and
1 mean the same for a single effector.

:class:`EffectorBatch` is the tensor form the network, refinement and losses share:
``B`` requests padded to ``N`` effectors each. Its ``data`` row is the model input of
the reference: position ``[x, y, z, 0, 0, 0]``; rotation = 6D (first two matrix
columns); look-at ``[target x, y, z, local direction x, y, z]``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import List, Optional, Sequence, Union

import torch

from .rotations import geodesic_angle, matrix_to_rotation_6d, quaternion_to_matrix, rotation_6d_to_matrix

__all__ = ["POSITION", "ROTATION", "LOOK_AT", "EFFECTOR_TYPES", "TOLERANCE_FLOOR", "TOLERANCE_MAX", "Effector",
           "EffectorBatch", "effector_errors"]

POSITION, ROTATION, LOOK_AT = 0, 1, 2

# The smallest tolerance that means anything (1 mm / 1 mrad): training caps an effector's
# loss weight at 1 / TOLERANCE_FLOOR (``loss_weight_from_tolerance``) and refinement adds
# it to every tolerance, so "strict" (tolerance 0) means the same to both.
TOLERANCE_FLOOR = 1e-3
# The largest tolerance training draws (Algorithm 1's sigma_max): the loosest "hint" the
# network has seen; the solver loosens a strict target out of reach to it.
TOLERANCE_MAX = 0.1
EFFECTOR_TYPES = {"position": POSITION, "rotation": ROTATION, "look_at": LOOK_AT}


@dataclass
class Effector:
    """One effector on joint ``joint`` (an index into the skeleton)."""

    joint: int
    kind: int
    position: Optional[Sequence[float]] = None  # POSITION
    rotation: Optional[Sequence[float]] = None  # ROTATION, quaternion (x, y, z, w)
    target: Optional[Sequence[float]] = None  # LOOK_AT, world point
    direction: Optional[Sequence[float]] = None  # LOOK_AT, unit vector in the joint frame
    tolerance: float = 0.0
    weight: float = 1.0

    def data_row(self) -> List[float]:
        """The 6 model-input values for this effector (see module docstring)."""
        if self.kind == POSITION:
            return [float(v) for v in self.position] + [0.0, 0.0, 0.0]
        if self.kind == ROTATION:
            matrix = quaternion_to_matrix(torch.tensor(self.rotation, dtype=torch.float64))
            return matrix_to_rotation_6d(matrix).tolist()
        if self.kind == LOOK_AT:
            d = torch.tensor(self.direction, dtype=torch.float64)
            d = d / d.norm().clamp_min(1e-12)
            return [float(v) for v in self.target] + d.tolist()
        raise ValueError(f"unknown effector kind {self.kind}")


@dataclass
class EffectorBatch:
    """``B`` effector sets padded to ``N`` rows (padding rows have weight 0).

    Attributes:
        joint_ids: ``(B, N)`` long, joint index per effector.
        types: ``(B, N)`` long, ``POSITION``/``ROTATION``/``LOOK_AT``.
        data: ``(B, N, 6)`` float, the model-input row.
        tolerances: ``(B, N)`` float, >= 0.
        weights: ``(B, N)`` float, >= 0; 0 marks padding.
        validated: set by :func:`protores.service.validation.validate_request`, which has
            checked everything :meth:`protores.solver.Solver.check` checks (against the
            served skeleton) and made the weights relative; the solver then skips both.
    """

    joint_ids: torch.Tensor
    types: torch.Tensor
    data: torch.Tensor
    tolerances: torch.Tensor
    weights: torch.Tensor
    validated: bool = False

    @property
    def batch_size(self) -> int:
        return int(self.joint_ids.shape[0])

    @property
    def num_effectors(self) -> int:
        return int(self.joint_ids.shape[1])

    def to(self, device=None, dtype: Optional[torch.dtype] = None) -> "EffectorBatch":
        """On ``device`` with float fields of ``dtype`` (``None``: unchanged); ``self``
        when already so (a traced forward then records no copies)."""
        target = None if device is None else torch.device(device)
        if ((target is None or (self.joint_ids.device == target and self.types.device == target
                                and self.data.device == target and self.tolerances.device == target
                                and self.weights.device == target))
                and (dtype is None or self.data.dtype == self.tolerances.dtype == self.weights.dtype == dtype)):
            return self
        float_kw = {"device": device, "dtype": dtype} if dtype is not None else {"device": device}
        return EffectorBatch(
            self.joint_ids.to(device),
            self.types.to(device),
            self.data.to(**float_kw),
            self.tolerances.to(**float_kw),
            self.weights.to(**float_kw),
            self.validated,
        )

    def rows(self, index) -> "EffectorBatch":
        """The requests at ``index`` (a slice, or an index tensor or array), ``validated``
        as this batch is."""
        return EffectorBatch(self.joint_ids[index], self.types[index], self.data[index], self.tolerances[index],
                             self.weights[index], self.validated)

    def with_relative_weights(self) -> "EffectorBatch":
        """The same batch with each request's weights divided by its largest weight.

        Blend weights are relative: dividing them all by one number must not change a
        pose, yet the network's weighted means and refinement's cost see absolute values
        (and float32 cannot hold tiny ones exactly). The largest weight of a request
        becomes 1; an all-zero request stays all zero.
        """
        largest = self.weights.amax(dim=1, keepdim=True)
        scale = torch.where(largest > 0, largest, torch.ones_like(largest))
        return replace(self, weights=self.weights / scale)

    # ---------------------------------------------------------------- helpers
    def mask(self, kind: int) -> torch.Tensor:
        """``(B, N)`` bool: real (weight > 0) effectors of ``kind``."""
        return (self.types == kind) & (self.weights > 0)

    @property
    def positions(self) -> torch.Tensor:
        """``(B, N, 3)`` position targets (meaningful where ``types == POSITION``)."""
        return self.data[..., :3]

    @property
    def rotation_matrices(self) -> torch.Tensor:
        """``(B, N, 3, 3)`` rotation targets (meaningful where ``types == ROTATION``)."""
        return rotation_6d_to_matrix(self.data)

    @property
    def look_at_targets(self) -> torch.Tensor:
        return self.data[..., :3]

    @property
    def look_at_directions(self) -> torch.Tensor:
        return self.data[..., 3:]

    @staticmethod
    def from_effectors(
        requests: Sequence[Sequence[Effector]],
        num_effectors: Optional[int] = None,
        dtype: torch.dtype = torch.float32,
        device: Union[str, torch.device, None] = None,
    ) -> "EffectorBatch":
        """Pack lists of :class:`Effector` into one padded batch."""
        n = max([len(r) for r in requests] + [num_effectors or 0, 1])
        b = len(requests)
        joint_ids = torch.zeros(b, n, dtype=torch.long)
        types = torch.zeros(b, n, dtype=torch.long)
        data = torch.zeros(b, n, 6, dtype=torch.float64)
        tolerances = torch.zeros(b, n, dtype=torch.float64)
        weights = torch.zeros(b, n, dtype=torch.float64)
        for i, request in enumerate(requests):
            for k, e in enumerate(request):
                joint_ids[i, k] = int(e.joint)
                types[i, k] = int(e.kind)
                data[i, k] = torch.tensor(e.data_row(), dtype=torch.float64)
                tolerances[i, k] = float(e.tolerance)
                weights[i, k] = float(e.weight)
        return EffectorBatch(joint_ids, types, data, tolerances, weights).to(device, dtype)

    @staticmethod
    def concatenate(batches: Sequence["EffectorBatch"]) -> "EffectorBatch":
        """Stack batches along B, padding each to the largest N with weight-0 rows.

        The result is ``validated`` only when every part is.
        """
        n = max(batch.num_effectors for batch in batches)

        def pad(t: torch.Tensor, width: int) -> torch.Tensor:
            if t.shape[1] == width:
                return t
            shape = (t.shape[0], width - t.shape[1]) + tuple(t.shape[2:])
            return torch.cat((t, t.new_zeros(shape)), dim=1)

        return EffectorBatch(
            *(
                torch.cat([pad(getattr(batch, name), n) for batch in batches], dim=0)
                for name in ("joint_ids", "types", "data", "tolerances", "weights")
            ),
            validated=all(batch.validated for batch in batches),
        )


def effector_errors(global_rotations: torch.Tensor, global_positions: torch.Tensor,
                    effectors: EffectorBatch) -> torch.Tensor:
    """``(B, N)`` float64 error of each effector in a solved pose: NaN for padding (weight 0).

    The one definition of "how far is an effector from being met", used by refinement's
    reports and tests and by the evaluation metrics (which convert to mm and degrees):

    * position: distance from the joint to the target, metres;
    * rotation: geodesic angle between the joint's world rotation and the target, radians
      (:func:`protores.rotations.geodesic_angle`);
    * look-at: angle between the aim ``G_e d`` (``d`` the effector's local direction,
      normalised) and the unit vector from the joint to the target, radians.

    Angles are ``atan2(|sin|, cos)`` rather than ``acos(cos)``: exact near 0 and π, where
    ``acos`` of a rounded cosine loses half the digits (a met effector would read as about
    1e-8 rad). ``global_rotations (B, J, 3, 3)``, ``global_positions (B, J, 3)`` metres;
    computed on the positions' device.
    """
    dtype, device = torch.float64, global_positions.device
    effectors = effectors.to(device)
    index = torch.arange(global_positions.shape[0], device=device).unsqueeze(1)
    rotations = global_rotations.to(device=device, dtype=dtype)[index, effectors.joint_ids]
    positions = global_positions.to(dtype)[index, effectors.joint_ids]
    data = effectors.data.to(dtype)
    position_error = (positions - data[..., :3]).norm(dim=-1)
    rotation_error = geodesic_angle(rotations, effectors.rotation_matrices.to(dtype))
    direction = data[..., 3:] / data[..., 3:].norm(dim=-1, keepdim=True).clamp_min(1e-12)
    aim = (rotations @ direction[..., None]).squeeze(-1)
    wanted = data[..., :3] - positions
    wanted = wanted / wanted.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    look_error = torch.atan2(torch.cross(aim, wanted, dim=-1).norm(dim=-1), (aim * wanted).sum(dim=-1))
    types = effectors.types
    error = torch.where(types == POSITION, position_error,
                        torch.where(types == ROTATION, rotation_error, look_error))
    return torch.where(effectors.weights > 0, error, torch.full_like(error, float("nan")))
