"""The iterations: Levenberg–Marquardt steps, kept only when the cost goes down, per pose."""
from __future__ import annotations

import math
from dataclasses import replace
from typing import NamedTuple, Optional, Tuple

import numpy as np
import torch

from ..effectors import POSITION, ROTATION, EffectorBatch
from .geometry import _exp, _forward_kinematics_3x4
from .tables import _constants, _path_lengths, _skeleton_tables
from .objective import _evaluate, _make_problem, _numpy, _Problem, _scaled_rows, _State
from .settings import _DEFAULT_SETTINGS, RefineSettings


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


def out_of_reach(effectors: EffectorBatch, strict: np.ndarray, offsets, parents,
                 pins: Optional[np.ndarray] = None) -> np.ndarray:
    """``(B, N)`` strict position effectors to demote before iterating: two strict
    positions further apart than the bones between their joints (plus 1 mm) cannot both
    be met, so one is demoted — not a pin (see :func:`_pinned`) if it can be helped, then
    the one in the most such pairs, then the furthest out — until no such pair is left
    among the rest."""
    b, n = strict.shape
    types = _numpy(effectors.types, np.int64).reshape(b, n)
    positions = strict & (types == POSITION)
    demote = np.zeros_like(strict)
    if positions.sum(axis=1).max(initial=0) < 2:
        return demote
    joints = _numpy(effectors.joint_ids, np.int64).reshape(b, n)
    pins = _pinned(effectors, strict) if pins is None else pins
    targets = _numpy(effectors.data).reshape(b, n, 6)[..., :3]
    apart = np.sqrt(((targets[:, :, None] - targets[:, None]) ** 2).sum(axis=-1))  # (B, N, N)
    reach = _path_lengths(tuple(int(p) for p in parents), offsets)[joints[:, :, None], joints[:, None, :]]
    excess = np.where(positions[:, :, None] & positions[:, None, :], apart - reach - 1e-3, 0.0)
    excess = np.maximum(excess, 0.0)
    for _ in range(n):
        conflicts = excess > 0
        if not conflicts.any():
            break
        # not a pin (see _pinned) first, then most conflicts, then the largest excess
        score = conflicts.sum(axis=2) * 1e6 + excess.sum(axis=2) + np.where(pins, 0.0, 1e12)
        score = np.where(conflicts.any(axis=2), score, -1.0)
        worst = score.argmax(axis=1)
        rows = np.flatnonzero(conflicts.any(axis=(1, 2)))
        demote[rows, worst[rows]] = True
        excess[rows, worst[rows], :] = 0.0
        excess[rows, :, worst[rows]] = 0.0
    return demote


def _soft_weakened(problem: _Problem, scale: float) -> _Problem:
    """``problem`` with every effector that is not strict weighing ``scale`` times less
    (a polish: what is left to win over the strict ones is the prior and the soft
    effectors — grounding's feet, a loose hand —, weakened alike)."""
    return _scaled_rows(problem, ~problem.strict, math.sqrt(scale))


def _pinned(effectors: EffectorBatch, strict: np.ndarray) -> np.ndarray:
    """``(B, N)`` strict effectors on a joint that carries both a strict position and a
    strict rotation (a pin, as an editor's pinned foot)."""
    b, n = strict.shape
    types = _numpy(effectors.types, np.int64).reshape(b, n)
    joints = _numpy(effectors.joint_ids, np.int64).reshape(b, n)
    same = joints[:, :, None] == joints[:, None, :]
    has_position = (same & (strict & (types == POSITION))[:, None, :]).any(axis=2)
    has_rotation = (same & (strict & (types == ROTATION))[:, None, :]).any(axis=2)
    return strict & has_position & has_rotation


def _refine_chunk(local_rotations: np.ndarray, root_positions: np.ndarray, effectors: EffectorBatch, offsets,
                  parents, iterations: int, settings: RefineSettings,
                  certain: Optional[np.ndarray] = None) -> Tuple[np.ndarray, ...]:
    """Refine one chunk; returns ``(local, root, initial cost, final cost, accepted steps,
    iterations run, world (B, J, 3, 4) or None, demoted (B, N) bool, worst strict ρ² (B,))``
    (``world`` is the FK of the result, None if unchanged; the worst strict ρ² of the
    effectors not demoted is NaN where the answer is an earlier iterate than the last). ``certain``: :func:`out_of_reach` of the
    effectors if the caller has it already.

    ``iterations`` is each pose's budget over all stages; a stage runs at most
    ``stage_iterations`` of it, and only for the poses that need that stage:

    0. two strict positions further apart than the bones between their joints cannot
       both be met: the one in the most such pairs is demoted (see 3) before iterating;
    1. the objective as documented, until the pose is met or stops improving;
    2. **polish**: strict effectors still off by at most ``polish_limit`` (a short lever
       the prior resisted) iterate with the prior ``polish_prior_scale`` times weaker;
    3. **demotion**: a strict effector still further off than ``unreachable_error``
       cannot be met with the others; the worst one per pose is refined with
       ``demoted_tolerance`` instead, so the others are met exactly and it gets as close
       as it can (a demoted position with the weaker prior: the body reaches for it; a
       demoted rotation or look-at with the full prior: the body does not contort for
       it). One that comes within ``polish_limit`` was only slow and is strict again.
       Then 2 again, up to ``demotion_rounds`` times;
    4. **settle**: where an effector was demoted, the others are polished once more
       without its pull (which moved them by a fraction of a millimetre).

    With ``never_worse`` the answer is the last kept iterate in which no strict effector
    (demoted ones aside) is further off than in the network's answer or than
    ``done_error``, whichever is larger.
    """
    b, num_joints = local_rotations.shape[:2]
    problem = _make_problem(local_rotations, root_positions, effectors, offsets, parents, settings)
    demoted = np.zeros(tuple(effectors.joint_ids.shape), dtype=bool)
    if problem is None:  # no effector: the prior alone keeps the pose where it is
        zero = np.zeros(b)
        return (local_rotations, root_positions, zero, zero, zero.astype(np.int64), zero.astype(np.int64), None,
                demoted, zero)
    x = np.zeros((b, 3 * num_joints + 3))
    state = _evaluate(problem, x, problem.start_rotations, problem.start_root, with_model=iterations > 0)
    initial_cost = state.cost
    done = settings.done_error ** 2
    # Never worse: the answer is the last kept iterate whose strict effectors are all
    # within their start ρ² (or "met"); the start itself qualifies.
    start_bound = bound = None
    if settings.never_worse:
        start_bound = bound = np.where(problem.strict, np.maximum(state.effector_squared, done) * (1.0 + 1e-9),
                                       np.inf)
    safe = _Pose(state.local_rotations, state.root_positions, state.world)
    accepted_steps = np.zeros(b, dtype=np.int64)
    iterations_run = np.zeros(b, dtype=np.int64)
    no_effector = np.zeros_like(demoted)
    full_prior = problem.prior_precision
    weak_prior = full_prior * settings.polish_prior_scale

    def stage(stage_problem: _Problem, poses: np.ndarray, fresh: bool = True) -> np.ndarray:
        """Iterate ``poses`` within their remaining budget (at most ``stage_iterations``);
        returns the poses still improving when the stage's iterations ran out."""
        nonlocal state, safe, accepted_steps, iterations_run
        left = np.minimum(iterations - iterations_run, settings.stage_iterations)
        poses = poses & (left > 0)
        if not poses.any():
            return poses
        if fresh:  # a changed objective: its cost and model at the current pose
            state = _evaluate(stage_problem, state.x, state.local_rotations, state.root_positions, with_model=True)
        # A demoted effector keeps its pose iterating (it is met only if reached after all).
        state, steps, ran, safe, unfinished = _iterate(stage_problem, state, int(left[poses].max()), settings,
                                                       poses, no_effector, bound, safe, limit=left)
        accepted_steps = accepted_steps + steps
        iterations_run = iterations_run + ran
        return unfinished & poses

    def strict_squared() -> np.ndarray:
        """(B, N) ρ² of the strict effectors not demoted (0 elsewhere)."""
        return np.where(problem.strict & ~demoted, state.effector_squared, 0.0)

    kinds = _numpy(effectors.types, np.int64).reshape(b, -1)

    def polish() -> None:
        squared = strict_squared()
        worst = squared.max(axis=1)
        # Polished: small leftovers, and positions however far (a strict position the
        # prior resisted — many strict joints on short levers); an angle far off is left
        # to demotion, so the body does not contort for it. (A pose with a demoted
        # effector settles without its pull instead, below.)
        position_worst = kinds[np.arange(b), squared.argmax(axis=1)] == POSITION
        small = (worst > done) & ((worst <= settings.polish_limit ** 2) | position_worst) & ~demoted.any(axis=1)
        if settings.polish_prior_scale < 1.0 and small.any():
            polished = _soft_weakened(problem, settings.polish_prior_scale)._replace(prior_precision=weak_prior)
            # Again (fresh damping) while the budget lasts and it still gets closer: a
            # stage can stall with its damping run up, one step short of the target.
            for _ in range(3):
                before = worst
                stage(polished, small)
                worst = strict_squared().max(axis=1)
                small &= (worst > done) & (worst < 0.5 * before) & (iterations_run < iterations)
                if not small.any():
                    break

    factor = settings.tolerance_floor / (settings.demoted_tolerance + settings.tolerance_floor)
    rounds = settings.demotion_rounds if math.isfinite(settings.unreachable_error) else 0
    first_problem = problem
    pinned = _pinned(effectors, problem.strict)
    if rounds and iterations > 0:
        # Out of reach for certain (two strict positions further apart than the bones
        # between them): demoted before the first iteration, and reached for.
        if certain is None:
            certain = out_of_reach(effectors, problem.strict, offsets, parents, pinned)
        if certain.any():
            demoted |= certain
            problem = _scaled_rows(problem, certain, factor)
            if bound is not None:
                bound = np.where(certain, np.inf, bound)
            reach = certain.any(axis=1)[:, None]
            first_problem = problem._replace(prior_precision=np.where(reach, weak_prior, full_prior))
            state = _evaluate(first_problem, state.x, state.local_rotations, state.root_positions, with_model=True)
    # Reaching for a target out of reach: on while it still gets closer, but one stage of
    # the budget stays for the others to settle.
    reserve = iterations - settings.stage_iterations

    def still_reaching(unfinished: np.ndarray) -> np.ndarray:
        return unfinished & demoted.any(axis=1) & (iterations_run < reserve)

    reaching = still_reaching(stage(first_problem, np.ones(b, dtype=bool), fresh=False))
    while reaching.any():
        reaching = still_reaching(stage(first_problem, reaching))
    polish()
    for _ in range(rounds):
        candidates = strict_squared()
        # A pinned joint (strict position and rotation) outranks a single target: the
        # worst effector off that is not on one is demoted, a pin only when no other is off.
        off = candidates > settings.unreachable_error ** 2
        single = off & ~pinned
        worst_row = np.where(single.any(axis=1)[:, None], np.where(single, candidates, 0.0), candidates).argmax(axis=1)
        unreachable = off.any(axis=1)
        # Judged once per pose: after a demotion what is left is slow, not out of reach.
        unreachable &= (iterations_run < iterations) & ~demoted.any(axis=1)
        if not unreachable.any():
            break
        demote = np.zeros_like(demoted)
        demote[np.flatnonzero(unreachable), worst_row[unreachable]] = True
        demoted |= demote
        problem = _scaled_rows(problem, demote, factor)
        if bound is not None:
            bound = np.where(demote, np.inf, bound)
        # A pose reaches for a demoted position (weak prior) but not for a rotation or look-at.
        demoted_kind = _numpy(effectors.types, np.int64)[np.arange(b), worst_row]
        reach = (unreachable & (demoted_kind == POSITION))[:, None]
        round_problem = problem._replace(prior_precision=np.where(reach, weak_prior, full_prior))
        reaching = still_reaching(stage(round_problem, unreachable))
        while reaching.any():
            reaching = still_reaching(stage(round_problem, reaching))
        problem = problem._replace(prior_precision=full_prior)
        back = demote & (state.effector_squared <= (settings.polish_limit * factor) ** 2)
        if back.any():  # only slow, not out of reach: strict again
            demoted &= ~back
            problem = _scaled_rows(problem, back, 1.0 / factor)
            if bound is not None:
                bound = np.where(back, start_bound, bound)
            state = _evaluate(problem, state.x, state.local_rotations, state.root_positions, with_model=True)
        polish()
    if demoted.any():
        # The pull of a demoted effector still moves the others a little (a fraction of a
        # millimetre), or they are still on their way: polishes without it land them while
        # it stays where it got — as long as the budget lasts.
        settling = _soft_weakened(_scaled_rows(problem, demoted, 0.0), settings.polish_prior_scale)._replace(
            prior_precision=weak_prior)
        fresh_start = True
        while True:
            settle = demoted.any(axis=1) & (strict_squared().max(axis=1) > done) & (iterations_run < iterations)
            if not settle.any():
                break
            if fresh_start:
                # The prior measured from here (x = 0): joints that only served the demoted
                # effector stay where they got instead of relaxing back.
                state = state._replace(x=np.where(settle[:, None], 0.0, state.x))
                fresh_start = False
            before = iterations_run.copy()
            stage(settling, settle)
            if (iterations_run == before).all():
                break
    if bound is not None:
        # Where the final iterate broke the bound, answer the last one that kept it.
        final_ok = (np.where(demoted, 0.0, state.effector_squared) <= bound).all(axis=1)
        answer = _keep(final_ok, state, safe)
    else:
        answer = _Pose(state.local_rotations, state.root_positions, state.world)
    slots = problem.tables.slot_of_joint
    # The worst strict ρ² of the answer where it is the final iterate (NaN where it is an
    # earlier one, whose ρ² was not kept), for the second try's check.
    final_strict = np.where(problem.strict & ~demoted, state.effector_squared, 0.0).max(axis=1)
    strict_worst = final_strict if bound is None else np.where(final_ok, final_strict, np.nan)
    return (answer.local_rotations[:, slots], answer.root_positions, initial_cost, state.cost, accepted_steps,
            iterations_run, answer.world[:, slots], demoted, strict_worst)


def _strict_squared(local_rotations: np.ndarray, root_positions: np.ndarray, effectors: EffectorBatch, offsets,
                    parents, settings: RefineSettings) -> Optional[np.ndarray]:
    """``(B, N)`` each strict effector's ρ² at a pose in joint order (0 elsewhere); None if no effector."""
    problem = _make_problem(local_rotations, root_positions, effectors, offsets, parents, settings)
    if problem is None:
        return None
    state = _evaluate(problem, np.zeros((local_rotations.shape[0], 3 * local_rotations.shape[1] + 3)),
                      problem.start_rotations, problem.start_root, with_model=False)
    return np.where(problem.strict, state.effector_squared, 0.0)


def _refine_rescued(local_rotations: np.ndarray, root_positions: np.ndarray, effectors: EffectorBatch, offsets,
                    parents, iterations: int, settings: RefineSettings,
                    certain: Optional[np.ndarray] = None) -> Tuple[np.ndarray, ...]:
    """:func:`_refine_chunk`, and a second try for the poses it left off that have strict angles.

    Strict rotations and look-ats can hold a pose in a wrong basin — a twisted pelvis or
    spine — that no stage of :func:`_refine_chunk` leaves (on the CMU paper-protocol
    files, 1 request of 5,000 ended 2.4 mm off that way, with three times the budget too). A pose whose
    strict effectors are not all met, none demoted, starts again from the network's
    answer with its strict angles off (positions alone shape a smoother landscape), then
    refines with them back from where that got; the second try's answer is kept where it
    leaves every strict effector within its bound (never worse than the network's
    answer, or "met") and the worst of them closer than the first try did. Each try has
    the pose's whole budget, so a rescued pose runs up to three times ``iterations``.
    """
    first = _refine_chunk(local_rotations, root_positions, effectors, offsets, parents, iterations, settings, certain)
    local, root, initial, final, accepted, ran, world, demoted, strict_worst = first
    first = first[:8]
    if not settings.restart_positions_first or iterations <= 0:
        return first
    done = settings.done_error ** 2
    types = _numpy(effectors.types, np.int64).reshape(demoted.shape)
    weights = _numpy(effectors.weights).reshape(demoted.shape)
    tolerances = _numpy(effectors.tolerances).reshape(demoted.shape)
    angular = (types != POSITION) & (tolerances == 0) & (weights > 0)
    # Met poses, poses without strict angles and poses with a demotion are done.
    candidates = np.flatnonzero(angular.any(axis=1) & ~demoted.any(axis=1) & ~(strict_worst <= done))
    if candidates.size == 0:  # the usual request
        return first
    worst = strict_worst[candidates]
    unknown = np.isnan(worst)
    if unknown.any():  # answered with an earlier iterate: measure it
        rows = candidates[unknown]
        worst[unknown] = _strict_squared(local[rows], root[rows], effectors.rows(torch.from_numpy(rows)),
                                         offsets, parents, settings).max(axis=1)
    off = worst > done
    retry, worst = candidates[off], worst[off]
    if retry.size == 0:
        return first
    subset = effectors.rows(torch.from_numpy(retry))
    positions_only = replace(subset, weights=torch.where(torch.from_numpy(angular[retry]),
                                                         torch.zeros_like(subset.weights), subset.weights))
    shaped = _refine_chunk(local_rotations[retry], root_positions[retry], positions_only, offsets, parents,
                           iterations, settings)
    second = _refine_chunk(shaped[0], shaped[1], subset, offsets, parents, iterations, settings)
    start_squared = _strict_squared(local_rotations[retry], root_positions[retry], subset, offsets, parents, settings)
    second_squared = _strict_squared(second[0], second[1], subset, offsets, parents, settings)
    within = (second_squared <= np.maximum(start_squared, done) * (1.0 + 1e-9)).all(axis=1)
    better = within & (second_squared.max(axis=1) < worst) & ~second[7].any(axis=1)
    if not better.any():
        return first
    take = retry[better]
    local, root, final, accepted, ran = local.copy(), root.copy(), final.copy(), accepted.copy(), ran.copy()
    world = _world_of(first[0], first[1], offsets, parents) if world is None else world.copy()
    local[take] = second[0][better]
    root[take] = second[1][better]
    world[take] = (second[6] if second[6] is not None else _world_of(second[0], second[1], offsets, parents))[better]
    final[take] = second[3][better]
    accepted[take] += shaped[4][better] + second[4][better]
    ran[take] += shaped[5][better] + second[5][better]
    return local, root, initial, final, accepted, ran, world, demoted


def _world_of(local: np.ndarray, root: np.ndarray, offsets, parents) -> np.ndarray:
    """``(B, J, 3, 4)`` FK of a pose in joint order (for poses refinement left alone)."""
    tables = _skeleton_tables(tuple(int(p) for p in parents))
    offset_frames, _, _ = _constants(tables, offsets, _DEFAULT_SETTINGS)
    return _forward_kinematics_3x4(local[:, tables.order], root, offset_frames, tables)[:, tables.slot_of_joint]
