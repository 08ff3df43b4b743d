"""Effectors in, pose out: the network, then (optionally) exact-effector refinement.

:class:`Solver` wraps a loaded checkpoint for the service and the CLI. It checks a
request against the model's skeleton (unless :mod:`protores.service.validation` already
did), makes the blend weights relative, runs the network under ``torch.inference_mode``
— traced by :class:`protores.fast_forward.FastForward` where it can be, eagerly
otherwise — and, when asked, refines the pose with :func:`protores.refine.refine_pose`
(imported only then, since it needs autograd).

Outputs follow the project conventions: right-handed, Y up, metres, quaternions
``(x, y, z, w)`` with ``w >= 0``; local rotations are in the parent's frame (the root's
is its world rotation).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Dict, Optional, Union

import torch

from .checkpoint import DEFAULT_CHECKPOINT, checkpoint_paths, load_checkpoint
from .cpu_threads import set_cpu_threads
from .effectors import TOLERANCE_MAX, EffectorBatch
from .errors import ProtoresError
from .fast_forward import FastForward, PoseTensors, jit_disabled_by_env
from .files import file_sha256
from .posing import DEFAULT_POSING, CurrentPose, PosingOptions, foot_joints, grounding_effectors, leg_joints
from .kinematics import forward_kinematics
from .rotations import matrix_to_quaternion, quaternion_to_matrix
from .skeleton import Skeleton, SkeletonError

__all__ = ["Solver", "SolveResult", "MAX_EFFECTORS"]

# The documented per-request limit (the network works for any N; this bounds cost).
MAX_EFFECTORS = 64


@dataclass
class SolveResult:
    """A solved batch (float32 CPU tensors unless the solver runs elsewhere).

    Attributes:
        root_positions: ``(B, 3)`` metres.
        local_rotations: ``(B, J, 4)`` quaternions ``(x, y, z, w)``.
        global_positions: ``(B, J, 3)`` metres.
        global_rotations: ``(B, J, 4)`` quaternions ``(x, y, z, w)``.
        solve_seconds: wall time of the whole :meth:`Solver.solve` call: checks,
            network, refinement and quaternion conversions.
        refine_iterations: ``(B,)`` int64, the refinement iterations each pose ran (0
            without refinement; at most the count asked for, fewer once its effectors
            were met).
        demoted: ``(B, N)`` bool, the request's strict effectors that could not be met
            together with its others and were reached for as far as possible instead
            (always False without refinement).
    """

    root_positions: torch.Tensor
    local_rotations: torch.Tensor
    global_positions: torch.Tensor
    global_rotations: torch.Tensor
    solve_seconds: float
    refine_iterations: Optional[torch.Tensor] = None
    demoted: Optional[torch.Tensor] = None


class Solver:
    """A model ready to answer requests. Build with :meth:`Solver.load`.

    Attributes:
        skeleton: the model's :class:`~protores.skeleton.Skeleton`.
        model_id: ``"<checkpoint name>-<first 12 hex of the weights' sha256>"``.
        max_effectors: the most effectors one request may carry (64).
        metadata: the checkpoint's JSON metadata.
        forward: the :class:`~protores.fast_forward.FastForward` that runs the network
            (``jit=False``, or ``PROTORES_NO_JIT=1`` in the environment, keeps it eager).
    """

    max_effectors = MAX_EFFECTORS

    def __init__(self, model: torch.nn.Module, metadata: Dict, model_id: str,
                 device: Union[str, torch.device] = "cpu", jit: Optional[bool] = None):
        self.model = model.eval()
        self.forward = FastForward(self.model, enabled=not jit_disabled_by_env() if jit is None else jit)
        self.metadata = metadata
        self.model_id = model_id
        self.device = torch.device(device)
        self.skeleton: Skeleton = model.skeleton
        self._offsets = torch.as_tensor(self.skeleton.offsets, dtype=torch.float32, device=self.device)
        self._parents = list(self.skeleton.parents)
        try:
            self._contacts, self._legs = foot_joints(self.skeleton), leg_joints(self.skeleton)
        except SkeletonError:  # no joints named feet: nothing to keep on the floor
            self._contacts, self._legs = [], []

    @classmethod
    def load(cls, path=None, device: Union[str, torch.device] = "cpu", threads: Optional[int] = None,
             jit: Optional[bool] = None) -> "Solver":
        """Load checkpoint ``path`` (``None``: the shipped model) onto ``device``.

        ``threads`` sets torch's intra-op thread count (and the system OpenBLAS's) (``None`` leaves it alone);
        ``jit`` turns the traced forward on or off (``None``: on unless ``PROTORES_NO_JIT``).
        """
        if threads is not None:
            if int(threads) < 1:
                raise ProtoresError(f"threads must be >= 1, got {threads}")
            set_cpu_threads(int(threads))
        path = DEFAULT_CHECKPOINT if path is None else Path(path)
        model, metadata = load_checkpoint(path, device=device)
        weights_path, _ = checkpoint_paths(path)
        model_id = f"{weights_path.stem}-{file_sha256(weights_path)[:12]}"
        return cls(model, metadata, model_id, device=device, jit=jit)

    # ------------------------------------------------------------ checking
    def check(self, batch: EffectorBatch) -> None:
        """Raise :class:`ProtoresError` naming the field if ``batch`` is not solvable."""
        b, n = batch.joint_ids.shape[:2] if batch.joint_ids.dim() == 2 else (None, None)
        if b is None:
            raise ProtoresError(f"joint_ids must have shape (B, N), got {tuple(batch.joint_ids.shape)}")
        shapes = {"types": (b, n), "data": (b, n, 6), "tolerances": (b, n), "weights": (b, n)}
        for name, shape in shapes.items():
            actual = tuple(getattr(batch, name).shape)
            if actual != shape:
                raise ProtoresError(f"{name} must have shape {shape}, got {actual}")
        if n > self.max_effectors:
            raise ProtoresError(f"{n} effectors in one request; the limit is {self.max_effectors}")
        j = self.skeleton.num_joints
        bad = (batch.joint_ids < 0) | (batch.joint_ids >= j)
        if bool(bad.any()):
            i, k = (int(v) for v in bad.nonzero()[0])
            raise ProtoresError(f"request {i} effector {k}: joint id {int(batch.joint_ids[i, k])} "
                                f"is out of range (the skeleton has {j} joints, 0..{j - 1})")
        bad = (batch.types < 0) | (batch.types > 2)
        if bool(bad.any()):
            i, k = (int(v) for v in bad.nonzero()[0])
            raise ProtoresError(f"request {i} effector {k}: unknown effector type {int(batch.types[i, k])}")
        for name in ("data", "tolerances", "weights"):
            values = getattr(batch, name)
            if not bool(torch.isfinite(values).all()):
                raise ProtoresError(f"{name} contains NaN or infinite values")
        for name in ("tolerances", "weights"):
            if bool((getattr(batch, name) < 0).any()):
                raise ProtoresError(f"{name} must be >= 0")

    # ------------------------------------------------------------ solving
    def _pose_of(self, current: CurrentPose, batch_size: int) -> PoseTensors:
        """A client's current pose as the network's output would be (FK included)."""
        local_q = torch.as_tensor(current.local_rotations, dtype=torch.float32, device=self.device)
        root = torch.as_tensor(current.root_positions, dtype=torch.float32, device=self.device)
        j = self.skeleton.num_joints
        if tuple(local_q.shape) != (batch_size, j, 4) or tuple(root.shape) != (batch_size, 3):
            raise ProtoresError(f"current_pose must hold ({batch_size}, {j}, 4) local rotations and ({batch_size}, 3) "
                                f"root positions, got {tuple(local_q.shape)} and {tuple(root.shape)}")
        if not (bool(torch.isfinite(local_q).all()) and bool(torch.isfinite(root).all())):
            raise ProtoresError("current_pose contains NaN or infinite values")
        norms = local_q.norm(dim=-1, keepdim=True)
        if bool((norms < 1e-6).any()):
            raise ProtoresError("current_pose has a zero quaternion")
        local_q = local_q / norms
        local = quaternion_to_matrix(local_q)
        global_rot, global_pos = forward_kinematics(local, root, self._offsets, self._parents)
        return PoseTensors(root, local, global_pos, global_rot, local_q, matrix_to_quaternion(global_rot))

    def _answer_again(self, pose: PoseTensors, batch: EffectorBatch, rows: torch.Tensor) -> PoseTensors:
        """``pose`` with the requests at ``rows`` answered again by the network from
        ``batch`` (the whole batch when every request is asked again)."""
        if rows.numel() == 0:
            return pose
        with torch.inference_mode():
            if rows.numel() == batch.batch_size:
                return self.forward(batch)
            again = self.forward(batch.rows(rows))
            return type(pose)(*(whole.index_copy(0, rows, part) for whole, part in zip(pose, again)))

    def _reaching(self, batch: EffectorBatch, pose: PoseTensors, far: torch.Tensor) -> PoseTensors:
        """The network's answer again where a strict target is out of reach for certain,
        with that target loosened to the largest training tolerance: the first answer
        compromised between it and the others (feet leaving their pins), this one keeps
        the others and leans towards it — a far better start for refinement."""
        if not bool(far.any()):
            return pose
        loosened = replace(batch, tolerances=torch.where(far, torch.full_like(batch.tolerances, TOLERANCE_MAX),
                                                         batch.tolerances))
        return self._answer_again(pose, loosened, far.any(dim=1).nonzero().flatten())

    def _grounded(self, batch: EffectorBatch, pose: PoseTensors, posing: PosingOptions, answer_again: bool = True):
        """Soft foot effectors on the floor for the requests that leave the legs free
        (:func:`protores.posing.grounding_effectors`), and — with ``answer_again`` — the
        network's answer again where they moved a foot; returns ``(pose, batch)``, the
        batch with the implicit rows for refinement."""
        found = grounding_effectors(batch, pose.global_positions, self._contacts, self._legs, posing, self._parents)
        if found is None:
            return pose, batch
        moved, extended = found
        if not answer_again:
            return pose, extended
        for round_number in range(posing.ground_rounds):
            pose = self._answer_again(pose, extended, moved.nonzero().flatten())
            if round_number + 1 == posing.ground_rounds:
                break
            # The network lands the feet near, not on, its foot targets: the rows still
            # off ask again, with targets from this answer (the others keep theirs).
            off, regrounded = grounding_effectors(batch, pose.global_positions, self._contacts, self._legs,
                                                  posing, self._parents)
            still = moved & off
            if not bool(still.any()):
                break
            extended = replace(extended, data=torch.where(still[:, None, None], regrounded.data, extended.data))
            moved = still
        return pose, extended

    def solve(self, batch: EffectorBatch, refine_iterations: int = 0, posing: Optional[PosingOptions] = None,
              current_pose: Optional[CurrentPose] = None) -> SolveResult:
        """Solve ``B`` requests; ``refine_iterations > 0`` refines towards the effectors
        with at most that many iterations per pose (``<= 0``: the network's answer).

        ``posing`` (:class:`~protores.posing.PosingOptions`, ``None``: the defaults) says
        how what the request leaves open is completed. ``current_pose``
        (:class:`~protores.posing.CurrentPose`, one per request) is the pose the client
        shows before this request: with refinement on, the answer is refined from it
        instead of from the network's answer, so a drag moves the pose as little as its
        effectors need (coherent from step to step); without refinement it is ignored.

        A batch marked ``validated`` (by the service's request validation) is not checked
        again and already has relative weights.
        """
        start = time.perf_counter()
        posing = DEFAULT_POSING if posing is None else posing
        if not batch.validated:
            self.check(batch)
            batch = batch.with_relative_weights()
        batch = batch.to(self.device, torch.float32)
        requested = batch.num_effectors
        refine = bool(refine_iterations and refine_iterations > 0)
        with torch.inference_mode():
            if current_pose is not None and refine:
                # A drag: refine from the pose on screen, so it changes as little as the
                # effectors need (the network's answer to each step alone may jump).
                pose = self._pose_of(current_pose, batch.batch_size)
                if posing.ground_free_feet:
                    pose, batch = self._grounded(batch, pose, posing, answer_again=False)
            else:
                pose = self.forward(batch)
                if posing.ground_free_feet:
                    pose, batch = self._grounded(batch, pose, posing)
        demoted = torch.zeros(batch.batch_size, requested, dtype=torch.bool)
        if not refine:
            root, local_q, global_pos, global_q = (pose.root_positions, pose.local_quaternions,
                                                   pose.global_positions, pose.global_quaternions)
            iterations = torch.zeros(root.shape[0], dtype=torch.int64)
        else:
            from .refine import refine_pose, strict_out_of_reach  # imported only when used

            far = None
            if posing.refine.demotion_rounds > 0:
                far = strict_out_of_reach(batch, self._offsets, self._parents)
                if current_pose is None:
                    pose = self._reaching(batch, pose, far)

            # Refinement hands back the FK of its answer too (it computed it): no second FK.
            refined = refine_pose(pose.local_matrices, pose.root_positions, batch, self._offsets, self._parents,
                                  int(refine_iterations), settings=posing.refine, out_of_reach=far)
            local, root = refined.local_rotations, refined.root_positions
            global_rot, global_pos = refined.global_rotations, refined.global_positions
            iterations = refined.iterations
            demoted = refined.demoted[:, :requested]
            with torch.inference_mode():
                local_q, global_q = matrix_to_quaternion(local), matrix_to_quaternion(global_rot)
        result = SolveResult(root_positions=root.float(), local_rotations=local_q.float(),
                             global_positions=global_pos.float(), global_rotations=global_q.float(),
                             solve_seconds=0.0, refine_iterations=iterations, demoted=demoted)
        result.solve_seconds = time.perf_counter() - start
        return result
