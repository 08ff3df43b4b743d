"""The objective: effector residuals, the prior and the robust tail, with its Gauss–Newton
model (the analytic Jacobian). See the package docstring for the maths."""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Dict, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import torch

from ..effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch
from .geometry import _EYE, _forward_kinematics_3x4, _rotation_6d_rows, _skew
from .settings import RefineSettings
from .tables import _batch_index, _constants, _skeleton_tables, _SkeletonTables


class _Problem(NamedTuple):
    """Per-call arrays (float64, depth-ordered joints) for the ``K = B·N`` effector rows.

    Padding rows (weight 0) stay in place with zero weight, so pose ``b`` owns rows
    ``b·N … b·N + N − 1`` and sums over a pose are plain reshapes.
    """

    start_rotations: np.ndarray  # (B, J, 3, 3)
    start_root: np.ndarray  # (B, 3)
    offset_frames: np.ndarray  # (J, 4, 4)
    tables: _SkeletonTables
    prior_precision: np.ndarray  # (P,) or (B, P) 1/σ² per unknown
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
    strict: np.ndarray  # (B, N) bool: real effectors with tolerance 0


class _State(NamedTuple):
    """The objective at one pose (and, when asked, its Gauss–Newton model)."""

    x: np.ndarray  # (B, P) accumulated steps: the prior's measure of the distance moved
    local_rotations: np.ndarray  # (B, J, 3, 3) depth-ordered
    root_positions: np.ndarray  # (B, 3)
    world: np.ndarray  # (B, J, 3, 4) depth-ordered FK of the pose: [G_j | p_j]
    cost: np.ndarray  # (B,)
    worst: np.ndarray  # (B,) largest ρ² of the pose's effectors (its worst scaled error, squared)
    effector_squared: np.ndarray  # (B, N) each effector's ρ² (0 for padding)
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
    tolerances = np.maximum(tolerances, 0.0)
    root_weight = np.sqrt(np.maximum(weights, 0.0))
    scale = root_weight / (tolerances + settings.tolerance_floor)
    if settings.rotation_length is not None and layout.kinds[1]:
        # An angle θ weighs like the move θ·L of a point L from the joint: the rotation
        # tolerance (radians) becomes σ·L metres and the floor stays 1 mm.
        rotation = types == ROTATION
        scale[rotation] = root_weight[rotation] / (tolerances[rotation]
                                                    + settings.tolerance_floor / settings.rotation_length)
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
        if settings.rotation_length is not None:
            # The aiming angle weighs like a rotation's (its arc at rotation_length); the
            # tolerance, metres at the target, is the angle σ/d; the floor is 1 mm of arc.
            look_scale = root_weight / (tolerances / distance + settings.tolerance_floor / settings.rotation_length)
        else:  # classic: the floor is an angle (1 mrad), the tolerance is read as σ/d
            look_scale = root_weight / (tolerances / distance + settings.tolerance_floor)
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
        strict=((tolerances == 0) & (weights > 0)).reshape(effectors.joint_ids.shape[0], -1),
    )


def _scaled_rows(problem: _Problem, which: np.ndarray, factor: float) -> _Problem:
    """``problem`` with the residuals of the effectors marked in ``which`` ``(B, N)``
    multiplied by ``factor`` (their ρ scales by it, their cost by its square): demoting,
    restoring, weakening or silencing them."""
    row_scale = problem.row_scale * np.where(which.reshape(-1), factor, 1.0)[:, None]
    return problem._replace(row_scale=row_scale)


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
    effector_squared = squared.reshape(b, -1)
    worst = effector_squared.max(axis=1)
    threshold = problem.robust_threshold
    ratio = None  # None: every effector is inside the threshold (the usual case near the end)
    effector_cost = squared
    if worst.max() > threshold * threshold:
        clipped = np.maximum(np.sqrt(squared), threshold)
        ratio = threshold / clipped
        effector_cost = squared * ratio + threshold * (clipped - threshold)
    cost = ((x * x) * problem.prior_precision).sum(axis=1) + effector_cost.reshape(b, -1).sum(axis=1)
    if not with_model:
        return _State(x, local, root, world, cost, worst, effector_squared, None, None)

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
    return _State(x, local, root, world, cost, worst, effector_squared, normal[:, :num_params, :num_params],
                  normal[:, :num_params, num_params])
