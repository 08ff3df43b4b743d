"""One chunk's refinement in stages — iterate, polish, demote, settle — within each pose's
budget (:func:`_refine_chunk`), and its result (:class:`_ChunkResult`)."""
from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numpy as np

from ..effectors import POSITION, EffectorBatch
from .levenberg_marquardt import _iterate, _keep, _Pose
from .objective import _evaluate, _make_problem, _numpy, _Problem, _scaled_rows
from .reach import _pinned, out_of_reach
from .settings import RefineSettings


def _soft_weakened(problem: _Problem, scale: float) -> _Problem:
    """``problem`` with every effector that is not strict weighing ``scale`` times less
    (a polish: what is left to win over the strict ones is the prior and the soft
    effectors — grounding's feet, a loose hand —, weakened alike)."""
    return _scaled_rows(problem, ~problem.strict, math.sqrt(scale))


class _ChunkResult(NamedTuple):
    """What refining one chunk gives, per pose, joints in joint order."""

    local_rotations: np.ndarray  # (B, J, 3, 3)
    root_positions: np.ndarray  # (B, 3)
    initial_cost: np.ndarray  # (B,) the objective at the start
    final_cost: np.ndarray  # (B,) the objective at the last iterate
    accepted_steps: np.ndarray  # (B,) int64, iterations whose step was kept
    iterations: np.ndarray  # (B,) int64, iterations run, kept or not
    world: Optional[np.ndarray]  # (B, J, 3, 4) FK of the answer; None where refinement left the pose unchanged
    demoted: np.ndarray  # (B, N) bool, strict effectors refined as best effort
    # (B,) the worst ρ² of the strict effectors not demoted, where the answer is the last
    # iterate (NaN where it is an earlier one); None once the second try has been decided.
    strict_worst: Optional[np.ndarray] = None


class _ChunkRefinement:
    """One chunk's refinement under way: the current iterate and safe answer, each pose's
    iterations spent, what is demoted; each stage of :func:`_refine_chunk` is a method.

    ``problem`` is the objective as demotions have left it (demoted rows scaled down,
    the full prior); a stage iterates a variant of it (a weaker prior, silenced rows).
    """

    def __init__(self, problem: _Problem, effectors: EffectorBatch, iterations: int, settings: RefineSettings):
        b, num_joints = problem.start_rotations.shape[:2]
        self.problem = problem
        self.iterations = iterations
        self.settings = settings
        self.batch = b
        self.done = settings.done_error ** 2
        self.state = _evaluate(problem, np.zeros((b, 3 * num_joints + 3)), problem.start_rotations,
                               problem.start_root, with_model=iterations > 0)
        self.initial_cost = self.state.cost
        # Never worse: the answer is the last kept iterate whose strict effectors are all
        # within their start ρ² (or "met"); the start itself qualifies.
        self.start_bound = self.bound = None
        if settings.never_worse:
            self.start_bound = self.bound = np.where(
                problem.strict, np.maximum(self.state.effector_squared, self.done) * (1.0 + 1e-9), np.inf)
        self.safe = _Pose(self.state.local_rotations, self.state.root_positions, self.state.world)
        self.accepted_steps = np.zeros(b, dtype=np.int64)
        self.iterations_run = np.zeros(b, dtype=np.int64)
        self.demoted = np.zeros(tuple(effectors.joint_ids.shape), dtype=bool)
        self.no_effector = np.zeros_like(self.demoted)
        self.kinds = _numpy(effectors.types, np.int64).reshape(b, -1)
        self.pinned = _pinned(effectors, problem.strict)
        self.full_prior = problem.prior_precision
        self.weak_prior = self.full_prior * settings.polish_prior_scale
        # A demoted effector's residual is scaled so that it weighs as if its tolerance were
        # ``demoted_tolerance``.
        self.factor = settings.tolerance_floor / (settings.demoted_tolerance + settings.tolerance_floor)

    def reevaluate(self, problem: _Problem) -> None:
        """The current iterate's cost and model under a changed objective."""
        state = self.state
        self.state = _evaluate(problem, state.x, state.local_rotations, state.root_positions, with_model=True)

    def stage(self, stage_problem: _Problem, poses: np.ndarray, fresh: bool = True) -> np.ndarray:
        """Iterate ``poses`` within their remaining budget (at most ``stage_iterations``);
        returns the poses still improving when the stage's iterations ran out."""
        left = np.minimum(self.iterations - self.iterations_run, self.settings.stage_iterations)
        poses = poses & (left > 0)
        if not poses.any():
            return poses
        if fresh:  # a changed objective: its cost and model at the current pose
            self.reevaluate(stage_problem)
        # A demoted effector keeps its pose iterating (it is met only if reached after all).
        self.state, steps, ran, self.safe, unfinished = _iterate(
            stage_problem, self.state, int(left[poses].max()), self.settings, poses, self.no_effector, self.bound,
            self.safe, limit=left)
        self.accepted_steps = self.accepted_steps + steps
        self.iterations_run = self.iterations_run + ran
        return unfinished & poses

    def reach(self, stage_problem: _Problem, poses: np.ndarray, fresh: bool = True) -> None:
        """Stages of ``stage_problem`` for ``poses`` while a pose with a demoted effector
        still gets closer (reaching for a target out of reach), one stage of the budget
        kept for the others to settle."""
        reserve = self.iterations - self.settings.stage_iterations
        reaching = poses
        while True:
            unfinished = self.stage(stage_problem, reaching, fresh=fresh)
            reaching = unfinished & self.demoted.any(axis=1) & (self.iterations_run < reserve)
            fresh = True
            if not reaching.any():
                return

    def strict_squared(self) -> np.ndarray:
        """(B, N) ρ² of the strict effectors not demoted (0 elsewhere)."""
        return np.where(self.problem.strict & ~self.demoted, self.state.effector_squared, 0.0)

    def polish(self) -> None:
        """Strict effectors still a little off (or positions however far) iterate with the
        prior ``polish_prior_scale`` times weaker, while they still get closer."""
        settings = self.settings
        b = self.batch
        squared = self.strict_squared()
        worst = squared.max(axis=1)
        # Polished: small leftovers, and positions however far (a strict position the
        # prior resisted — many strict joints on short levers); an angle far off is left
        # to demotion, so the body does not contort for it. (A pose with a demoted
        # effector settles without its pull instead, see settle.)
        position_worst = self.kinds[np.arange(b), squared.argmax(axis=1)] == POSITION
        small = ((worst > self.done) & ((worst <= settings.polish_limit ** 2) | position_worst)
                 & ~self.demoted.any(axis=1))
        if settings.polish_prior_scale < 1.0 and small.any():
            polished = _soft_weakened(self.problem, settings.polish_prior_scale)._replace(
                prior_precision=self.weak_prior)
            # Again (fresh damping) while the budget lasts and it still gets closer: a
            # stage can stall with its damping run up, one step short of the target.
            for _ in range(3):
                before = worst
                self.stage(polished, small)
                worst = self.strict_squared().max(axis=1)
                small &= (worst > self.done) & (worst < 0.5 * before) & (self.iterations_run < self.iterations)
                if not small.any():
                    break

    def _mark_demoted(self, which: np.ndarray) -> None:
        """Refine the effectors ``which`` ``(B, N)`` as best effort from now on."""
        self.demoted |= which
        self.problem = _scaled_rows(self.problem, which, self.factor)
        if self.bound is not None:
            self.bound = np.where(which, np.inf, self.bound)

    def demote_out_of_reach(self, certain: np.ndarray) -> _Problem:
        """Demote ``certain`` (strict positions out of reach for certain) before the first
        iteration; returns the first stage's objective (the weak prior where a pose reaches)."""
        if not certain.any():
            return self.problem
        self._mark_demoted(certain)
        reach = certain.any(axis=1)[:, None]
        first_problem = self.problem._replace(prior_precision=np.where(reach, self.weak_prior, self.full_prior))
        self.reevaluate(first_problem)
        return first_problem

    def demote(self) -> bool:
        """One demotion round: per pose not yet judged, the worst strict effector still
        further off than ``unreachable_error`` is demoted and reached for, and made strict
        again if it came within ``polish_limit`` (it was only slow). False if no pose had one."""
        settings = self.settings
        b = self.batch
        candidates = self.strict_squared()
        # A pinned joint (strict position and rotation) outranks a single target: the
        # worst effector off that is not on one is demoted, a pin only when no other is off.
        off = candidates > settings.unreachable_error ** 2
        single = off & ~self.pinned
        worst_row = np.where(single.any(axis=1)[:, None], np.where(single, candidates, 0.0), candidates).argmax(axis=1)
        unreachable = off.any(axis=1)
        # Judged once per pose: after a demotion what is left is slow, not out of reach.
        unreachable &= (self.iterations_run < self.iterations) & ~self.demoted.any(axis=1)
        if not unreachable.any():
            return False
        demote = np.zeros_like(self.demoted)
        demote[np.flatnonzero(unreachable), worst_row[unreachable]] = True
        self._mark_demoted(demote)
        # A pose reaches for a demoted position (weak prior) but not for a rotation or look-at.
        demoted_kind = self.kinds[np.arange(b), worst_row]
        reach = (unreachable & (demoted_kind == POSITION))[:, None]
        self.reach(self.problem._replace(prior_precision=np.where(reach, self.weak_prior, self.full_prior)),
                   unreachable)
        self.problem = self.problem._replace(prior_precision=self.full_prior)
        back = demote & (self.state.effector_squared <= (settings.polish_limit * self.factor) ** 2)
        if back.any():  # only slow, not out of reach: strict again
            self.demoted &= ~back
            self.problem = _scaled_rows(self.problem, back, 1.0 / self.factor)
            if self.bound is not None:
                self.bound = np.where(back, self.start_bound, self.bound)
            self.reevaluate(self.problem)
        return True

    def settle(self) -> None:
        """Where an effector was demoted, polish the others without its pull (which still
        moves them a little, a fraction of a millimetre, or they are still on their way),
        while it stays where it got — as long as the budget lasts."""
        if not self.demoted.any():
            return
        settling = _soft_weakened(_scaled_rows(self.problem, self.demoted, 0.0),
                                  self.settings.polish_prior_scale)._replace(prior_precision=self.weak_prior)
        fresh_start = True
        while True:
            settle = (self.demoted.any(axis=1) & (self.strict_squared().max(axis=1) > self.done)
                      & (self.iterations_run < self.iterations))
            if not settle.any():
                break
            if fresh_start:
                # The prior measured from here (x = 0): joints that only served the demoted
                # effector stay where they got instead of relaxing back.
                self.state = self.state._replace(x=np.where(settle[:, None], 0.0, self.state.x))
                fresh_start = False
            before = self.iterations_run.copy()
            self.stage(settling, settle)
            if (self.iterations_run == before).all():
                break

    def result(self) -> _ChunkResult:
        """The answer: the last iterate, or where it broke the never-worse bound the last
        one that kept it."""
        state = self.state
        final_strict = self.strict_squared().max(axis=1)
        if self.bound is not None:
            final_ok = (np.where(self.demoted, 0.0, state.effector_squared) <= self.bound).all(axis=1)
            answer = _keep(final_ok, state, self.safe)
            # The answer's ρ² is known only where it is the final iterate.
            strict_worst = np.where(final_ok, final_strict, np.nan)
        else:
            answer = _Pose(state.local_rotations, state.root_positions, state.world)
            strict_worst = final_strict
        slots = self.problem.tables.slot_of_joint
        return _ChunkResult(answer.local_rotations[:, slots], answer.root_positions, self.initial_cost, state.cost,
                            self.accepted_steps, self.iterations_run, answer.world[:, slots], self.demoted,
                            strict_worst)


def _refine_chunk(local_rotations: np.ndarray, root_positions: np.ndarray, effectors: EffectorBatch, offsets,
                  parents, iterations: int, settings: RefineSettings,
                  certain: Optional[np.ndarray] = None) -> _ChunkResult:
    """Refine one chunk (see :class:`_ChunkResult`). ``certain``: :func:`out_of_reach` of
    the effectors if the caller has it already.

    ``iterations`` is each pose's budget over all stages; a stage runs at most
    ``stage_iterations`` of it, and only for the poses that need that stage (each a
    method of :class:`_ChunkRefinement`):

    0. two strict positions further apart than the bones between their joints cannot
       both be met: the one in the most such pairs is demoted (see 3) before iterating
       (``demote_out_of_reach``);
    1. the objective as documented, until the pose is met or stops improving (``stage``);
    2. **polish**: strict effectors still off by at most ``polish_limit`` (a short lever
       the prior resisted) iterate with the prior ``polish_prior_scale`` times weaker;
    3. **demote**: a strict effector still further off than ``unreachable_error``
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
    b = local_rotations.shape[0]
    problem = _make_problem(local_rotations, root_positions, effectors, offsets, parents, settings)
    if problem is None:  # no effector: the prior alone keeps the pose where it is
        zero = np.zeros(b)
        return _ChunkResult(local_rotations, root_positions, zero, zero, zero.astype(np.int64),
                            zero.astype(np.int64), None, np.zeros(tuple(effectors.joint_ids.shape), dtype=bool), zero)
    chunk = _ChunkRefinement(problem, effectors, iterations, settings)
    rounds = settings.demotion_rounds if math.isfinite(settings.unreachable_error) else 0
    first_problem = problem
    if rounds and iterations > 0:
        # Out of reach for certain (two strict positions further apart than the bones
        # between them): demoted before the first iteration, and reached for.
        if certain is None:
            certain = out_of_reach(effectors, problem.strict, offsets, parents, chunk.pinned)
        first_problem = chunk.demote_out_of_reach(certain)
    chunk.reach(first_problem, np.ones(b, dtype=bool), fresh=False)
    chunk.polish()
    for _ in range(rounds):
        if not chunk.demote():
            break
        chunk.polish()
    chunk.settle()
    return chunk.result()
