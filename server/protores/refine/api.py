"""The public entry point, :func:`refine_pose`, and its :class:`RefineResult`."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import torch

from ..effectors import EffectorBatch
from .objective import _numpy
from .reach import out_of_reach as _out_of_reach
from .second_try import _refine_rescued, _world_of
from .stages import _ChunkResult
from .settings import _DEFAULT_SETTINGS, RECOMMENDED_REFINE_ITERATIONS, RefineSettings

__all__ = ["refine_pose", "RefineResult", "strict_out_of_reach"]


@dataclass(frozen=True)
class RefineResult:
    """What :func:`refine_pose` returns.

    Attributes:
        local_rotations: ``(B, J, 3, 3)`` the refined local rotations (root: world).
        root_positions: ``(B, 3)`` metres.
        global_rotations: ``(B, J, 3, 3)`` and
        global_positions: ``(B, J, 3)``: the FK of the refined pose (the same as
            :func:`protores.kinematics.forward_kinematics` of it, computed in float64),
            which refinement computed anyway, so a caller need not run FK again.
        initial_cost, final_cost: ``(B,)`` float64 values of the objective (see the
            package docstring) before and after; the cost never increases.
        accepted_steps: ``(B,)`` int64, iterations whose step was kept.
        iterations: ``(B,)`` int64, the iterations each pose ran (kept or not) before it
            stopped — at most the count asked for, fewer once its effectors are met;
            a pose given a second try (``RefineSettings.restart_positions_first``) ran
            up to three times that count in all.
        demoted: ``(B, N)`` bool, strict effectors that could not be met together with
            the others and were refined as best effort (see ``RefineSettings``).

    The pose tensors have the input's dtype and device.
    """

    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    global_rotations: torch.Tensor
    global_positions: torch.Tensor
    initial_cost: torch.Tensor
    final_cost: torch.Tensor
    accepted_steps: torch.Tensor
    iterations: torch.Tensor
    demoted: Optional[torch.Tensor] = None


def _refine_arrays(local_rotations: torch.Tensor, root_positions: torch.Tensor, effectors: EffectorBatch,
                   offsets, parents: Sequence[int], iterations: int, settings: Optional[RefineSettings],
                   certain: Optional[torch.Tensor] = None):
    """Checks, then :func:`_refine_rescued` over chunks: one :class:`._ChunkResult`
    (numpy arrays, ``world`` never None)."""
    settings = settings or _DEFAULT_SETTINGS
    if local_rotations.dim() != 4 or local_rotations.shape[-2:] != (3, 3):
        raise ValueError(f"local_rotations must be (B, J, 3, 3), got {tuple(local_rotations.shape)}")
    b = local_rotations.shape[0]
    if tuple(root_positions.shape) != (b, 3):
        raise ValueError(f"root_positions must be (B, 3), got {tuple(root_positions.shape)}")
    if len(parents) != local_rotations.shape[1]:
        raise ValueError(f"{len(parents)} parents for {local_rotations.shape[1]} joints")
    if effectors.batch_size != b:
        raise ValueError(f"{effectors.batch_size} effector sets for {b} poses")
    iterations = max(0, int(iterations))
    local, root = _numpy(local_rotations), _numpy(root_positions)
    if b <= settings.chunk_size:
        chunks = [(local, root, effectors, certain)]
    else:
        chunks = [(local[start:start + settings.chunk_size], root[start:start + settings.chunk_size],
                   effectors.rows(slice(start, start + settings.chunk_size)),
                   None if certain is None else certain[start:start + settings.chunk_size])
                  for start in range(0, b, settings.chunk_size)]
    parts = []
    for chunk_local, chunk_root, chunk_effectors, chunk_certain in chunks:
        part = _refine_rescued(chunk_local, chunk_root, chunk_effectors, offsets, parents, iterations, settings,
                               None if chunk_certain is None else _numpy(chunk_certain, bool))
        if part.world is None:
            part = part._replace(world=_world_of(part.local_rotations, part.root_positions, offsets, parents))
        parts.append(part)
    if len(parts) == 1:
        return parts[0]
    width = effectors.joint_ids.shape[1]
    return _ChunkResult(*(np.concatenate([getattr(part, name) for part in parts])
                          for name in _ChunkResult._fields[:7]),
                        demoted=np.concatenate([part.demoted.reshape(-1, width) for part in parts]))


def _as_like(array: np.ndarray, like: torch.Tensor) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(array)).to(device=like.device, dtype=like.dtype)


def refine_pose(local_rotations: torch.Tensor, root_positions: torch.Tensor, effectors: EffectorBatch,
                offsets, parents: Sequence[int], iterations: int = RECOMMENDED_REFINE_ITERATIONS,
                settings: Optional[RefineSettings] = None, out_of_reach: Optional[torch.Tensor] = None) -> RefineResult:
    """Move a pose the least amount needed to meet its effectors (see the package docstring).

    Args:
        local_rotations: ``(B, J, 3, 3)`` the network's local rotations (root: world).
        root_positions: ``(B, 3)`` metres.
        effectors: the request's :class:`~protores.effectors.EffectorBatch` (``B`` sets);
            tolerance 0 = strict, larger = pulls less (metres; radians for a rotation;
            metres at the target for a look-at), weight 0 = ignored.
        offsets: ``(J, 3)`` rest offsets in metres (tensor or array).
        parents: ``J`` parent indices, topological, ``parents[0] == -1``.
        iterations: ``refine_iterations``, at most this many Levenberg–Marquardt iterations (fewer once every
            effector is met, see ``RefineSettings.done_error``; 0 returns the input pose).
        settings: :class:`RefineSettings` (``None``: the documented defaults).
        out_of_reach: :func:`strict_out_of_reach` of ``effectors``, if already computed.

    Returns:
        a :class:`RefineResult`; bone lengths are unchanged by construction and the cost
        never increases.
    """
    if local_rotations.shape[0] == 0:
        empty = torch.zeros(0, dtype=torch.float64)
        no_world = local_rotations.new_zeros(local_rotations.shape)
        return RefineResult(local_rotations.clone(), root_positions.clone(), no_world, no_world[..., 0],
                            empty, empty, empty.long(), empty.long(), torch.zeros(0, effectors.num_effectors,
                                                                                 dtype=torch.bool))
    refined = _refine_arrays(local_rotations, root_positions, effectors, offsets, parents, iterations, settings,
                             out_of_reach)
    world = refined.world
    return RefineResult(
        local_rotations=_as_like(refined.local_rotations, local_rotations),
        root_positions=_as_like(refined.root_positions, root_positions),
        global_rotations=_as_like(world[..., :3], local_rotations),
        global_positions=_as_like(world[..., 3], root_positions),
        initial_cost=torch.from_numpy(np.asarray(refined.initial_cost)),
        final_cost=torch.from_numpy(np.asarray(refined.final_cost)),
        accepted_steps=torch.from_numpy(np.asarray(refined.accepted_steps)),
        iterations=torch.from_numpy(np.asarray(refined.iterations, dtype=np.int64)),
        demoted=torch.from_numpy(np.asarray(refined.demoted, dtype=bool)),
    )


def strict_out_of_reach(effectors: EffectorBatch, offsets, parents: Sequence[int]) -> torch.Tensor:
    """``(B, N)`` bool: strict position effectors that cannot be met with the request's
    other strict positions for certain — further from one of them than the bones between
    their joints (plus 1 mm) — chosen as refinement demotes them (the one in the most such
    pairs first). Refinement reaches for these as far as it can instead."""
    weights = _numpy(effectors.weights)
    strict = (_numpy(effectors.tolerances) == 0) & (weights > 0)
    return torch.from_numpy(_out_of_reach(effectors, strict, offsets, parents))
