"""The iterations: Levenberg–Marquardt steps, kept only when the cost goes down, per pose."""
from __future__ import annotations

from typing import NamedTuple, Optional, Tuple

import numpy as np

from .geometry import _exp
from .objective import _evaluate, _Problem, _State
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


def _per_pose(take: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a`` for the poses where ``take`` ``(B,)``, else ``b`` (arrays with B first)."""
    return np.where(take.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)


def _select(accept: np.ndarray, new: _State, old: _State) -> _State:
    """Per pose, ``new`` where ``accept`` else ``old`` (a missing model keeps ``old``'s)."""
    if accept.all():
        return new if new.hessian is not None else new._replace(hessian=old.hessian, gradient=old.gradient)
    if not accept.any():
        return old

    def pick(a, o):
        if a is None or o is None:
            return o if a is None else a
        return _per_pose(accept, a, o)

    return _State(*(pick(a, o) for a, o in zip(new, old)))


class _Pose(NamedTuple):
    """A pose of every chunk item: depth-ordered local rotations, root, FK."""

    local_rotations: np.ndarray
    root_positions: np.ndarray
    world: np.ndarray


def _keep(take: np.ndarray, state: _State, pose: _Pose) -> _Pose:
    """Per item, ``state``'s pose where ``take`` else ``pose``'s."""
    if not take.any():
        return pose
    return _Pose(*(_per_pose(take, a, o) for a, o in zip((state.local_rotations, state.root_positions, state.world),
                                                         pose)))


def _iterate(problem: _Problem, state: _State, iterations: int, settings: RefineSettings, active: np.ndarray,
             ignored: np.ndarray, bound: Optional[np.ndarray], safe: _Pose, limit: Optional[np.ndarray] = None
             ) -> Tuple[_State, np.ndarray, np.ndarray, _Pose, np.ndarray]:
    """Up to ``iterations`` Levenberg–Marquardt iterations of the ``active`` poses.

    A step is kept only if it lowers the pose's cost. A pose stops once every effector
    not ``ignored`` is met to ``done_error``, or once a step changes its objective by a
    negligible fraction either way (a rejected overshoot changes it a lot, so that pose
    keeps iterating). Stopping per pose keeps a batched answer identical to the same
    request solved alone. ``safe`` follows each kept step whose effectors are all within
    ``bound`` (their ρ², ``None``: no bound); ``limit`` ``(B,)`` caps each pose's
    iterations below ``iterations``. Returns the state, per pose the steps kept
    and the iterations run, ``safe``, and which poses were still improving when the
    iterations ran out.
    """
    b, num_joints = state.local_rotations.shape[:2]
    done = settings.done_error ** 2

    def met(st: _State) -> np.ndarray:
        return np.where(ignored, 0.0, st.effector_squared).max(axis=1) < done

    damping = np.full(b, settings.initial_damping)
    accepted_steps = np.zeros(b, dtype=np.int64)
    iterations_run = np.zeros(b, dtype=np.int64)
    active = active & ~met(state)
    for iteration in range(iterations):
        if limit is not None:
            active &= iterations_run < limit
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
        if bound is not None and accept.any():
            safe = _keep(accept & (state.effector_squared <= bound).all(axis=1), state, safe)
        active &= ~(converged | met(state))
    return state, accepted_steps, iterations_run, safe, active
