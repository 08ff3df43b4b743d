"""Exact effectors: a few Levenberg–Marquardt iterations that land a network pose on them.

The network's pose is natural but only approximates its effectors (a few centimetres).
:func:`refine_pose` (returning a :class:`RefineResult`) moves it the least amount needed
to satisfy them, honouring each effector's tolerance, and never changes a bone length
(only rotations and the root translation are unknowns).

The problem, per pose (batched over ``B`` poses; torch tensors in and out, float64
numpy arrays inside — at these sizes an array operation costs about a third of a
tensor operation, which is what keeps refinement within its latency budget; joints are
handled in depth order so FK is one batched product per tree level):

* **Unknowns**, per iteration: a rotation step per joint, axis-angle ``Δ_j`` applied in
  the joint's own frame (``R_j ← R_j · exp(Δ_j)``), and a root translation step.
  Rotations stay rotations and bone lengths never change. The start is the network's
  answer ``(R⁰, root⁰)``.
* **Effector residuals** (world frame, right-handed, Y up, metres and radians):

  - position: ``p_e − target`` (metres);
  - rotation: the chordal residual ``(G_e − G_target) / √2`` over the 9 matrix entries,
    whose norm ``2 sin(θ/2)`` is the rotation angle ``θ`` for small errors and whose only
    minimum is ``θ = 0`` (no logarithm needed, smooth everywhere);
  - look-at: ``G_e·d − (target − p_e)/|target − p_e|``, whose norm ``2 sin(θ/2)`` is again
    about the aiming angle ``θ``. A target closer than 0.1 mm to its joint is ignored.

  Effector ``i`` enters the cost as ``w_i · |r_i|² / (σ_i + σ_floor)²`` with ``w_i`` its
  blend weight and ``σ_i`` its tolerance — the Gaussian reading of the tolerance the
  network was trained with (the noise std: metres for positions, radians for
  rotations). **Angles weigh as their arc** ``θ · L`` at ``L`` =
  ``RefineSettings.rotation_length`` (0.1 m, 1° ≈ 1.7 mm) for rotations and look-at aims
  alike, so one floor ``σ_floor`` = :data:`~protores.effectors.TOLERANCE_FLOOR` (1 mm,
  training's loss-weight cap) makes every kind strict alike. A look-at's tolerance is
  metres *at the target*, as in training, read as the angle ``σ_i / d_i`` (``d_i`` the
  target's distance from its joint in the start pose). Tolerance 0 is *strict* (weight
  10⁶), a tolerance of 5 cm pulls about 2600 times less, and weight 0 (padding) is
  ignored.
* **Staying natural**: a Gaussian prior ``|x_j|² / σ_rot² + |x_root|² / σ_root²`` on the
  accumulated steps ``x = ΣΔ`` (the root's total move exactly, each joint's rotation
  ``log(R⁰_jᵀ R_j)`` to first order) keeps the pose near the network's answer (``σ_rot``
  = 0.2 rad per joint, ``σ_root`` = 0.1 m by default). A joint with no effector below it
  therefore never moves, an exact pose is a fixed point (zero residual, zero gradient),
  and a strict effector wins over the prior by orders of magnitude, so it is met to well
  under a millimetre.
* **Robust tail**: each effector's scaled error ``ρ = |r| / (σ + σ_floor)`` enters as
  Huber's ``ρ²`` up to ``k = 3`` and ``2kρ − k²`` beyond, so a target that cannot be
  reached pulls with a bounded force and cannot drag effectors that are met.

Each iteration forms the Gauss–Newton normal equations ``(JᵀWJ + P)`` (Huber rows
reweighted, IRLS) with the **analytic** geometric Jacobian — for joint ``j`` at or above
effector joint ``e`` and world axis ``a`` (a column of ``G_j``): ``∂p_e = a × (p_e − p_j)``,
``∂(G_e column k) = a × column k``, ``∂(aim) = a × (G_e d)``; the root translation moves
every position by the identity — then takes a Levenberg–Marquardt step (Marquardt's
diagonal scaling, a per-joint step clamp) and keeps it only if the cost went down.

**Strict effectors are constraints**: ``iterations`` is a pose's budget over stages (see
:func:`.stages._refine_chunk`): strict positions out of reach for certain
are demoted first; then the objective; a polish with a weaker prior for small leftovers;
one demotion of a strict effector that still cannot be met (pins — strict position and
rotation on one joint — kept over single targets), reached for while the others settle.
**Never worse**: the answer is the last iterate in which no strict effector (demoted
ones aside) is further off than in the start pose or than "met". Each pose stops early
once its effectors are met (``done_error``: 0.3 mm, 3 mrad) or no step changes its
objective any more; stopping per pose keeps a batched answer identical to the same
request solved alone, and each pose reports the iterations it ran
(``RefineResult.iterations``) and what was demoted (``RefineResult.demoted``).
:meth:`RefineSettings.classic` is the refinement before these rules.

Modules, in the order a call runs through them: :mod:`.settings` (the knobs),
:mod:`.tables` (per-skeleton index tables), :mod:`.geometry` (small numpy pieces),
:mod:`.objective` (residuals, cost, Jacobian), :mod:`.levenberg_marquardt` (the
iterations), :mod:`.reach` (strict effectors that cannot be met together),
:mod:`.stages` (one chunk's stages: iterate, polish, demote, settle), :mod:`.second_try`
(a restart for a pose a strict angle held), :mod:`.api` (checks, chunking, the result).
How far each effector is from being met is :func:`protores.effectors.effector_errors`,
the measure evaluation uses too.
"""
from ..effectors import effector_errors
from .api import RefineResult, refine_pose, strict_out_of_reach
from .settings import RECOMMENDED_REFINE_ITERATIONS, RefineSettings

__all__ = ["RECOMMENDED_REFINE_ITERATIONS", "RefineSettings", "refine_pose", "RefineResult", "effector_errors",
           "strict_out_of_reach"]
