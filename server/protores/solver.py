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
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Union

import torch

from .checkpoint import DEFAULT_CHECKPOINT, checkpoint_paths, load_checkpoint
from .effectors import EffectorBatch
from .errors import ProtoresError
from .fast_forward import FastForward, jit_disabled_by_env
from .files import file_sha256
from .posing import DEFAULT_POSING, CurrentPose, PosingOptions, contact_joints, grounding_effectors, leg_joints
from .rotations import matrix_to_quaternion
from .skeleton import Skeleton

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
    """

    root_positions: torch.Tensor
    local_rotations: torch.Tensor
    global_positions: torch.Tensor
    global_rotations: torch.Tensor
    solve_seconds: float
    refine_iterations: Optional[torch.Tensor] = None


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
        self._contacts = contact_joints(self.skeleton)
        self._legs = leg_joints(self.skeleton)

    @classmethod
    def load(cls, path=None, device: Union[str, torch.device] = "cpu", threads: Optional[int] = None,
             jit: Optional[bool] = None) -> "Solver":
        """Load checkpoint ``path`` (``None``: the shipped model) onto ``device``.

        ``threads`` sets torch's intra-op thread count (``None`` leaves it alone);
        ``jit`` turns the traced forward on or off (``None``: on unless ``PROTORES_NO_JIT``).
        """
        if threads is not None:
            if int(threads) < 1:
                raise ProtoresError(f"threads must be >= 1, got {threads}")
            torch.set_num_threads(int(threads))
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
    def _grounded(self, batch: EffectorBatch, pose, posing: PosingOptions):
        """The network's answer again, with soft foot effectors on the floor, for the
        requests that leave the legs free (:func:`protores.posing.grounding_effectors`);
        returns ``(pose, batch)``, the batch with the implicit rows for refinement."""
        found = grounding_effectors(batch, pose.global_positions, self._contacts, self._legs, posing)
        if found is None:
            return pose, batch
        moved, extended = found
        rows = moved.nonzero().flatten()
        if rows.numel() == 0:  # the feet were on the floor: the same answer, the rows for refinement
            return pose, extended
        if rows.numel() == batch.batch_size:
            return self.forward(extended), extended
        again = self.forward(EffectorBatch(*(getattr(extended, name)[rows] for name in
                                             ("joint_ids", "types", "data", "tolerances", "weights")),
                                           validated=extended.validated))
        merged = type(pose)(*(whole.index_copy(0, rows, part) for whole, part in zip(pose, again)))
        return merged, extended

    def solve(self, batch: EffectorBatch, refine_iterations: int = 0, posing: Optional[PosingOptions] = None,
              current_pose: Optional[CurrentPose] = None) -> SolveResult:
        """Solve ``B`` requests; ``refine_iterations > 0`` refines towards the effectors
        with at most that many iterations per pose (``<= 0``: the network's answer).

        ``posing`` (:class:`~protores.posing.PosingOptions`, ``None``: the defaults) says
        how what the request leaves open is completed; ``current_pose`` is the pose the
        client showed before this request (for coherent drags), or ``None``.

        A batch marked ``validated`` (by the service's request validation) is not checked
        again and already has relative weights.
        """
        start = time.perf_counter()
        posing = DEFAULT_POSING if posing is None else posing
        if not batch.validated:
            self.check(batch)
            batch = batch.with_relative_weights()
        batch = batch.to(self.device, torch.float32)
        with torch.inference_mode():
            pose = self.forward(batch)
            if posing.ground_free_feet:
                pose, batch = self._grounded(batch, pose, posing)
        refine = bool(refine_iterations and refine_iterations > 0)
        if not refine:
            root, local_q, global_pos, global_q = (pose.root_positions, pose.local_quaternions,
                                                   pose.global_positions, pose.global_quaternions)
            iterations = torch.zeros(root.shape[0], dtype=torch.int64)
        else:
            from .refine import refine_pose  # imported only when used

            # Refinement hands back the FK of its answer too (it computed it): no second FK.
            refined = refine_pose(pose.local_matrices, pose.root_positions, batch, self._offsets, self._parents,
                                  int(refine_iterations), settings=posing.refine)
            local, root = refined.local_rotations, refined.root_positions
            global_rot, global_pos = refined.global_rotations, refined.global_positions
            iterations = refined.iterations
            with torch.inference_mode():
                local_q, global_q = matrix_to_quaternion(local), matrix_to_quaternion(global_rot)
        result = SolveResult(root_positions=root.float(), local_rotations=local_q.float(),
                             global_positions=global_pos.float(), global_rotations=global_q.float(),
                             solve_seconds=0.0, refine_iterations=iterations)
        result.solve_seconds = time.perf_counter() - start
        return result
