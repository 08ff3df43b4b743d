"""Posing metrics: what a posing tool needs beside the paper's accuracy numbers.

Pure, batched functions on torch tensors (computed in float64 on the CPU unless said);
each states its units. The editing-scenario evaluation
(:mod:`protores_training.scenario_eval`) reduces them to percentiles. Conventions:
right-handed, Y up, metres, floor at y = 0 unless given; quaternions ``(x, y, z, w)``;
rotation matrices act on column vectors.

* :func:`lowest_joint_height` — grounding: height (m) of the lowest of some joints (the
  foot joints: ankles and toes) above the floor; negative below it.
* :func:`step_displacements`, :func:`jump_ratios` — drag coherence: per step, the
  largest displacement (m) of a joint no effector constrains, and that divided by the
  moved effector's step length (dimensionless).
* :class:`NaturalnessReference` — naturalness: per joint, the geodesic angle (rad) of a
  solved local rotation to the nearest local rotation of the same joint in a reference
  set of poses (the training split); and the root-relative RMS joint distance (m) of a
  whole pose to the nearest reference pose. Both after removing each pose's heading
  (its turn about Y), since training turns every pose about Y at random.
"""
from __future__ import annotations

import math
from typing import Dict, Iterable, Optional, Sequence, Tuple

import numpy as np
import torch

from protores.rotations import matrix_to_quaternion, quaternion_to_matrix, rotation_y

__all__ = [
    "lowest_joint_height",
    "step_displacements",
    "jump_ratios",
    "heading_angles",
    "remove_heading",
    "nearest_rotation_angles",
    "nearest_pose_distances",
    "NaturalnessReference",
    "percentiles",
]


def _f64(t) -> torch.Tensor:
    return torch.as_tensor(t).detach().to(dtype=torch.float64, device="cpu")


def lowest_joint_height(global_positions: torch.Tensor, joints: Sequence[int], floor: float = 0.0) -> torch.Tensor:
    """``(B,)`` metres: the smallest ``y`` among ``joints`` minus ``floor`` (negative:
    below the floor). ``global_positions`` ``(B, J, 3)`` metres."""
    return _f64(global_positions)[:, list(joints), 1].amin(dim=1) - float(floor)


def step_displacements(previous_positions: torch.Tensor, positions: torch.Tensor,
                       free: torch.Tensor) -> torch.Tensor:
    """``(B,)`` metres: per step, the largest distance any *free* joint moved.

    ``previous_positions``, ``positions``: ``(B, J, 3)`` metres, the pose before and after
    the step; ``free``: ``(B, J)`` bool, joints no effector of the step's request is on.
    A step with no free joint gives 0.
    """
    moved = (_f64(positions) - _f64(previous_positions)).norm(dim=-1)
    return torch.where(free.cpu(), moved, torch.zeros_like(moved)).amax(dim=1)


def jump_ratios(previous_positions: torch.Tensor, positions: torch.Tensor, free: torch.Tensor,
                step_lengths: torch.Tensor) -> torch.Tensor:
    """``(B,)`` dimensionless: :func:`step_displacements` divided by ``step_lengths``
    ``(B,)`` (metres, how far the moved effector's target went in that step; > 0).

    A coherent drag moves the body about as much as the hand (the elbow a little less,
    the shoulder less still): ratios near or below 1. A ratio of 10 means some joint
    jumped ten times as far as the hand was moved.
    """
    return step_displacements(previous_positions, positions, free) / _f64(step_lengths).clamp_min(1e-9)


# ---------------------------------------------------------------- heading
def heading_angles(root_rotations: torch.Tensor, forward: Sequence[float]) -> torch.Tensor:
    """``(B,)`` radians: the turn about +Y that takes the horizontal ``forward`` (the rest
    pose's facing) to the horizontal part of ``R_root · forward``. ``root_rotations``
    ``(B, 3, 3)`` world rotation matrices of the root."""
    f = _f64(forward)
    aim = _f64(root_rotations) @ f
    return torch.atan2(aim[:, 0], aim[:, 2]) - math.atan2(float(f[0]), float(f[2]))


def remove_heading(local_rotations: torch.Tensor, global_positions: torch.Tensor, root_positions: torch.Tensor,
                   forward: Sequence[float]) -> Tuple[torch.Tensor, torch.Tensor]:
    """A pose turned about Y to face ``forward`` with its root at the origin.

    Returns ``(local rotations (B, J, 3, 3), root-relative positions (B, J, 3))``: the
    root's rotation becomes ``Ry(-h) R_root`` (``h`` = :func:`heading_angles`), the other
    local rotations are unchanged, positions become ``Ry(-h) (p - root)`` metres.
    """
    local = _f64(local_rotations).clone()
    turn = rotation_y(-heading_angles(local[:, 0], forward))  # (B, 3, 3)
    local[:, 0] = turn @ local[:, 0]
    relative = _f64(global_positions) - _f64(root_positions)[:, None, :]
    return local, relative @ turn.transpose(1, 2)


# ---------------------------------------------------------------- nearest neighbours
def _chunks(count: int, size: int) -> Iterable[Tuple[int, int]]:
    for start in range(0, count, size):
        yield start, min(start + size, count)


def nearest_rotation_angles(quaternions: torch.Tensor, reference: torch.Tensor, chunk: int = 128) -> torch.Tensor:
    """``(S, J)`` radians: per joint, the geodesic angle from each of ``quaternions``
    ``(S, J, 4)`` to the nearest of that joint's ``reference`` ``(T, J, 4)`` rotations
    (unit quaternions, either sign: the angle is ``2 acos |q · r|``).

    The nearest is found by float32 matrix products, joint by joint and ``chunk`` poses
    at a time (the largest and smallest dot, so no ``|·|`` pass over the products); its
    angle is then recomputed in float64 as ``4 atan2(|q - r|, |q + r|)`` with ``r``'s sign
    matched to ``q`` (exact near 0, where ``acos`` of a rounded dot is not). float32 tells
    apart candidates more than about 0.05° apart; the angle returned is exact for the one chosen.
    """
    q, r = _f64(quaternions), _f64(reference)
    q = q / q.norm(dim=-1, keepdim=True)
    r = r / r.norm(dim=-1, keepdim=True)
    num_poses, num_joints = q.shape[:2]
    best = torch.empty(num_poses, num_joints, dtype=torch.long)
    for j in range(num_joints):
        rj = r[:, j].float().t().contiguous()  # (4, T)
        qj = q[:, j].float()
        for start, stop in _chunks(num_poses, chunk):
            dots = qj[start:stop] @ rj  # (s, T)
            high, high_at = dots.max(dim=1)
            low, low_at = dots.min(dim=1)
            best[start:stop, j] = torch.where(high >= -low, high_at, low_at)
    nearest = r[best, torch.arange(num_joints)[None, :]]  # (S, J, 4)
    nearest = nearest * torch.where((q * nearest).sum(-1, keepdim=True) < 0, -1.0, 1.0)
    return 4.0 * torch.atan2((q - nearest).norm(dim=-1), (q + nearest).norm(dim=-1))


def nearest_pose_distances(positions: torch.Tensor, reference: torch.Tensor, chunk: int = 512) -> torch.Tensor:
    """``(S,)`` metres: the root-mean-square joint distance from each pose of
    ``positions`` ``(S, J, 3)`` to the nearest pose of ``reference`` ``(T, J, 3)``,
    ``min_t sqrt(mean_j |p_j - r_tj|²)``.

    The nearest (in that same distance) is found with float32 matrix products
    (``|a-b|² = |a|² + |b|² - 2 a·b``), ``chunk`` poses at a time; the distance to it is
    recomputed in float64. Give root-relative, heading-free positions
    (:func:`remove_heading`) for a pose distance.
    """
    a = _f64(positions).reshape(positions.shape[0], -1)
    b = _f64(reference).reshape(reference.shape[0], -1)
    joints = positions.shape[1]
    a32, b32 = a.float(), b.float()
    b_sq = (b32 * b32).sum(dim=1)
    best = torch.empty(a.shape[0], dtype=torch.long)
    for start, stop in _chunks(a.shape[0], chunk):
        part = a32[start:stop]
        # |a|² is the same for every candidate of a row: only |b|² - 2 a·b decides.
        best[start:stop] = (b_sq[None, :] - 2.0 * part @ b32.t()).argmin(dim=1)
    return ((a - b[best]) ** 2).sum(dim=1).div(joints).sqrt()


class NaturalnessReference:
    """The poses naturalness is measured against (normally the training split).

    Built from local rotations ``(T, J, 4)`` xyzw, root positions ``(T, 3)`` and world
    joint positions ``(T, J, 3)`` (a :class:`protores_training.dataset.PoseSplit`'s
    arrays) and the rest facing ``forward`` (:func:`protores_training.scenario_maker.
    rest_forward`); every pose's heading is removed once here.
    """

    def __init__(self, local_quaternions, root_positions, global_positions, forward: Sequence[float],
                 name: str = "reference"):
        self.forward = [float(v) for v in forward]
        self.name = name
        local = quaternion_to_matrix(_f64(local_quaternions))
        local, relative = remove_heading(local, global_positions, root_positions, self.forward)
        self.quaternions = matrix_to_quaternion(local)
        self.positions = relative
        self.num_poses = int(self.positions.shape[0])

    @classmethod
    def from_split(cls, split, forward: Sequence[float], name: str = "train") -> "NaturalnessReference":
        return cls(split.local_rotations, split.root_positions, split.global_positions, forward, name=name)

    def score(self, local_rotations: torch.Tensor, global_positions: torch.Tensor,
              root_positions: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """``(angles (S, J) radians, distances (S,) metres)`` for solved poses given as
        local rotation matrices ``(S, J, 3, 3)``, world positions ``(S, J, 3)`` and root
        positions ``(S, 3)``: :func:`nearest_rotation_angles` and
        :func:`nearest_pose_distances` against this reference, headings removed."""
        local, relative = remove_heading(local_rotations, global_positions, root_positions, self.forward)
        angles = nearest_rotation_angles(matrix_to_quaternion(local), self.quaternions)
        return angles, nearest_pose_distances(relative, self.positions)


# ---------------------------------------------------------------- summaries
def percentiles(values, prefix: str, scale: float = 1.0, which: Sequence[str] = ("p50", "p95", "max")) -> Dict[str, Optional[float]]:
    """``{prefix_p50: ..., prefix_p95: ..., prefix_max: ...}`` of ``values`` × ``scale``
    (numpy's linear-interpolation percentiles; ``mean``, ``min`` also understood);
    ``None`` for each when there are no values."""
    v = np.asarray(values, dtype=np.float64).reshape(-1) * scale
    out: Dict[str, Optional[float]] = {}
    for key in which:
        if v.size == 0:
            out[f"{prefix}_{key}"] = None
        elif key == "max":
            out[f"{prefix}_{key}"] = float(v.max())
        elif key == "min":
            out[f"{prefix}_{key}"] = float(v.min())
        elif key == "mean":
            out[f"{prefix}_{key}"] = float(v.mean())
        else:
            out[f"{prefix}_{key}"] = float(np.percentile(v, float(key[1:])))
    return out
