"""Refinement's settings: the iteration count and the knobs of the objective."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from ..effectors import TOLERANCE_FLOOR

__all__ = ["RECOMMENDED_REFINE_ITERATIONS", "RefineSettings"]

# A pose's budget over all of refinement's stages (see refine.stages; a pose given
# a second try has it again for each try): chosen by measurement (benchmarks/bench_refine.py,
# protores eval) as a count with which every strict positional effector of the CMU
# paper-protocol files ends within 1 mm (max) and pinned feet stay within 1 mm of their
# pins beside an unreachable hand. Poses stop as soon as
# their effectors are met — most after 2–5 iterations — so the count bounds the hard
# cases' cost, not the usual one.
RECOMMENDED_REFINE_ITERATIONS = 30


@dataclass(frozen=True)
class RefineSettings:
    """Knobs of :func:`refine_pose` (the defaults are the documented behaviour).

    Attributes:
        tolerance_floor: added to every tolerance before weighting (metres / radians;
            to a look-at's angle ``tolerance / distance``); a strict effector's weight is
            ``1 / tolerance_floor²``. Training's loss-weight cap is the same constant.
        rotation_prior_std: radians; std of the prior on each joint's rotation delta.
        root_prior_std: metres; std of the prior on the root translation delta.
        robust_threshold: Huber threshold ``k`` on an effector's scaled error
            ``ρ = |r| / (σ + σ_floor)``: beyond ``k`` (3 mm for a strict position) the
            pull stops growing, so an unreachable target cannot drag effectors that are
            met. ``math.inf`` gives plain least squares.
        min_improvement: a step is kept only if it lowers the objective by more than
            this (``1e-6`` ≈ the square of 1 µm on one strict position), so float32
            rounding in exact targets never moves a pose.
        done_error: a pose stops iterating once every effector's scaled error ``ρ`` is
            below this (``0.3``: 0.3 mm for a strict position, 3 mrad = 0.17° for an
            angle; measured: the usual request then stops after 3–4 iterations instead
            of 7–10, benchmarks/bench_default_refine.py).
        converged_change: a pose also stops once a step changes its objective by less
            than this fraction (its optimum is reached).
        initial_damping: Marquardt's ``λ`` at the first iteration (``1e-2``: measured to
            converge fastest from the network's answers, ``benchmarks/bench_refine.py``).
        max_joint_step: radians; the largest rotation change of one joint per iteration.
        max_root_step: metres; the largest root move per iteration.
        chunk_size: poses refined together (bounds memory for large evaluation batches).
        rotation_length: metres per radian for an angle's error (a rotation's, or a
            look-at's aim): an angle θ weighs like the arc ``θ · rotation_length`` it
            sweeps that far from the joint (0.1 m, a hand's length: 1° ≈ 1.7 mm), so one
            floor (1 mm) makes every kind strict alike and an angle is met to 1 mrad. A
            look-at's tolerance is metres at its target, the angle ``tolerance /
            distance``. ``None``: the classic reading (an angle's floor is 1 mrad, so
            1 mrad weighs like 1 mm).
        never_worse: the answer is the last iterate in which no strict effector is
            further from its target than it was in the network's answer (or than
            ``done_error``, "met", whichever is larger) — so refinement can only improve
            each one.
        unreachable_error: after the iterations and the polish, a strict effector
            still further than this scaled error (2: 2 mm for a position) from its
            target cannot be met together with the others: the worst such one per pose
            is *demoted* to ``demoted_tolerance`` and the pose iterates again (another
            ``iterations``, then a polish), so the other strict effectors are met
            exactly and it gets as close as it can. ``math.inf`` turns demotion off.
        demoted_tolerance: the tolerance (metres) a demoted effector is refined with.
        demotion_rounds: how many times a pose's leftovers are judged (0: never; a pose
            with an effector already demoted, for certain or by a round, is not judged
            again: what is left then is slow, not out of reach).
        polish_prior_scale: a pose whose strict effectors are still not met after the
            iterations (and demotions) iterates once more with the prior this much
            weaker, so a strict effector is met even where the prior resisted it (short
            levers such as hip and thigh together). 1 turns it off.
        polish_limit: only strict effectors within this scaled error (10: 1 cm for a
            position) are polished; further ones are judged by ``unreachable_error``.
        restart_positions_first: a second try for a pose whose strict effectors are
            not all met and that has strict rotations or look-ats: from the network's
            answer with its strict angles off, then with them back; kept where it is
            closer and never worse (strict angles can hold a pose in a wrong basin).
        stage_iterations: the most iterations of one stage (the first, each polish,
            each demotion) out of a pose's budget. Only the poses that need a stage run
            it, so an easy request costs no more.
    """

    tolerance_floor: float = TOLERANCE_FLOOR
    rotation_prior_std: float = 0.2
    root_prior_std: float = 0.1
    robust_threshold: float = 3.0
    min_improvement: float = 1e-6
    done_error: float = 0.3
    converged_change: float = 1e-4
    initial_damping: float = 1e-2
    max_joint_step: float = 0.5
    max_root_step: float = 0.25
    chunk_size: int = 256
    rotation_length: Optional[float] = 0.1
    never_worse: bool = True
    unreachable_error: float = 2.0
    demoted_tolerance: float = 0.01
    demotion_rounds: int = 1
    polish_prior_scale: float = 0.01
    stage_iterations: int = 10
    polish_limit: float = 10.0
    restart_positions_first: bool = True

    @staticmethod
    def classic() -> "RefineSettings":
        """The refinement before the posing behaviour (grounding, strict effectors as
        constraints, never worse) was added: angles floored at 1 mrad,
        no never-worse rule, no demotion — for side-by-side evaluation."""
        return RefineSettings(rotation_length=None, never_worse=False, unreachable_error=math.inf,
                              polish_prior_scale=1.0, restart_positions_first=False)


_DEFAULT_SETTINGS = RefineSettings()
