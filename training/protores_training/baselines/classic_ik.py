"""A classic, non-learned IK solver: multi-effector CCD on the whole skeleton tree,
finished with damped least squares.

It plays FinalIK's role in the paper's comparison: positional effectors only (the
5-point and 6-point eval-set files), starting from the dataset's mean pose.

Algorithm (batched over requests, float64):

1. **Start pose.** The mean pose of the training data: per joint, the mean of the local
   rotation matrices projected back onto SO(3) (by SVD), and the mean root position.
2. **Placement.** The start pose is moved rigidly — a turn about the vertical axis and a
   translation — to best fit its effector joints to the targets (weighted least squares).
3. **CCD sweeps.** Joints are visited from the leaves towards the root (all joints of
   one depth at once: their subtrees are disjoint). At joint ``j``,
   the rotation about ``j`` that best brings the effector joints in ``j``'s subtree onto
   their targets (the Kabsch/Wahba solution of their weighted cross-covariance) is
   applied to the whole subtree. At the root the best translation is applied first.
   A tiny identity term in the covariance picks the smallest rotation when one effector
   leaves the twist free. Sweeps repeat until every target is within ``tolerance``
   or ``iterations`` is reached.
4. **Polish.** CCD crawls once the chains pull against each other (a spine between
   pinned hips and neck), so a few damped least-squares (Levenberg–Marquardt) steps on
   all joint rotations and the root translation finish the job.
5. **Output.** Local rotations are read back from the world rotations, re-projected onto
   SO(3), and FK recomputes the positions — so bone lengths are those of the skeleton,
   exactly.

Conventions: right-handed, Y up, metres; matrices act on column vectors.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Tuple

import numpy as np
import torch

from protores.effectors import POSITION, EffectorBatch
from protores.kinematics import forward_kinematics
from protores.rotations import axis_angle_to_matrix, quaternion_to_matrix
from protores.skeleton import Skeleton

__all__ = ["project_to_rotation", "mean_pose", "ClassicIK", "ClassicIKResult"]


def project_to_rotation(matrix: torch.Tensor) -> torch.Tensor:
    """Nearest rotation (Frobenius norm) to each ``(..., 3, 3)`` matrix, by SVD."""
    u, _, vh = torch.linalg.svd(matrix)
    det = torch.det(u @ vh)
    fix = torch.ones(matrix.shape[:-1], dtype=matrix.dtype, device=matrix.device)
    fix[..., 2] = det
    return u @ torch.diag_embed(fix) @ vh


def mean_pose(local_rotations_xyzw: np.ndarray, root_positions: np.ndarray) -> Tuple[torch.Tensor, torch.Tensor]:
    """Mean pose of a dataset: ``(local rotations (J, 3, 3), root position (3,))`` float64.

    The chordal mean: average the rotation matrices per joint, project onto SO(3).
    """
    matrices = quaternion_to_matrix(torch.as_tensor(np.asarray(local_rotations_xyzw), dtype=torch.float64))
    return project_to_rotation(matrices.mean(dim=0)), torch.as_tensor(np.asarray(root_positions), dtype=torch.float64).mean(dim=0)


def _kabsch_rotation(covariance: torch.Tensor) -> torch.Tensor:
    """Rotation ``R`` maximising ``trace(R H)`` for ``H = sum w c tᵀ`` (maps ``c`` onto ``t``)."""
    u, _, vh = torch.linalg.svd(covariance)
    v, ut = vh.transpose(-1, -2), u.transpose(-1, -2)
    det = torch.det(v @ ut)
    fix = torch.ones(covariance.shape[:-1], dtype=covariance.dtype, device=covariance.device)
    fix[..., 2] = det
    return v @ torch.diag_embed(fix) @ ut


def _yaw(angle: torch.Tensor) -> torch.Tensor:
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(angle), torch.zeros_like(angle)
    return torch.stack((c, zero, s, zero, one, zero, -s, zero, c), dim=-1).reshape(angle.shape + (3, 3))


@dataclass
class ClassicIKResult:
    """Solved poses, float64: ``local_rotations (B, J, 3, 3)``, ``root_positions (B, 3)``,
    ``global_rotations (B, J, 3, 3)``, ``global_positions (B, J, 3)``; the CCD sweeps and
    polishing steps run."""

    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    global_rotations: torch.Tensor
    global_positions: torch.Tensor
    iterations: int
    polish_iterations: int = 0


class ClassicIK:
    """Multi-effector CCD from a fixed start pose (see the module docstring).

    Args:
        skeleton: the rig.
        start_local_rotations: ``(J, 3, 3)`` start pose (normally :func:`mean_pose`).
        start_root_position: ``(3,)`` metres.
        iterations: maximum number of CCD sweeps (each visits every joint once).
        tolerance: stop once every positional target is this close (metres).
        polish_iterations: maximum number of damped least-squares steps after CCD.
        damping: the Levenberg–Marquardt damping (m² per rad²).
    """

    def __init__(self, skeleton: Skeleton, start_local_rotations: torch.Tensor, start_root_position: torch.Tensor,
                 iterations: int = 30, tolerance: float = 1e-4, polish_iterations: int = 30,
                 damping: float = 1e-4):
        self.skeleton = skeleton
        self.parents = list(skeleton.parents)
        self.offsets = torch.as_tensor(skeleton.offsets, dtype=torch.float64)
        self.start_local = torch.as_tensor(start_local_rotations, dtype=torch.float64)
        self.start_root = torch.as_tensor(start_root_position, dtype=torch.float64)
        self.iterations = int(iterations)
        self.tolerance = float(tolerance)
        self.polish_iterations = int(polish_iterations)
        self.damping = float(damping)
        j = skeleton.num_joints
        # subtree[a, b]: joint b is a or below a.
        subtree = torch.eye(j, dtype=torch.bool)
        for child in range(j - 1, 0, -1):
            subtree[self.parents[child]] |= subtree[child]
        self.subtree = subtree
        depth = [0] * j
        for child in range(1, j):
            depth[child] = depth[self.parents[child]] + 1
        self.levels: List[torch.Tensor] = [
            torch.tensor([a for a in range(j) if depth[a] == d]) for d in range(max(depth) + 1)
        ]
        # level_owner[d][m]: position within level d of the level joint above m (K if none).
        self.level_owner: List[torch.Tensor] = []
        for joints in self.levels:
            owner = torch.full((j,), len(joints), dtype=torch.long)
            for k, a in enumerate(joints.tolist()):
                owner[subtree[a]] = k
            self.level_owner.append(owner)

    @classmethod
    def from_split(cls, split, **kwargs) -> "ClassicIK":
        """Start from the mean pose of a :class:`~protores_training.dataset.PoseSplit`."""
        local, root = mean_pose(split.local_rotations, split.root_positions)
        return cls(split.skeleton, local, root, **kwargs)

    # ---------------------------------------------------------------- steps
    def _place(self, targets, joint_ids, weights):
        """Start pose per request, turned about Y and translated onto the targets."""
        b = targets.shape[0]
        start_rot, start_pos = forward_kinematics(self.start_local, self.start_root, self.offsets, self.parents)
        source = start_pos[joint_ids]  # (B, N, 3)
        norm = weights.sum(dim=1, keepdim=True).clamp_min(1e-12)
        cs = (source * weights.unsqueeze(-1)).sum(1) / norm
        cd = (targets * weights.unsqueeze(-1)).sum(1) / norm
        s, d = source - cs.unsqueeze(1), targets - cd.unsqueeze(1)
        # Best yaw: maximise sum w (R_y s)·d in the horizontal plane.
        sin_part = (weights * (s[..., 2] * d[..., 0] - s[..., 0] * d[..., 2])).sum(1)
        cos_part = (weights * (s[..., 0] * d[..., 0] + s[..., 2] * d[..., 2])).sum(1)
        yaw = _yaw(torch.atan2(sin_part, cos_part))  # (B, 3, 3)
        global_rot = yaw.unsqueeze(1) @ start_rot.expand(b, -1, -1, -1)
        positions = (yaw.unsqueeze(1) @ (start_pos - 0).expand(b, -1, -1).unsqueeze(-1)).squeeze(-1)
        shift = cd - (yaw @ cs.unsqueeze(-1)).squeeze(-1)
        return global_rot, positions + shift.unsqueeze(1)

    def _rotate_level(self, level, level_weights, global_rot, positions, targets, joint_ids):
        """One CCD step for every joint of a depth level at once.

        Joints of equal depth have disjoint subtrees, so rotating them together is the
        same as rotating them one after another. ``level_weights`` ``(B, K, N)``: the
        effector weights restricted to each level joint's subtree.
        """
        joints = self.levels[level]
        batch = torch.arange(positions.shape[0]).unsqueeze(-1)
        if level == 0:
            # The root is free: the best rigid motion of the whole body, about the
            # effectors' weighted centroid (translation and rotation together).
            w = level_weights[:, 0]
            norm = w.sum(dim=1, keepdim=True).clamp_min(1e-12)
            centroid = (positions[batch, joint_ids] * w.unsqueeze(-1)).sum(1) / norm
            goal = (targets * w.unsqueeze(-1)).sum(1) / norm
            positions = positions + (goal - centroid).unsqueeze(1)
            pivot = goal.unsqueeze(1)  # (B, 1, 3)
        else:
            pivot = positions[:, joints]  # (B, K, 3)
        current = positions[batch, joint_ids].unsqueeze(1) - pivot.unsqueeze(2)  # (B, K, N, 3)
        wanted = targets.unsqueeze(1) - pivot.unsqueeze(2)
        covariance = torch.einsum("bkn,bkni,bknj->bkij", level_weights, current, wanted)
        scale = (level_weights * current.norm(dim=-1) * wanted.norm(dim=-1)).sum(-1)
        # The identity term breaks the twist ambiguity of a single effector (and is the
        # whole covariance, giving R = I, when nothing in the subtree is constrained).
        covariance = covariance + (1e-6 * scale + 1e-12)[..., None, None] * torch.eye(3, dtype=covariance.dtype)
        rotation = _kabsch_rotation(covariance)  # (B, K, 3, 3)
        # Joints outside every subtree of the level take slot K: identity about 0.
        b = positions.shape[0]
        rotation = torch.cat((rotation, torch.eye(3, dtype=rotation.dtype).expand(b, 1, 3, 3)), dim=1)
        pivot = torch.cat((pivot, pivot.new_zeros(b, 1, 3)), dim=1)
        owner = self.level_owner[level]
        rotation, pivot = rotation[:, owner], pivot[:, owner]  # (B, J, 3, 3), (B, J, 3)
        positions = (rotation @ (positions - pivot).unsqueeze(-1)).squeeze(-1) + pivot
        return rotation @ global_rot, positions

    def _polish(self, global_rot, positions, targets, joint_ids, weights):
        """One damped least-squares (Levenberg–Marquardt) step on all joints at once.

        Unknowns: a world-frame rotation increment ``ω_j`` about every joint (turning its
        subtree) and the root translation. ``∂p_k/∂ω_j = −[p_k − p_j]×`` when ``k`` is in
        ``j``'s subtree. The damping keeps unconstrained joints still. Increments are
        applied deepest level first, so each turns about its joint's current position.
        """
        b, n = joint_ids.shape
        j = self.skeleton.num_joints
        batch = torch.arange(b).unsqueeze(-1)
        effector_pos = positions[batch, joint_ids]  # (B, N, 3)
        lever = effector_pos.unsqueeze(2) - positions.unsqueeze(1)  # (B, N, J, 3)
        inside = self.subtree[:, joint_ids].permute(1, 2, 0).to(positions.dtype)  # (B, N, J)
        zero = torch.zeros_like(lever[..., 0])
        x, y, z = lever.unbind(-1)
        # −[d]× as a matrix acting on ω: ω × d = −d × ω.
        neg_skew = torch.stack((zero, z, -y, -z, zero, x, y, -x, zero), dim=-1).reshape(lever.shape + (3,))
        jac_rot = (neg_skew * inside[..., None, None]).permute(0, 1, 3, 2, 4).reshape(b, 3 * n, 3 * j)
        jac_trans = torch.eye(3, dtype=positions.dtype).repeat(n, 1).expand(b, -1, -1)
        jac = torch.cat((jac_rot, jac_trans), dim=-1)  # (B, 3N, 3J + 3)
        sqrt_w = weights.sqrt().repeat_interleave(3, dim=1)  # (B, 3N)
        jac = jac * sqrt_w.unsqueeze(-1)
        residual = ((targets - effector_pos).reshape(b, 3 * n)) * sqrt_w
        normal = jac.transpose(1, 2) @ jac
        normal = normal + self.damping * torch.eye(normal.shape[-1], dtype=normal.dtype)
        step = torch.linalg.solve(normal, (jac.transpose(1, 2) @ residual.unsqueeze(-1))).squeeze(-1)
        omega = step[:, : 3 * j].reshape(b, j, 3)
        for level in range(len(self.levels) - 1, -1, -1):
            joints = self.levels[level]
            rotation = axis_angle_to_matrix(omega[:, joints])  # (B, K, 3, 3)
            pivot = positions[:, joints]
            rotation = torch.cat((rotation, torch.eye(3, dtype=rotation.dtype).expand(b, 1, 3, 3)), dim=1)
            pivot = torch.cat((pivot, pivot.new_zeros(b, 1, 3)), dim=1)
            owner = self.level_owner[level]
            rotation, pivot = rotation[:, owner], pivot[:, owner]
            positions = (rotation @ (positions - pivot).unsqueeze(-1)).squeeze(-1) + pivot
            global_rot = rotation @ global_rot
        positions = positions + step[:, 3 * j:].unsqueeze(1)
        return global_rot, positions

    def _max_error(self, positions, targets, joint_ids, weights) -> float:
        batch = torch.arange(positions.shape[0]).unsqueeze(-1)
        error = (positions[batch, joint_ids] - targets).norm(dim=-1) * (weights > 0)
        return float(error.max()) if error.numel() else 0.0

    # ---------------------------------------------------------------- solve
    def solve(self, effectors: EffectorBatch) -> ClassicIKResult:
        """Solve the positional effectors of ``effectors`` (other types are ignored)."""
        joint_ids = effectors.joint_ids.cpu()
        weights = (effectors.weights.cpu().double() * effectors.mask(POSITION).cpu().double())
        targets = effectors.positions.cpu().double()
        global_rot, positions = self._place(targets, joint_ids, weights)
        # Per level, each effector's weight within each level joint's subtree (fixed).
        level_weights = [
            weights.unsqueeze(1) * self.subtree[joints][:, joint_ids].permute(1, 0, 2).to(weights.dtype)
            for joints in self.levels
        ]
        active = [d for d, w in enumerate(level_weights) if bool((w > 0).any())]
        done = 0
        for done in range(1, self.iterations + 1):
            for level in reversed(active):  # leaves first, root last
                global_rot, positions = self._rotate_level(level, level_weights[level], global_rot, positions,
                                                           targets, joint_ids)
            if self._max_error(positions, targets, joint_ids, weights) < self.tolerance:
                break
        polished = 0
        if self._max_error(positions, targets, joint_ids, weights) >= self.tolerance:
            for polished in range(1, self.polish_iterations + 1):
                global_rot, positions = self._polish(global_rot, positions, targets, joint_ids, weights)
                if self._max_error(positions, targets, joint_ids, weights) < self.tolerance:
                    break
        # Back to local rotations, then FK: positions come from the exact bone offsets.
        parent_rot = global_rot[:, [max(p, 0) for p in self.parents]]
        local = parent_rot.transpose(-1, -2) @ global_rot
        local[:, 0] = global_rot[:, 0]
        local = project_to_rotation(local)
        root = positions[:, 0]
        final_rot, final_pos = forward_kinematics(local, root, self.offsets, self.parents)
        return ClassicIKResult(local, root, final_rot, final_pos, done, polished)
