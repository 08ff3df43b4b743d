"""Exact effectors: a few Levenberg–Marquardt iterations that land a network pose on them.

The network's pose is natural but only approximates its effectors (a few centimetres).
:func:`refine_pose` moves it the least amount needed to satisfy them, honouring each
effector's tolerance, and never changes a bone length (only rotations and the root
translation are unknowns).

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
  rotations). A look-at's tolerance is metres *at the target*, as in training (which
  moves the target by that much): it is read as the angle ``σ_i / d_i + σ_floor``,
  ``d_i`` the target's distance from its joint in the network's answer (fixed for the
  whole refinement, so the objective stays one function; the floor stays 1 mrad, so a
  strict look-at is unchanged). ``σ_floor`` =
  :data:`~protores.effectors.TOLERANCE_FLOOR` (1 mm / 1 mrad) is the training loss's own
  weight cap (``W = min(1/σ_floor, 1/σ)``): tolerance 0 is *strict* (weight 10⁶), a
  tolerance of 5 cm pulls about 2600 times less, and weight 0 (padding) is ignored.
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
diagonal scaling, a per-joint step clamp) and keeps it only if the cost went down (the
damping adapts per pose). The cost therefore never increases: unreachable targets
converge to the closest reachable pose (the chain straight towards the target) without
NaN. Only the chain of joints above each effector enters its Jacobian, so the work per
effector is small and the whole batch is a handful of array operations per iteration.
Each pose stops early once all its effectors are met (to 10 % of ``σ + σ_floor``,
0.1 mm when strict) or no step changes its objective any more; stopping per pose keeps a
batched answer identical to the same request solved alone, and each pose reports the
iterations it ran (``RefineReport.iterations``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np
import torch

from .effectors import LOOK_AT, POSITION, ROTATION, TOLERANCE_FLOOR, EffectorBatch

__all__ = [
    "RECOMMENDED_REFINE_ITERATIONS",
    "RefineSettings",
    "refine_pose",
    "refine_pose_with_report",
    "refine_pose_with_world",
    "RefineReport",
    "effector_errors",
]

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


class RefineReport(NamedTuple):
    """What :func:`refine_pose_with_report` returns besides the pose.

    ``initial_cost`` and ``final_cost`` are ``(B,)`` values of the objective (see the
    module docstring); ``accepted_steps`` ``(B,)`` counts iterations whose step was kept;
    ``iterations`` ``(B,)`` counts the iterations each pose ran (kept or not) before it
    stopped — at most the count asked for, fewer once its effectors are met.
    """

    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    initial_cost: torch.Tensor
    final_cost: torch.Tensor
    accepted_steps: torch.Tensor
    iterations: torch.Tensor


# --------------------------------------------------------------------- skeleton tables
class _SkeletonTables(NamedTuple):
    """Constant index tables derived from ``parents`` (cached per skeleton).

    Inside the solver joints are kept in *depth order* (root, then every joint of depth
    1, then 2, …) so each tree level is a contiguous slice and FK is one batched product
    per level.
    """

    order: np.ndarray  # (J,) joint at each depth-ordered slot
    slot_of_joint: np.ndarray  # (J,) depth-ordered slot of each joint
    level_bounds: List[Tuple[int, int]]  # per depth >= 1: its slice of slots
    level_parents: List[Union[slice, np.ndarray]]  # per depth >= 1: each joint's parent slot (a slice
    # where those are consecutive or all one slot: basic indexing is cheaper than fancy indexing)
    chains: np.ndarray  # (J, C) slots at or above each slot, padded with the slot itself
    chain_mask: np.ndarray  # (J, C) float64, 0 on padding
    chain_columns: np.ndarray  # (J, 3C + 4) parameter columns of each chain, the root's, then P (residual)


@lru_cache(maxsize=16)
def _skeleton_tables(parents: Tuple[int, ...]) -> _SkeletonTables:
    num_joints = len(parents)
    depth = [0] * num_joints
    for j in range(1, num_joints):
        depth[j] = depth[parents[j]] + 1
    order = sorted(range(num_joints), key=lambda j: (depth[j], j))
    slot = {joint: s for s, joint in enumerate(order)}
    bounds, level_parents = [], []
    start = 1
    for d in range(1, max(depth) + 1):
        members = [j for j in order if depth[j] == d]
        sources = [slot[parents[j]] for j in members]
        if all(p == sources[0] for p in sources):
            level_parents.append(slice(sources[0], sources[0] + 1))  # broadcast over the level
        elif sources == list(range(sources[0], sources[0] + len(sources))):
            level_parents.append(slice(sources[0], sources[0] + len(sources)))
        else:
            level_parents.append(np.array(sources, dtype=np.int64))
        bounds.append((start, start + len(members)))
        start += len(members)
    chain_length = max(depth) + 1
    chains = np.zeros((num_joints, chain_length), dtype=np.int64)
    chain_mask = np.zeros((num_joints, chain_length))
    for joint in range(num_joints):
        s, up, c = slot[joint], joint, 0
        while up >= 0:
            chains[s, c], chain_mask[s, c] = slot[up], 1.0
            up, c = parents[up], c + 1
        chains[s, c:] = s  # padding repeats the slot; its mask is 0
    num_params = 3 * num_joints + 3
    chain_columns = np.concatenate(((3 * chains[:, :, None] + np.arange(3)).reshape(num_joints, -1),
                                    np.broadcast_to(np.arange(3 * num_joints, num_params + 1), (num_joints, 4))),
                                   axis=1)
    return _SkeletonTables(np.array(order), np.array([slot[j] for j in range(num_joints)]),
                           bounds, level_parents, chains, chain_mask, chain_columns)


_CONSTANTS_CACHE: Dict[tuple, Tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _constants(tables: _SkeletonTables, offsets, settings: "RefineSettings"
               ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(offset_frames (J, 4, 4), prior precision (P,), step limits (J + 1, 1))``, cached
    by the offsets' values (read without conversion: a CPU tensor's numpy view is free)."""
    raw = offsets.detach().cpu().numpy() if torch.is_tensor(offsets) else np.asarray(offsets)
    key = (id(tables), raw.dtype.str, raw.shape, raw.tobytes(), settings)
    found = _CONSTANTS_CACHE.get(key)
    if found is None:
        offsets = np.asarray(raw, dtype=np.float64)
        num_joints = offsets.shape[0]
        offset_frames = np.zeros((num_joints, 4, 4))
        offset_frames[:, :3, 3] = offsets[tables.order]
        offset_frames[:, 3, 3] = 1.0
        prior = np.concatenate((np.full(3 * num_joints, 1.0 / settings.rotation_prior_std ** 2),
                                np.full(3, 1.0 / settings.root_prior_std ** 2)))
        limits = np.array([settings.max_joint_step] * num_joints + [settings.max_root_step])[:, None]
        if len(_CONSTANTS_CACHE) > 32:
            _CONSTANTS_CACHE.clear()
        found = _CONSTANTS_CACHE[key] = (offset_frames, prior, limits)
    return found


@lru_cache(maxsize=64)
def _batch_index(batch_size: int, num_effectors: int) -> np.ndarray:
    """``(B·N,)`` pose index of each flattened effector row (read-only, cached)."""
    index = np.repeat(np.arange(batch_size), num_effectors)
    index.flags.writeable = False
    return index


# --------------------------------------------------------------------- small pieces
# Maps axis-angle row vectors δ to their flattened cross-product matrices: skew(δ) = δ @ _SKEW.
_SKEW = np.array([
    [0, 0, 0, 0, 0, -1, 0, 1, 0],
    [0, 0, 1, 0, 0, 0, -1, 0, 0],
    [0, -1, 0, 1, 0, 0, 0, 0, 0],
], dtype=np.float64)
_EYE = np.eye(3)


def _skew(v: np.ndarray) -> np.ndarray:
    """``(..., 3)`` → ``(..., 3, 3)`` cross-product matrices ``S`` with ``S u = v × u``.

    For row vectors ``a × v = a @ S``, which is how the Jacobian below takes many cross
    products with one matrix product (far cheaper than ``np.cross`` at these sizes).
    """
    return (v @ _SKEW).reshape(v.shape + (3,))


def _unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` ``(K, 3)`` scaled to unit length (norms clamped at 1e-8, as
    :func:`protores.rotations.rotation_6d_to_matrix` does)."""
    return v / np.maximum(np.sqrt((v * v).sum(axis=1, keepdims=True)), 1e-8)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products ``a × b = a @ skew(b)`` of ``(K, 3)`` arrays (far cheaper
    than ``np.cross`` at this size)."""
    return (a[:, None, :] @ _skew(b))[:, 0]


def _rotation_6d_rows(d6: np.ndarray) -> np.ndarray:
    """:func:`protores.rotations.rotation_6d_to_matrix` of ``(K, 6)`` in float64 numpy,
    transposed: ``(K, 3, 3)`` whose rows are the matrix columns ``x, y, z`` (Gram–Schmidt:
    ``x = unit(a1)``, ``z = unit(x × a2)``, ``y = z × x``). Less than half the cost of
    the torch function at batch 1."""
    rows = np.empty((d6.shape[0], 3, 3))
    x = rows[:, 0] = _unit(d6[:, :3])
    z = rows[:, 2] = _unit(_cross_rows(x, d6[:, 3:]))
    rows[:, 1] = _cross_rows(z, x)
    return rows


def _exp(delta: np.ndarray) -> np.ndarray:
    """Rotation matrices ``exp(δ)`` ``(..., 3, 3)`` of axis-angle ``δ`` ``(..., 3)`` (Rodrigues).

    ``exp(δ) = I + (sin θ/θ) K + ((1 − cos θ)/θ²) K²`` with ``K = skew(δ)``;
    ``1 − cos θ`` is written ``2 sin²(θ/2)`` (no cancellation) and ``δ = 0`` gives
    exactly the identity.
    """
    theta = np.maximum(np.sqrt((delta * delta).sum(axis=-1)), 1e-12)[..., None, None]
    half = np.sin(0.5 * theta) / theta
    k = _skew(delta)
    return _EYE + (np.sin(theta) / theta) * k + (2.0 * half * half) * (k @ k)


def _forward_kinematics_3x4(local_rotations: np.ndarray, root_positions: np.ndarray,
                            offset_frames: np.ndarray, tables: _SkeletonTables) -> np.ndarray:
    """World transforms ``[G_j | p_j]`` ``(B, J, 3, 4)`` of a depth-ordered pose.

    Same result as :func:`protores.kinematics.forward_kinematics` (``G_j = G_parent ·
    [R_j | offset_j]``), restructured as one batched 3×4 · 4×4 product per tree level so
    an iteration costs a handful of array operations, not several per joint.
    ``offset_frames`` ``(J, 4, 4)`` is zero except ``[:3, 3] = offset`` and ``[3, 3] = 1``.
    """
    local = np.empty(local_rotations.shape[:2] + (4, 4))
    local[...] = offset_frames
    local[:, :, :3, :3] = local_rotations
    local[:, 0, :3, 3] = root_positions  # the root's frame is its world transform
    world = np.empty(local_rotations.shape[:2] + (3, 4))
    world[:, 0] = local[:, 0, :3]
    for (start, end), parent_slots in zip(tables.level_bounds, tables.level_parents):
        np.matmul(world[:, parent_slots], local[:, start:end], out=world[:, start:end])
    return world


# --------------------------------------------------------------------- the objective
class _Problem(NamedTuple):
    """Per-call arrays (float64, depth-ordered joints) for the ``K = B·N`` effector rows.

    Padding rows (weight 0) stay in place with zero weight, so pose ``b`` owns rows
    ``b·N … b·N + N − 1`` and sums over a pose are plain reshapes.
    """

    start_rotations: np.ndarray  # (B, J, 3, 3)
    start_root: np.ndarray  # (B, 3)
    offset_frames: np.ndarray  # (J, 4, 4)
    tables: _SkeletonTables
    prior_precision: np.ndarray  # (P,) 1/σ² per unknown
    step_limits: np.ndarray  # (J + 1, 1) largest step norm per joint (radians), then the root's (metres)
    effector_rows: np.ndarray  # (K,) row of the effector's joint in world.reshape(B·J, 3, 4)
    chain_rows: np.ndarray  # (K, C) rows of the joints at or above it (padded)
    chain_mask: np.ndarray  # (K, C, 1, 1)
    row_scale: np.ndarray  # (K, R) residual row weights (0 for rows of other kinds)
    kinds: Tuple[bool, bool, bool]  # which of the position / rotation / look-at blocks exist
    targets: np.ndarray  # (K, 3) position or look-at target
    rotation_targets: Optional[np.ndarray]  # (K, 3, 3) target columns as rows
    look_at_directions: Optional[np.ndarray]  # (K, 3, 1) unit, local frame
    root_rows: np.ndarray  # (K, R', 3) ∂r/∂t of the position and rotation rows
    normal_index: np.ndarray  # (K·(Q+1)²,) flat index into (B, P+1, P+1) of each [J | r]ᵀ[J | r] entry
    robust_threshold: float  # Huber threshold on each effector's scaled error


class _State(NamedTuple):
    """The objective at one pose (and, when asked, its Gauss–Newton model)."""

    x: np.ndarray  # (B, P) accumulated steps: the prior's measure of the distance moved
    local_rotations: np.ndarray  # (B, J, 3, 3) depth-ordered
    root_positions: np.ndarray  # (B, 3)
    world: np.ndarray  # (B, J, 3, 4) depth-ordered FK of the pose: [G_j | p_j]
    cost: np.ndarray  # (B,)
    worst: np.ndarray  # (B,) largest ρ² of the pose's effectors (its worst scaled error, squared)
    hessian: Optional[np.ndarray]  # (B, P, P) JᵀJ of the effector rows
    gradient: Optional[np.ndarray]  # (B, P) Jᵀr of the effector rows


def _numpy(t, dtype=np.float64) -> np.ndarray:
    """A CPU numpy copy-or-view of a tensor or array."""
    if torch.is_tensor(t):
        t = t.detach().cpu().numpy()
    return np.asarray(t, dtype=dtype)


class _Layout(NamedTuple):
    """What depends only on which joints carry which kinds of effector (cached: a drag
    session repeats one layout request after request)."""

    tables: _SkeletonTables
    kinds: Tuple[bool, bool, bool]  # which of the position / rotation / look-at blocks exist
    kind_rows: np.ndarray  # (K, R) 1 on the residual rows of the effector's own kind (×1/√2 for rotations)
    effector_rows: np.ndarray
    chain_rows: np.ndarray
    chain_mask: np.ndarray
    root_rows: np.ndarray
    normal_index: np.ndarray


_LAYOUT_CACHE: Dict[tuple, Optional[_Layout]] = {}


@lru_cache(maxsize=8)
def _row_patterns(kinds: Tuple[bool, bool, bool]) -> Tuple[np.ndarray, np.ndarray]:
    """Per effector kind, its residual-row weights ``(3, R)`` (1 on its own block, ×1/√2
    for rotations) and its root-translation rows ``(3, R', 3)`` (positions: I; rotations:
    0; look-at rows are added per evaluation), for the blocks ``kinds`` switches on."""
    widths = [w for w, present in zip((3, 9, 3), kinds) if present]
    patterns = np.zeros((3, sum(widths)))
    roots = np.zeros((3, sum(widths) - (3 if kinds[2] else 0), 3))  # look-at rows come per evaluation
    start = 0
    for kind, width, scale in ((POSITION, 3, 1.0), (ROTATION, 9, 1.0 / math.sqrt(2.0)), (LOOK_AT, 3, 1.0)):
        if not kinds[kind]:
            continue
        patterns[kind, start:start + width] = scale
        if kind == POSITION:
            roots[kind, start:start + 3] = _EYE
        start += width
    return patterns, roots


def _layout(parents: Tuple[int, ...], batch_size: int, joint_ids: np.ndarray, types: np.ndarray,
            real: np.ndarray) -> Optional[_Layout]:
    """The effector layout of a batch (``None`` when no effector is real)."""
    key = (parents, batch_size, joint_ids.tobytes(), types.tobytes(), real.tobytes())
    if key in _LAYOUT_CACHE:
        return _LAYOUT_CACHE[key]
    tables = _skeleton_tables(parents)
    num_joints = len(parents)
    k = joint_ids.shape[0]
    counts = np.bincount(types[real], minlength=3)
    kinds = (bool(counts[POSITION]), bool(counts[ROTATION]), bool(counts[LOOK_AT]))
    layout = None
    if any(kinds):
        patterns, roots = _row_patterns(kinds)
        batch_index = _batch_index(batch_size, k // batch_size)
        joint_slot = tables.slot_of_joint[joint_ids]
        # Columns of [J | r] in the pose's (P + 1)-square normal matrix; the last one is r.
        columns = tables.chain_columns[joint_slot]  # (K, Q + 1)
        side = 3 * num_joints + 4
        normal_index = ((batch_index * side)[:, None] + columns)[:, :, None] * side + columns[:, None, :]
        flat_base = batch_index * num_joints
        layout = _Layout(
            tables=tables,
            kinds=kinds,
            kind_rows=patterns[types] * real[:, None],
            effector_rows=flat_base + joint_slot,
            chain_rows=flat_base[:, None] + tables.chains[joint_slot],
            chain_mask=tables.chain_mask[joint_slot][..., None, None],
            root_rows=roots[types],
            normal_index=normal_index.reshape(-1),
        )
    if len(_LAYOUT_CACHE) > 256:
        _LAYOUT_CACHE.clear()
    _LAYOUT_CACHE[key] = layout
    return layout


def _make_problem(local_rotations: np.ndarray, root_positions: np.ndarray, effectors: EffectorBatch, offsets,
                  parents: Sequence[int], settings: RefineSettings) -> Optional[_Problem]:
    """Weights, targets and index tables of the effector rows; ``None`` if none is real."""
    parents = tuple(int(p) for p in parents)
    k = effectors.joint_ids.shape[0] * effectors.joint_ids.shape[1]
    # Each field straight to numpy (a CPU tensor's view is free; stacking them in torch first costs more).
    joint_ids = _numpy(effectors.joint_ids, np.int64).reshape(k)
    types = _numpy(effectors.types, np.int64).reshape(k)
    data = _numpy(effectors.data).reshape(k, 6)
    tolerances = _numpy(effectors.tolerances).reshape(k)
    weights = _numpy(effectors.weights).reshape(k)
    layout = _layout(parents, local_rotations.shape[0], joint_ids, types, weights > 0)
    if layout is None:
        return None
    tables = layout.tables
    offset_frames, prior, limits = _constants(tables, offsets, settings)
    start_rotations = local_rotations[:, tables.order]
    scale = np.sqrt(np.maximum(weights, 0.0)) / (np.maximum(tolerances, 0.0) + settings.tolerance_floor)
    row_scale = layout.kind_rows * scale[:, None]
    rotation_targets = directions = None
    if layout.kinds[1]:
        rotation_targets = _rotation_6d_rows(data)
    if layout.kinds[2]:
        norm = np.sqrt((data[:, 3:] ** 2).sum(axis=1))
        # A look-at tolerance is metres at the target: as an angle, divided by its distance
        # (the floor stays an angle, so a strict look-at is what it always was).
        distance = np.ones(k)
        if (tolerances > 0).any():
            distance = _look_at_distances(start_rotations, root_positions, offset_frames, tables,
                                          layout.effector_rows, data[:, :3])
        look_scale = np.sqrt(np.maximum(weights, 0.0)) / (np.maximum(tolerances, 0.0) / distance
                                                          + settings.tolerance_floor)
        row_scale[:, -3:] = layout.kind_rows[:, -3:] * (look_scale * (norm > 1e-9))[:, None]  # no direction: ignored
        directions = (data[:, 3:] / np.maximum(norm, 1e-9)[:, None])[..., None]
    return _Problem(
        start_rotations=start_rotations,
        start_root=root_positions,
        offset_frames=offset_frames,
        tables=tables,
        prior_precision=prior,
        step_limits=limits,
        effector_rows=layout.effector_rows,
        chain_rows=layout.chain_rows,
        chain_mask=layout.chain_mask,
        row_scale=row_scale,
        kinds=layout.kinds,
        targets=data[:, :3],
        rotation_targets=rotation_targets,
        look_at_directions=directions,
        root_rows=layout.root_rows,
        normal_index=layout.normal_index,
        robust_threshold=float(settings.robust_threshold),
    )


def _look_at_distances(start_rotations: np.ndarray, start_root: np.ndarray, offset_frames, tables,
                       effector_rows: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """``(K,)`` each effector row's target distance from its joint in the start pose
    (metres, at least 0.1 mm: a target on its joint has no direction anyway)."""
    world = _forward_kinematics_3x4(start_rotations, start_root, offset_frames, tables)
    points = world.reshape(-1, 3, 4)[effector_rows][:, :, 3]
    return np.maximum(np.sqrt(((targets - points) ** 2).sum(axis=1)), 1e-4)


def _evaluate(problem: _Problem, x: np.ndarray, local: np.ndarray, root: np.ndarray,
              with_model: bool) -> _State:
    """Cost of the pose ``(local, root)`` reached by steps ``x``; with ``with_model`` also
    ``JᵀJ`` and ``Jᵀr`` of the effector rows with respect to a further step.

    Residual rows per effector: ``[position (3)] [rotation (9)] [look-at (3)]`` — only the
    blocks of kinds present in the batch, weighted 0 for effectors of another kind.
    """
    b, num_joints = local.shape[:2]
    num_params = x.shape[1]
    world = _forward_kinematics_3x4(local, root, problem.offset_frames, problem.tables)  # (B, J, 3, 4)
    flat_world = world.reshape(b * num_joints, 3, 4)
    transform = flat_world[problem.effector_rows]  # (K, 3, 4)
    point, rotation = transform[:, :, 3], transform[:, :, :3]
    has_position, has_rotation, has_look_at = problem.kinds
    residuals = []
    if has_position:
        residuals.append(point - problem.targets)
    if has_rotation:
        columns = rotation.transpose(0, 2, 1)  # (K, 3 column, 3 xyz)
        residuals.append((columns - problem.rotation_targets).reshape(-1, 9))
    if has_look_at:
        aim = (rotation @ problem.look_at_directions)[..., 0]
        to_target = problem.targets - point
        distance = np.maximum(np.sqrt((to_target * to_target).sum(axis=1, keepdims=True)), 1e-4)  # on the joint: no aim
        view = to_target / distance
        residuals.append(aim - view)
    raw = residuals[0] if len(residuals) == 1 else np.concatenate(residuals, axis=1)
    residual = raw * problem.row_scale
    # Huber on each effector's scaled error ρ: ρ² up to the threshold k, then 2kρ − k².
    # With m = max(ρ, k) that is ρ²·k/m + k·(m − k), and its Gauss–Newton (IRLS) row
    # weight is sqrt(k/m): 1 inside the threshold.
    squared = (residual * residual).sum(axis=1)  # (K,) ρ²
    worst = squared.reshape(b, -1).max(axis=1)
    threshold = problem.robust_threshold
    ratio = None  # None: every effector is inside the threshold (the usual case near the end)
    effector_cost = squared
    if worst.max() > threshold * threshold:
        clipped = np.maximum(np.sqrt(squared), threshold)
        ratio = threshold / clipped
        effector_cost = squared * ratio + threshold * (clipped - threshold)
    cost = (x * x) @ problem.prior_precision + effector_cost.reshape(b, -1).sum(axis=1)
    if not with_model:
        return _State(x, local, root, world, cost, worst, None, None)

    # A step Δ_j turns joint j by R_j ← R_j exp(Δ_j): about the world axes = columns of G_j.
    chain = flat_world[problem.chain_rows]  # (K, C, 3, 4)
    # World axes of the chain's joints, zero on its padding (so is everything built from them).
    chain_axes = chain[..., :3].transpose(0, 1, 3, 2) * problem.chain_mask  # (K, C, 3 axis, 3 xyz)
    k, chain_length = chain_axes.shape[:2]
    flat_axes = chain_axes.reshape(k, 3 * chain_length, 3)  # rows: (joint of the chain, axis)
    lever = point[:, None, :] - chain[..., 3]  # (K, C, 3)
    # ∂p_e/∂Δ_(j,i) = a_(j,i) × (p_e − p_j) for j at or above e (zero for j = e).
    d_point = (chain_axes @ _skew(lever)).reshape(k, 3 * chain_length, 3)
    # Blocks as (K, 3C, R): a row per (chain joint, axis), a column per residual row.
    blocks, root_rows = [], problem.root_rows
    if has_position:
        blocks.append(d_point)
    # The rotation and aim blocks are cross products of each axis with per-effector
    # vectors: one (3C × 3) · (3 × 3n) product per effector gives them all.
    crossed = []
    if has_rotation:
        # ∂c_k/∂Δ_(j,i) = a_(j,i) × c_k, for j at or above e (e included): [S(c_0) S(c_1) S(c_2)].
        crossed.append(_skew(columns).transpose(0, 2, 1, 3).reshape(k, 3, 9))
    if has_look_at:
        crossed.append(_skew(aim))
    if crossed:
        products = flat_axes @ (crossed[0] if len(crossed) == 1 else np.concatenate(crossed, axis=2))
        if has_rotation:
            blocks.append(products[..., :9])
        if has_look_at:
            # r = aim − v with v = (q − p_e)/ρ: ∂aim = a × aim and ∂v = −(I − v vᵀ) ∂p_e / ρ.
            projector = (_EYE - view[:, :, None] * view[:, None, :]) / distance[..., None]
            blocks.append(products[..., -3:] + d_point @ projector)  # the projector is symmetric
            root_rows = np.concatenate((root_rows, projector), axis=1)
    angles = (blocks[0] if len(blocks) == 1 else np.concatenate(blocks, axis=-1)).transpose(0, 2, 1)
    # One product gives JᵀJ and Jᵀr: [J | r]ᵀ [J | r], summed into (B, P + 1, P + 1).
    augmented = np.concatenate((angles, root_rows, raw[..., None]), axis=-1)
    augmented *= (problem.row_scale if ratio is None else problem.row_scale * np.sqrt(ratio)[:, None])[..., None]
    side = num_params + 1
    normal = np.bincount(problem.normal_index, (augmented.transpose(0, 2, 1) @ augmented).reshape(-1),
                         minlength=b * side * side).reshape(b, side, side)
    return _State(x, local, root, world, cost, worst, normal[:, :num_params, :num_params],
                  normal[:, :num_params, num_params])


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


# --------------------------------------------------------------------- public API
def _refine_arrays(local_rotations: torch.Tensor, root_positions: torch.Tensor, effectors: EffectorBatch,
                   offsets, parents: Sequence[int], iterations: int, settings: Optional[RefineSettings]):
    """Checks, then :func:`_refine_chunk` over chunks; numpy results (see there)."""
    settings = settings or _DEFAULT_SETTINGS
    if local_rotations.dim() != 4 or local_rotations.shape[-2:] != (3, 3):
        raise ValueError(f"local_rotations must be (B, J, 3, 3), got {tuple(local_rotations.shape)}")
    b = local_rotations.shape[0]
    if tuple(root_positions.shape) != (b, 3):
        raise ValueError(f"root_positions must be (B, 3), got {tuple(root_positions.shape)}")
    if len(parents) != local_rotations.shape[1]:
        raise ValueError(f"{len(parents)} parents for {local_rotations.shape[1]} joints")
    if effectors.batch_size != b:
        raise ValueError(f"{effectors.batch_size} effector sets for {b} poses")
    iterations = max(0, int(iterations))
    local, root = _numpy(local_rotations), _numpy(root_positions)
    if b <= settings.chunk_size:
        return _refine_chunk(local, root, effectors, offsets, parents, iterations, settings)
    parts = []
    for start in range(0, b, settings.chunk_size):
        end = min(b, start + settings.chunk_size)
        chunk_effectors = EffectorBatch(*(getattr(effectors, name)[start:end] for name in
                                          ("joint_ids", "types", "data", "tolerances", "weights")))
        parts.append(_refine_chunk(local[start:end], root[start:end], chunk_effectors, offsets, parents,
                                   iterations, settings))
    worlds = [part[6] if part[6] is not None else _world_of(part[0], part[1], offsets, parents) for part in parts]
    return tuple(np.concatenate(field_parts) for field_parts in zip(*[part[:6] for part in parts])) + (
        np.concatenate(worlds),)


def _world_of(local: np.ndarray, root: np.ndarray, offsets, parents) -> np.ndarray:
    """``(B, J, 3, 4)`` FK of a pose in joint order (for chunks refinement left alone)."""
    tables = _skeleton_tables(tuple(int(p) for p in parents))
    offset_frames, _, _ = _constants(tables, offsets, _DEFAULT_SETTINGS)
    world = _forward_kinematics_3x4(local[:, tables.order], root, offset_frames, tables)
    return world[:, tables.slot_of_joint]


def _as_like(array: np.ndarray, like: torch.Tensor) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(array)).to(device=like.device, dtype=like.dtype)


def refine_pose_with_report(local_rotations: torch.Tensor, root_positions: torch.Tensor,
                            effectors: EffectorBatch, offsets, parents: Sequence[int],
                            iterations: int = RECOMMENDED_REFINE_ITERATIONS,
                            settings: Optional[RefineSettings] = None) -> RefineReport:
    """:func:`refine_pose`, also returning the objective before and after (float64) and
    the iterations each pose ran."""
    if local_rotations.shape[0] == 0:
        empty = torch.zeros(0, dtype=torch.float64)
        return RefineReport(local_rotations, root_positions, empty, empty, empty.long(), empty.long())
    local, root, initial, final, accepted, ran, _ = _refine_arrays(local_rotations, root_positions, effectors,
                                                                 offsets, parents, iterations, settings)
    return RefineReport(_as_like(local, local_rotations), _as_like(root, root_positions),
                        torch.from_numpy(np.asarray(initial)), torch.from_numpy(np.asarray(final)),
                        torch.from_numpy(np.asarray(accepted)), torch.from_numpy(np.asarray(ran)))


def refine_pose_with_world(local_rotations: torch.Tensor, root_positions: torch.Tensor,
                           effectors: EffectorBatch, offsets, parents: Sequence[int],
                           iterations: int = RECOMMENDED_REFINE_ITERATIONS,
                           settings: Optional[RefineSettings] = None
                           ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`refine_pose` plus the FK of its answer, which refinement computed anyway.

    Returns ``(local_rotations (B, J, 3, 3), root_positions (B, 3), global_rotations
    (B, J, 3, 3), global_positions (B, J, 3), iterations (B,))`` in the input's dtype and
    device — the pose parts the same as :func:`protores.kinematics.forward_kinematics` of
    the refined pose (computed in float64), so a caller need not run FK again;
    ``iterations`` (int64, CPU) what each pose ran (see :class:`RefineReport`).
    """
    if local_rotations.shape[0] == 0:
        empty = local_rotations.new_zeros(local_rotations.shape)
        return (local_rotations.clone(), root_positions.clone(), empty, empty[..., 0],
                torch.zeros(0, dtype=torch.int64))
    local, root, _, _, _, ran, world = _refine_arrays(local_rotations, root_positions, effectors, offsets, parents,
                                                      iterations, settings)
    if world is None:
        world = _world_of(local, root, offsets, parents)
    return (_as_like(local, local_rotations), _as_like(root, root_positions),
            _as_like(world[..., :3], local_rotations), _as_like(world[..., 3], root_positions),
            torch.from_numpy(np.asarray(ran, dtype=np.int64)))


def refine_pose(local_rotations: torch.Tensor, root_positions: torch.Tensor, effectors: EffectorBatch,
                offsets, parents: Sequence[int], iterations: int = RECOMMENDED_REFINE_ITERATIONS,
                settings: Optional[RefineSettings] = None) -> Tuple[torch.Tensor, torch.Tensor]:
    """Move a pose the least amount needed to meet its effectors (see the module docstring).

    Args:
        local_rotations: ``(B, J, 3, 3)`` the network's local rotations (root: world).
        root_positions: ``(B, 3)`` metres.
        effectors: the request's :class:`~protores.effectors.EffectorBatch` (``B`` sets);
            tolerance 0 = strict, larger = pulls less (metres; radians for a rotation;
            metres at the target for a look-at), weight 0 = ignored.
        offsets: ``(J, 3)`` rest offsets in metres (tensor or array).
        parents: ``J`` parent indices, topological, ``parents[0] == -1``.
        iterations: ``refine_iterations``, at most this many Levenberg–Marquardt iterations (fewer once every
            effector is met, see ``RefineSettings.done_error``; 0 returns the input).
        settings: :class:`RefineSettings` (``None``: the documented defaults).

    Returns:
        ``(local_rotations (B, J, 3, 3), root_positions (B, 3))`` in the input's dtype and
        device; bone lengths are unchanged by construction and the cost never increases.
    """
    if local_rotations.shape[0] == 0 or int(iterations) <= 0:
        return local_rotations.clone(), root_positions.clone()
    local, root = _refine_arrays(local_rotations, root_positions, effectors, offsets, parents, iterations,
                                 settings)[:2]
    return _as_like(local, local_rotations), _as_like(root, root_positions)


def effector_errors(global_rotations: torch.Tensor, global_positions: torch.Tensor,
                    effectors: EffectorBatch) -> torch.Tensor:
    """``(B, N)`` per-effector error of a solved pose: metres or radians, NaN for padding.

    Position effectors: distance to the target (metres). Rotation: geodesic angle to the
    target (radians). Look-at: angle between the aim ``G_e d`` and the direction to the
    target (radians). ``global_rotations (B, J, 3, 3)``, ``global_positions (B, J, 3)``.
    """
    dtype = torch.float64
    b = global_positions.shape[0]
    index = torch.arange(b, device=global_positions.device).unsqueeze(1)
    rotations = global_rotations.to(dtype)[index, effectors.joint_ids]
    positions = global_positions.to(dtype)[index, effectors.joint_ids]
    data = effectors.data.to(dtype)
    position_error = (positions - data[..., :3]).norm(dim=-1)
    targets = effectors.rotation_matrices.to(dtype)
    relative = targets.transpose(-1, -2) @ rotations
    cos = ((relative[..., 0, 0] + relative[..., 1, 1] + relative[..., 2, 2] - 1.0) / 2.0).clamp(-1.0, 1.0)
    rotation_error = torch.acos(cos)
    direction = data[..., 3:] / data[..., 3:].norm(dim=-1, keepdim=True).clamp_min(1e-12)
    aim = (rotations @ direction[..., None]).squeeze(-1)
    to_target = data[..., :3] - positions
    to_target = to_target / to_target.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    look_error = torch.acos((aim * to_target).sum(-1).clamp(-1.0, 1.0))
    types = effectors.types
    error = torch.where(types == POSITION, position_error,
                        torch.where(types == ROTATION, rotation_error, look_error))
    return torch.where(effectors.weights > 0, error, torch.full_like(error, float("nan")))
