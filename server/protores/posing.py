"""What a request leaves open, and how the solver completes it (posing behaviour).

An animator's request is usually sparse — a hand, a head, feet pinned — and the network
was trained on 3–16 effectors. :class:`PosingOptions` says how :meth:`protores.solver.
Solver.solve` fills the gaps:

* **grounding**: when no effector constrains the legs or the hips, the feet are kept on
  the floor (``floor_height``, metres on the Y axis) as soft effectors;
* **refinement** (:class:`protores.refine.RefineSettings`): strict effectors treated as
  constraints, never left worse than the network's answer;
* an optional :class:`CurrentPose` (the pose on screen before this request) that keeps
  what the request does not constrain near where it was, for coherent drags.

:data:`CLASSIC_POSING` is the behaviour before these existed (no grounding, the first
refinement), kept for side-by-side evaluation.

Conventions: right-handed, Y up, metres; quaternions ``(x, y, z, w)``.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np
import torch

from .effectors import POSITION, EffectorBatch
from .refine.settings import RefineSettings
from .skeleton import Skeleton, find_joint

__all__ = ["PosingOptions", "CurrentPose", "DEFAULT_POSING", "CLASSIC_POSING", "FREE_FEET_POSING", "foot_joints", "leg_joints",
           "grounding_effectors"]


@dataclass(frozen=True)
class CurrentPose:
    """The pose a client shows before its request (one per request of the batch).

    Attributes:
        local_rotations: ``(B, J, 4)`` quaternions ``(x, y, z, w)``, the root's in world.
        root_positions: ``(B, 3)`` metres.
    """

    local_rotations: torch.Tensor
    root_positions: torch.Tensor


@dataclass(frozen=True)
class PosingOptions:
    """How the solver completes a request (defaults: the documented behaviour).

    Attributes:
        ground_free_feet: when no effector is on a leg (thigh, shin, foot, toe), soft
            position effectors (tolerance ``ground_tolerance``) hold the foot and toe
            joints where the network put them, moved vertically onto the floor; where
            that moved them by more than ``ground_margin`` the network answers again
            with them, and refinement keeps them. Strict effectors win over them: a hand
            held higher than the body can reach lifts the feet.
        floor_height: the floor's Y, metres (the training data's floor is 0).
        foot_clearance: metres; the lowest foot joint's height above the floor when the
            foot is on it (0.03: the CMU training split's first quartile of the lowest
            foot joint's height — the toe joint sits a few centimetres up).
        ground_margin: metres; feet already this close to the floor are left alone.
        ground_tolerance: metres; the tolerance of the implicit foot effectors.
        ground_rounds: how many times, at most, the network answers again with the feet
            on the floor while a foot is still off by more than ``ground_margin`` (each
            round's targets are its answer's feet moved onto the floor; 2: with one
            round the lowest foot of one-hand requests ended 50.6 mm up at p95 without
            refinement, with two 45 mm — ``protores eval``, cmu-editing ``sparse-*``).
        refine: the refinement's settings.
    """

    ground_free_feet: bool = True
    floor_height: float = 0.0
    foot_clearance: float = 0.03
    ground_margin: float = 0.01
    ground_tolerance: float = 0.005
    ground_rounds: int = 2
    refine: RefineSettings = field(default_factory=RefineSettings)


DEFAULT_POSING = PosingOptions()
FREE_FEET_POSING = PosingOptions(ground_free_feet=False)
CLASSIC_POSING = PosingOptions(ground_free_feet=False, refine=RefineSettings.classic())


def foot_joints(skeleton: Skeleton) -> List[int]:
    """Both foot joints and everything below them (CMU: rFoot, rToe, lFoot, lToe), in
    joint order. The feet are the joints named "foot" on the left and on the right
    (:func:`protores.skeleton.find_joint`: CMU ``lFoot``, Bandai ``Foot_L``); names, not the
    rest pose, because a rig's rest pose need not stand (Bandai's bones all point along
    X). Raises :class:`~protores.skeleton.SkeletonError` when a side has no foot."""
    roots = {find_joint(skeleton, r"foot", "left"), find_joint(skeleton, r"foot", "right")}
    out = []
    for joint in range(skeleton.num_joints):
        up = joint
        while up >= 0 and up not in roots:
            up = skeleton.parents[up]
        if up >= 0:
            out.append(joint)
    return out


def leg_joints(skeleton: Skeleton) -> List[int]:
    """The foot joints and their ancestors below the root (thighs, shins, feet, toes)."""
    legs = set()
    for joint in foot_joints(skeleton):
        while joint > 0 and joint not in legs:
            legs.add(joint)
            joint = skeleton.parents[joint]
    return sorted(legs)


def _feet_of(contacts: List[int], legs: List[int], parents) -> List[List[int]]:
    """The foot joints grouped by foot: positions in ``contacts`` of the joints that
    share their topmost leg joint (the thigh)."""
    leg_set = set(legs)
    groups: dict = {}
    for position, joint in enumerate(contacts):
        top = joint
        while parents[top] in leg_set:
            top = parents[top]
        groups.setdefault(top, []).append(position)
    return list(groups.values())


# Up to this many effector rows plain Python answers faster than numpy, whose per-call
# cost is most of the work for a lone request.
_PYTHON_ROWS = 64


@functools.lru_cache(maxsize=16)
def _leg_mask(legs: Tuple[int, ...], num_joints: int) -> np.ndarray:
    """``(num_joints,)`` bool, True on ``legs`` (read-only: it is shared)."""
    mask = np.zeros(num_joints, dtype=bool)
    mask[list(legs)] = True
    mask.flags.writeable = False
    return mask


def _leaves_legs_free(batch: EffectorBatch, legs: List[int], num_joints: int):
    """``(B,)`` bool, a numpy array for a CPU batch (else a tensor): the requests with no
    effector (of positive weight) on a leg joint.

    On the CPU one membership test for all leg joints — in plain Python for a few rows,
    in numpy for more: for a lone request a torch call per joint (or even per step)
    costs more than the rest of a solve's bookkeeping.
    """
    if batch.joint_ids.is_cpu and batch.weights.is_cpu:
        if batch.joint_ids.numel() <= _PYTHON_ROWS:
            leg = frozenset(legs)
            return np.array([not any(j in leg and w > 0 for j, w in zip(ids, weights))
                             for ids, weights in zip(batch.joint_ids.tolist(), batch.weights.tolist())], dtype=bool)
        on_legs = _leg_mask(tuple(legs), num_joints)[batch.joint_ids.numpy()] & (batch.weights.detach().numpy() > 0)
        return ~on_legs.any(axis=1)
    on_legs = torch.isin(batch.joint_ids, torch.tensor(legs, dtype=batch.joint_ids.dtype,
                                                        device=batch.joint_ids.device)) & (batch.weights > 0)
    return ~on_legs.any(dim=1)


def grounding_effectors(batch: EffectorBatch, global_positions: torch.Tensor, contacts: List[int],
                        legs: List[int], options: PosingOptions, parents) -> Optional[Tuple[torch.Tensor, EffectorBatch]]:
    """Soft foot effectors for the requests that leave the legs free while the network put
    the feet off the floor; ``None`` when no request needs them.

    Args:
        batch: ``B`` requests (relative weights).
        global_positions: ``(B, J, 3)`` the network's answer to them.
        contacts, legs: :func:`foot_joints` and :func:`leg_joints` of the skeleton
            (no contacts: nothing to ground, ``None``).
        options: the grounding settings.
        parents: the skeleton's parent indices.

    Returns:
        ``(moved, batch')``: a ``(B,)`` bool mask of the requests whose feet were off the
        floor by more than ``ground_margin`` (the network must answer them again), and the
        batch with ``len(contacts)`` rows appended to every request: for each request that
        leaves the legs free, its contact joints' positions in the network's answer moved
        vertically, foot by foot, so each foot's lowest joint sits ``foot_clearance`` above
        ``floor_height`` (weight 0,
        i.e. padding, for the others). Refinement keeps them even where the network had
        the feet right, so reaching a hand does not lift the body.
    """
    if not contacts:
        return None
    free = _leaves_legs_free(batch, legs, global_positions.shape[1])
    if not free.any():
        return None
    free = torch.as_tensor(free, device=batch.weights.device)
    feet = global_positions[:, contacts]  # (B, C, 3)
    # Each foot (its contact joints: ankle and toe) onto the floor on its own, so a
    # sparse request stands on both feet.
    groups = _feet_of(contacts, legs, parents)
    lift = torch.zeros(feet.shape[:2], dtype=feet.dtype, device=feet.device)  # (B, C)
    for members in groups:
        lowest = feet[:, members, 1].min(dim=1).values
        lift[:, members] = (options.floor_height + options.foot_clearance - lowest)[:, None]
    moved = free & (lift.abs() > options.ground_margin).any(dim=1)
    lift = torch.where(free[:, None], lift, torch.zeros_like(lift))
    b, c = feet.shape[:2]
    targets = feet.clone()
    targets[..., 1] += lift
    dtype, device = batch.data.dtype, batch.data.device
    joint_ids = torch.tensor(contacts, dtype=batch.joint_ids.dtype, device=device).expand(b, c)
    types = torch.full((b, c), POSITION, dtype=batch.types.dtype, device=device)
    data = torch.cat((targets.to(dtype), torch.zeros(b, c, 3, dtype=dtype, device=device)), dim=2)
    tolerances = torch.full((b, c), options.ground_tolerance, dtype=dtype, device=device)
    weights = free.to(dtype)[:, None].expand(b, c)
    extended = EffectorBatch(
        torch.cat((batch.joint_ids, joint_ids), dim=1),
        torch.cat((batch.types, types), dim=1),
        torch.cat((batch.data, data), dim=1),
        torch.cat((batch.tolerances, tolerances), dim=1),
        torch.cat((batch.weights, weights), dim=1),
        validated=batch.validated,
    )
    return moved, extended
