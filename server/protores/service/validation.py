"""Checking a wire ``SolveRequest`` and turning it into one :class:`EffectorBatch` row.

Every rule raises :class:`RequestError` with a message that names the effector and the
field (``"effectors[3].rotation: zero quaternion"``); the servicer answers it with
``INVALID_ARGUMENT``. What passes is safe to hand to the solver: finite numbers within
:data:`MAX_COORDINATE`, unit quaternions and directions, known joints, non-negative
tolerances and weights, and at least one effector with a positive weight. Weights are
made relative (divided by the request's largest), so only their ratios matter. The batch
is marked ``validated`` so the solver does not check it a second time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
import torch

from ..effectors import LOOK_AT, ROTATION, EffectorBatch
from ..wire import WIRE_TO_KIND

__all__ = ["RequestError", "ValidRequest", "validate_request", "MAX_COORDINATE",
           "MAX_REFINE_ITERATIONS", "WIRE_TO_KIND", "quaternion_to_6d"]

# Largest accepted |coordinate| in metres (and |tolerance|): far beyond any pose, small
# enough that float32 arithmetic in the network cannot overflow.
MAX_COORDINATE = 1.0e4
# Largest accepted refinement request; bounds the work one call can demand.
MAX_REFINE_ITERATIONS = 1000
# Below this norm a quaternion or look-at direction counts as zero.
_MIN_NORM = 1e-6


class RequestError(ValueError):
    """A request the server refuses; the message names the effector and field."""


@dataclass
class ValidRequest:
    """A checked request: one padded-free :class:`EffectorBatch` row plus its options.

    ``refine_iterations`` is the wire value (0 = server default, -1 = off, N > 0).
    """

    sequence: int
    batch: EffectorBatch
    return_global: bool
    refine_iterations: int
    free_feet: bool = False
    current_pose: Optional[Tuple[np.ndarray, np.ndarray]] = None  # (J, 4) xyzw, (3,) metres


def _finite_vector(values: Sequence[float], effector: str, name: str,
                   limit: float = MAX_COORDINATE) -> None:
    """Check ``effector.name`` (e.g. ``effectors[2]``, ``target_position``) is finite and
    within ``limit``; the message names the axis of a vector."""
    for value in values:
        # One comparison covers NaN (always False), +-inf and out-of-range values.
        if not -limit <= value <= limit:
            break
    else:
        return
    # Found one: name it; a single value (tolerance, weight) has no axis.
    for axis, value in zip("xyzw" if len(values) > 1 else ("",), values):
        where = f"{effector}.{name}" + (f".{axis}" if axis else "")
        if not math.isfinite(value):
            raise RequestError(f"{where}: {value} is not a finite number")
        if abs(value) > limit:
            raise RequestError(f"{where}: {value:g} is out of range (|value| <= {limit:g})")


def _vec3(message) -> tuple:
    return (message.x, message.y, message.z)


def _quat(message) -> tuple:
    return (message.x, message.y, message.z, message.w)


def quaternion_to_6d(x: float, y: float, z: float, w: float) -> tuple:
    """The 6D row (first two matrix columns) of the unit quaternion ``(x, y, z, w)``.

    Scalar arithmetic, the same formula as :func:`protores.rotations.quaternion_to_matrix`
    (a test holds them equal); per-request torch calls would cost more than the solve's
    bookkeeping.
    """
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (
        1 - 2 * (yy + zz), 2 * (xy + wz), 2 * (xz - wy),  # column 0
        2 * (xy - wz), 1 - 2 * (xx + zz), 2 * (yz + wx),  # column 1
    )


def _unit(values: Sequence[float], effector: str, name: str, what: str) -> tuple:
    norm = math.sqrt(sum(v * v for v in values))
    if norm < _MIN_NORM:
        raise RequestError(f"{effector}.{name}: zero {what}")
    return tuple(v / norm for v in values)


def _joint_index(effector, field: str, joint_index: Dict[str, int], num_joints: int) -> int:
    which = effector.WhichOneof("joint")
    if which == "joint_index":
        index = int(effector.joint_index)
        if index >= num_joints:
            raise RequestError(
                f"{field}.joint_index: {index} is out of range (the skeleton has {num_joints} "
                f"joints, 0..{num_joints - 1})"
            )
        return index
    if which == "joint_name":
        try:
            return joint_index[effector.joint_name]
        except KeyError:
            name = effector.joint_name if len(effector.joint_name) <= 64 else effector.joint_name[:64] + "..."
            raise RequestError(f"{field}.joint_name: unknown joint {name!r}") from None
    raise RequestError(f"{field}.joint: set joint_index or joint_name")


def validate_request(request, joint_index: Dict[str, int], max_effectors: int) -> ValidRequest:
    """Check ``request`` (a ``protores.v1.SolveRequest``) against a skeleton.

    Args:
        request: the wire message.
        joint_index: joint name -> index of the served skeleton.
        max_effectors: the most effectors one request may carry.

    Returns:
        A :class:`ValidRequest` whose batch has ``B = 1`` and ``N`` = the effector count.

    Raises:
        RequestError: naming the first bad effector and field.
    """
    effectors = request.effectors
    count = len(effectors)
    if count == 0:
        raise RequestError("effectors: empty; a request needs at least one effector")
    if count > max_effectors:
        raise RequestError(f"effectors: {count} effectors; the limit is {max_effectors}")
    options = request.options
    refine = int(options.refine_iterations)
    if refine < -1:
        raise RequestError(f"options.refine_iterations: {refine}; use -1 (off), 0 (server default) or N > 0")
    if refine > MAX_REFINE_ITERATIONS:
        raise RequestError(f"options.refine_iterations: {refine}; the limit is {MAX_REFINE_ITERATIONS}")

    num_joints = len(joint_index)
    # Plain lists, two arrays at the end: per-element numpy or torch writes would cost
    # more than the checks themselves.
    joint_ids, kinds, rows, tolerances, weights = [], [], [], [], []
    zero3 = (0.0, 0.0, 0.0)
    for i, effector in enumerate(effectors):
        field = f"effectors[{i}]"
        joint_ids.append(_joint_index(effector, field, joint_index, num_joints))
        kind = WIRE_TO_KIND.get(effector.type)
        if kind is None:
            raise RequestError(
                f"{field}.type: {effector.type} is not an effector type "
                "(EFFECTOR_TYPE_POSITION, EFFECTOR_TYPE_ROTATION or EFFECTOR_TYPE_LOOK_AT)"
            )
        kinds.append(kind)
        if kind == ROTATION:
            if not effector.HasField("rotation"):
                raise RequestError(f"{field}.rotation: required for a rotation effector")
            quaternion = _quat(effector.rotation)
            _finite_vector(quaternion, field, "rotation")
            rows.append(quaternion_to_6d(*_unit(quaternion, field, "rotation", "quaternion")))
        else:  # POSITION or LOOK_AT: a target point
            if not effector.HasField("target_position"):
                raise RequestError(f"{field}.target_position: required for this effector type")
            target = _vec3(effector.target_position)
            _finite_vector(target, field, "target_position")
            direction = zero3
            if kind == LOOK_AT:
                if not effector.HasField("look_at_direction"):
                    raise RequestError(f"{field}.look_at_direction: required for a look-at effector")
                direction = _vec3(effector.look_at_direction)
                _finite_vector(direction, field, "look_at_direction")
                direction = _unit(direction, field, "look_at_direction", "look-at direction")
            rows.append(target + direction)
        tolerance = float(effector.tolerance)
        _finite_vector((tolerance,), field, "tolerance")
        if tolerance < 0:
            raise RequestError(f"{field}.tolerance: {tolerance:g} is negative")
        tolerances.append(tolerance)
        weight = 1.0
        if effector.HasField("weight"):
            weight = float(effector.weight)
            _finite_vector((weight,), field, "weight")
            if weight < 0:
                raise RequestError(f"{field}.weight: {weight:g} is negative")
        weights.append(weight)
    largest = max(weights)
    if not largest > 0:
        raise RequestError("effectors: every weight is 0; at least one effector must count")
    # Weights are relative: divided by the largest here, in double precision, so that a
    # tiny one (1e-12, or one below float32's range) means what 1 means.
    weights = [w / largest for w in weights]

    # Two arrays, the fields are views of them: numpy builds an array from lists far
    # faster than torch.tensor does, numpy's views cost less than torch's, and
    # from_numpy shares the memory (the strides are those of the (1, N, 8) array: the
    # solver's float32 sums follow them, so they are kept).
    numbers = np.array([[row + (t, w) for row, t, w in zip(rows, tolerances, weights)]], dtype=np.float32)  # (1, N, 8)
    ids = np.array([[joint_ids], [kinds]], dtype=np.int64)  # (2, 1, N)
    tensor = torch.from_numpy
    batch = EffectorBatch(joint_ids=tensor(ids[0]), types=tensor(ids[1]), data=tensor(numbers[..., :6]),
                          tolerances=tensor(numbers[..., 6]), weights=tensor(numbers[..., 7]), validated=True)
    current = _current_pose(request, num_joints) if request.HasField("current_pose") else None
    return ValidRequest(int(request.sequence), batch, bool(options.return_global), refine,
                        free_feet=bool(options.free_feet), current_pose=current)


def _current_pose(request, num_joints: int) -> Tuple[np.ndarray, np.ndarray]:
    """``current_pose`` as ``(local rotations (J, 4), root (3,))`` float32, checked."""
    pose = request.current_pose
    root = np.asarray(pose.root_position, dtype=np.float64)
    local = np.asarray(pose.local_rotations, dtype=np.float64)
    if root.shape != (3,):
        raise RequestError(f"current_pose.root_position: {root.size} floats; 3 expected (metres)")
    if local.shape != (4 * num_joints,):
        raise RequestError(f"current_pose.local_rotations: {local.size} floats; {4 * num_joints} expected "
                           f"(4 per joint, {num_joints} joints)")
    if not np.isfinite(root).all():
        raise RequestError("current_pose.root_position: not finite (NaN or infinity)")
    if not np.isfinite(local).all():
        raise RequestError("current_pose.local_rotations: not finite (NaN or infinity)")
    local = local.reshape(num_joints, 4)
    norms = np.sqrt((local * local).sum(axis=1))
    if (norms < 1e-6).any():
        raise RequestError(f"current_pose.local_rotations: joint {int(np.argmax(norms < 1e-6))} has a zero quaternion")
    return (local / norms[:, None]).astype(np.float32), root.astype(np.float32)
