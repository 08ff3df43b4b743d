"""The iterations: Levenberg–Marquardt steps, kept only when the cost goes down, per pose."""
from __future__ import annotations

from typing import Tuple

import numpy as np

from ..effectors import EffectorBatch
from .geometry import _exp
from .objective import _evaluate, _make_problem, _Problem, _State
from .settings import RefineSettings


def _lm_step(problem: _Problem, state: _State, damping: np.ndarray) -> np.ndarray:
    """Levenberg–Marquardt step ``(JᵀJ + P + λ diag(JᵀJ + P)) Δ = −(Jᵀr + P x)``, clamped,
    as ``(B, J + 1, 3)``: a rotation step per joint, then the root translation step.

    The matrix is symmetric positive definite by construction (the prior alone is); a
    solve that fails anyway gives a NaN step, whose candidate the caller rejects (NaN
    never compares smaller), so no pose ever takes it.
    """
    b, num_params = state.x.shape
    precision = problem.prior_precision
    hessian = state.hessian.copy()
    diagonal = hessian.reshape(b, -1)[:, ::num_params + 1]  # a writable view of the diagonals
    diagonal += precision
    diagonal *= 1.0 + damping[:, None]
    gradient = state.gradient + precision * state.x
    # LAPACK's solve runs single-threaded at this size and costs less than torch's
    # Cholesky pair (measured: about 50 µs against 80 µs per 60 × 60 system).
    try:
        step = np.linalg.solve(hessian, gradient[..., None])
    except np.linalg.LinAlgError:
        step = np.full((b, num_params, 1), np.nan)
    # Per joint (and for the root) shrink the step to its limit: a trust region in plain units.
    step = step.reshape(b, num_params // 3, 3)
    limits = problem.step_limits
    return step * (-limits / np.maximum(np.sqrt((step * step).sum(axis=-1, keepdims=True)), limits))


def _select(accept: np.ndarray, new: _State, old: _State) -> _State:
    """Per pose, ``new`` where ``accept`` else ``old`` (a missing model keeps ``old``'s)."""
    if accept.all():
        return new if new.hessian is not None else new._replace(hessian=old.hessian, gradient=old.gradient)
    if not accept.any():
        return old

    def pick(a, o):
        if a is None or o is None:
            return o if a is None else a
        return np.where(accept.reshape((-1,) + (1,) * (a.ndim - 1)), a, o)

    return _State(*(pick(a, o) for a, o in zip(new, old)))


def _refine_chunk(local_rotations: np.ndarray, root_positions: np.ndarray, effectors: EffectorBatch, offsets,
                  parents, iterations: int, settings: RefineSettings) -> Tuple[np.ndarray, ...]:
    """Refine one chunk; returns ``(local, root, initial cost, final cost, accepted steps,
    iterations run, world (B, J, 3, 4) or None)`` (``world`` is the FK of the result, None
    if unchanged)."""
    b, num_joints = local_rotations.shape[:2]
    problem = _make_problem(local_rotations, root_positions, effectors, offsets, parents, settings)
    if problem is None:  # no effector: the prior alone keeps the pose where it is
        zero = np.zeros(b)
        return local_rotations, root_positions, zero, zero, zero.astype(np.int64), zero.astype(np.int64), None
    x = np.zeros((b, 3 * num_joints + 3))
    state = _evaluate(problem, x, problem.start_rotations, problem.start_root, with_model=iterations > 0)
    initial_cost = state.cost
    damping = np.full(b, settings.initial_damping)
    accepted_steps = np.zeros(b, dtype=np.int64)
    iterations_run = np.zeros(b, dtype=np.int64)
    # A pose stops (and keeps its answer) once every effector is met to done_error, or
    # once a step changes its objective by a negligible fraction either way (a rejected
    # overshoot changes it a lot, so that pose keeps iterating). Stopping per pose keeps
    # a batched answer identical to the same request solved alone.
    active = state.worst >= settings.done_error ** 2
    for iteration in range(iterations):
        if not active.any():
            break
        iterations_run += active
        step = _lm_step(problem, state, damping)  # (B, J + 1, 3)
        candidate = _evaluate(problem, state.x + step.reshape(b, -1),
                              state.local_rotations @ _exp(step[:, :num_joints]),
                              state.root_positions + step[:, num_joints], with_model=iteration < iterations - 1)
        change = candidate.cost - state.cost
        accept = (change < -settings.min_improvement) & active
        converged = np.abs(change) <= settings.converged_change * state.cost
        accepted_steps += accept
        damping = np.minimum(np.maximum(damping * np.where(accept, 0.3, 10.0), 1e-9), 1e9)  # cheaper than np.clip
        state = _select(accept, candidate, state)
        active &= ~(converged | (state.worst < settings.done_error ** 2))
    slots = problem.tables.slot_of_joint
    return (state.local_rotations[:, slots], state.root_positions, initial_cost, state.cost, accepted_steps,
            iterations_run, state.world[:, slots])
