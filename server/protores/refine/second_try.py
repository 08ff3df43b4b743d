"""A second try for poses a strict angle held in a wrong basin (:func:`_refine_rescued`),
and the FK of a pose refinement left alone (:func:`_world_of`)."""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

import numpy as np
import torch

from ..effectors import POSITION, EffectorBatch
from .geometry import _forward_kinematics_3x4
from .objective import _evaluate, _make_problem, _numpy
from .settings import _DEFAULT_SETTINGS, RefineSettings
from .stages import _ChunkResult, _refine_chunk
from .tables import _constants, _skeleton_tables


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
                    certain: Optional[np.ndarray] = None) -> _ChunkResult:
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
    The result's ``strict_worst`` is None.
    """
    first = _refine_chunk(local_rotations, root_positions, effectors, offsets, parents, iterations, settings, certain)
    strict_worst, first = first.strict_worst, first._replace(strict_worst=None)
    if not settings.restart_positions_first or iterations <= 0:
        return first
    done = settings.done_error ** 2
    demoted = first.demoted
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
        worst[unknown] = _strict_squared(first.local_rotations[rows], first.root_positions[rows],
                                         effectors.rows(torch.from_numpy(rows)), offsets, parents, settings).max(axis=1)
    off = worst > done
    retry, worst = candidates[off], worst[off]
    if retry.size == 0:
        return first
    subset = effectors.rows(torch.from_numpy(retry))
    positions_only = replace(subset, weights=torch.where(torch.from_numpy(angular[retry]),
                                                         torch.zeros_like(subset.weights), subset.weights))
    shaped = _refine_chunk(local_rotations[retry], root_positions[retry], positions_only, offsets, parents,
                           iterations, settings)
    second = _refine_chunk(shaped.local_rotations, shaped.root_positions, subset, offsets, parents, iterations,
                           settings)
    start_squared = _strict_squared(local_rotations[retry], root_positions[retry], subset, offsets, parents, settings)
    second_squared = _strict_squared(second.local_rotations, second.root_positions, subset, offsets, parents,
                                     settings)
    within = (second_squared <= np.maximum(start_squared, done) * (1.0 + 1e-9)).all(axis=1)
    better = within & (second_squared.max(axis=1) < worst) & ~second.demoted.any(axis=1)
    if not better.any():
        return first
    take = retry[better]
    local, root = first.local_rotations.copy(), first.root_positions.copy()
    final, accepted, ran = first.final_cost.copy(), first.accepted_steps.copy(), first.iterations.copy()
    world = (_world_of(first.local_rotations, first.root_positions, offsets, parents) if first.world is None
             else first.world.copy())
    second_world = second.world
    if second_world is None:
        second_world = _world_of(second.local_rotations, second.root_positions, offsets, parents)
    local[take] = second.local_rotations[better]
    root[take] = second.root_positions[better]
    world[take] = second_world[better]
    final[take] = second.final_cost[better]
    accepted[take] += shaped.accepted_steps[better] + second.accepted_steps[better]
    ran[take] += shaped.iterations[better] + second.iterations[better]
    return first._replace(local_rotations=local, root_positions=root, final_cost=final, accepted_steps=accepted,
                          iterations=ran, world=world)


def _world_of(local: np.ndarray, root: np.ndarray, offsets, parents) -> np.ndarray:
    """``(B, J, 3, 4)`` FK of a pose in joint order (for poses refinement left alone)."""
    tables = _skeleton_tables(tuple(int(p) for p in parents))
    offset_frames, _, _ = _constants(tables, offsets, _DEFAULT_SETTINGS)
    return _forward_kinematics_3x4(local[:, tables.order], root, offset_frames, tables)[:, tables.slot_of_joint]
