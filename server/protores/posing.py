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

from dataclasses import dataclass, field

import torch

from .refine.settings import RefineSettings

__all__ = ["PosingOptions", "CurrentPose", "DEFAULT_POSING", "CLASSIC_POSING"]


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
        ground_free_feet: keep the feet on the floor when no effector is on the hips or
            a leg.
        floor_height: the floor's Y, metres (the training data's floor is 0).
        refine: the refinement's settings.
    """

    ground_free_feet: bool = True
    floor_height: float = 0.0
    refine: RefineSettings = field(default_factory=RefineSettings)


DEFAULT_POSING = PosingOptions()
CLASSIC_POSING = PosingOptions(ground_free_feet=False, refine=RefineSettings.classic())
