"""Refinement's settings: the iteration count and the knobs of the objective."""
from __future__ import annotations

from dataclasses import dataclass

from ..effectors import TOLERANCE_FLOOR

__all__ = ["RECOMMENDED_REFINE_ITERATIONS", "RefineSettings"]

# Chosen by measurement (benchmarks/bench_refine.py; README "Exact effectors"): the
# smallest count that lands strict positional effectors within 1 mm at p95 on the CMU
# five-point, random and look-at benchmark files from the shipped model's answers. Iterations stop earlier once every
# effector is met. Each one costs about 0.4–0.6 ms at batch 1 on the project's CPU.
# It is what to ask for when effectors must be exact; the server's default for requests
# that leave ``refine_iterations`` at 0 is a separate setting (off unless configured:
# ``protores.service.server.SERVE_DEFAULT_REFINE_ITERATIONS``).
RECOMMENDED_REFINE_ITERATIONS = 5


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
            below this (``0.1``: 0.1 mm for a strict position, 0.1 mrad for a rotation).
        converged_change: a pose also stops once a step changes its objective by less
            than this fraction (its optimum is reached).
        initial_damping: Marquardt's ``λ`` at the first iteration (``1e-2``: measured to
            converge fastest from the network's answers, ``benchmarks/bench_refine.py``).
        max_joint_step: radians; the largest rotation change of one joint per iteration.
        max_root_step: metres; the largest root move per iteration.
        chunk_size: poses refined together (bounds memory for large evaluation batches).
    """

    tolerance_floor: float = TOLERANCE_FLOOR
    rotation_prior_std: float = 0.2
    root_prior_std: float = 0.1
    robust_threshold: float = 3.0
    min_improvement: float = 1e-6
    done_error: float = 0.1
    converged_change: float = 1e-4
    initial_damping: float = 1e-2
    max_joint_step: float = 0.5
    max_root_step: float = 0.25
    chunk_size: int = 256


_DEFAULT_SETTINGS = RefineSettings()
