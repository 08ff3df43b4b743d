"""Batched rotation conversions.

Conventions (the same everywhere in ProtoRes):

* Rotation matrices act on **column vectors**: ``v_world = R @ v_local``. A matrix
  tensor has shape ``(..., 3, 3)``.
* Quaternions are ``(x, y, z, w)`` — scalar **last**, as on the wire and in Unity.
  Shape ``(..., 4)``. ``q`` and ``-q`` are the same rotation; conversions to a
  quaternion return the one with ``w >= 0``.
* The 6D representation (Zhou et al. 2019) is the first two **columns** of the matrix,
  concatenated: ``(m00, m10, m20, m01, m11, m21)``. Shape ``(..., 6)``.
* Euler angles are given in the order of their axes string, e.g. ``order="ZXY"``
  means ``R = Rz(a0) @ Rx(a1) @ Ry(a2)`` — the BVH meaning of a channel list
  ``Zrotation Xrotation Yrotation``.
* Axis-angle is a vector whose direction is the axis and whose norm is the angle in
  radians. Shape ``(..., 3)``.

Every function is pure, works on any leading batch shape, and keeps the input's dtype
and device.
"""
from __future__ import annotations

import math

import torch

__all__ = [
    "rotation_6d_to_matrix",
    "matrix_to_rotation_6d",
    "quaternion_to_matrix",
    "matrix_to_quaternion",
    "quaternion_normalize",
    "quaternion_multiply",
    "quaternion_slerp",
    "euler_to_matrix",
    "matrix_to_euler",
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "axis_rotation",
    "geodesic_angle",
    "rotation_y",
]

_AXES = {"X": 0, "Y": 1, "Z": 2}


def _normalize(v: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(eps)


def rotation_6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    """6D ``(..., 6)`` → rotation matrix ``(..., 3, 3)`` by Gram–Schmidt.

    ``x = normalize(a1)``, ``z = normalize(x × a2)``, ``y = z × x``; the matrix columns
    are ``[x y z]``. Any 6 numbers with non-parallel halves give a valid rotation.
    """
    a1, a2 = d6[..., :3], d6[..., 3:]
    x = _normalize(a1)
    z = _normalize(torch.cross(x, a2, dim=-1))
    y = torch.cross(z, x, dim=-1)
    return torch.stack((x, y, z), dim=-1)


def matrix_to_rotation_6d(matrix: torch.Tensor) -> torch.Tensor:
    """Rotation matrix ``(..., 3, 3)`` → 6D ``(..., 6)``: its first two columns."""
    return torch.cat((matrix[..., :, 0], matrix[..., :, 1]), dim=-1)


def quaternion_normalize(q: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """Scale quaternions ``(..., 4)`` to unit length (zero stays zero)."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quaternion_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a ⊗ b`` of ``(x, y, z, w)`` quaternions (apply ``b`` first)."""
    ax, ay, az, aw = a.unbind(-1)
    bx, by, bz, bw = b.unbind(-1)
    return torch.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        dim=-1,
    )


def quaternion_slerp(q0: torch.Tensor, q1: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Spherical linear interpolation between unit quaternions.

    Args:
        q0: ``(..., 4)`` unit quaternions ``(x, y, z, w)``, the rotation at ``t = 0``.
        q1: ``(..., 4)`` unit quaternions, the rotation at ``t = 1``.
        t: ``(...)`` interpolation parameters (the batch shape of ``q0`` without the last
            dimension); 0 gives ``q0``, 1 gives ``q1`` (or ``-q1``).

    Returns:
        ``(..., 4)`` unit quaternions, the rotation a fraction ``t`` of the way from ``q0``
        to ``q1`` at constant angular speed. Takes the short way (``q1`` is flipped where
        ``q0 · q1 < 0``, since ``q`` and ``-q`` are one rotation) and falls back to
        normalised linear interpolation for nearly equal rotations (``sin`` of the half
        angle below 1e-6), where slerp's division would lose precision.
    """
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    t = t[..., None]
    angle = torch.acos(dot)
    sin = torch.sin(angle)
    near = sin < 1e-6
    safe = torch.where(near, torch.ones_like(sin), sin)
    w0 = torch.where(near, 1.0 - t, torch.sin((1.0 - t) * angle) / safe)
    w1 = torch.where(near, t, torch.sin(t * angle) / safe)
    q = w0 * q0 + w1 * q1
    return q / q.norm(dim=-1, keepdim=True)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(x, y, z, w)`` ``(..., 4)`` → matrix ``(..., 3, 3)``.

    The quaternion is normalised first, so any non-zero scale is accepted.
    """
    x, y, z, w = quaternion_normalize(q).unbind(-1)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rows = (
        1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
        2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
        2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
    )
    return torch.stack(rows, dim=-1).reshape(q.shape[:-1] + (3, 3))


# Shepperd's four candidate rows, each linear in the 9 matrix entries (row-major
# m00 m01 m02 m10 ... m22): row k is 4·q_k·(x, y, z, w), so its k-th entry is 4·q_k².
# As one (9, 16) matrix plus a constant, all four come from a single product.
_SHEPPERD_ROWS = [
    # x row: 1+m00-m11-m22, m01+m10, m02+m20, m21-m12
    ({0: 1, 4: -1, 8: -1}, {1: 1, 3: 1}, {2: 1, 6: 1}, {7: 1, 5: -1}),
    # y row: m01+m10, 1-m00+m11-m22, m12+m21, m02-m20
    ({1: 1, 3: 1}, {0: -1, 4: 1, 8: -1}, {5: 1, 7: 1}, {2: 1, 6: -1}),
    # z row: m02+m20, m12+m21, 1-m00-m11+m22, m10-m01
    ({2: 1, 6: 1}, {5: 1, 7: 1}, {0: -1, 4: -1, 8: 1}, {3: 1, 1: -1}),
    # w row: m21-m12, m02-m20, m10-m01, 1+m00+m11+m22
    ({7: 1, 5: -1}, {2: 1, 6: -1}, {3: 1, 1: -1}, {0: 1, 4: 1, 8: 1}),
]
_SHEPPERD_MATRIX = torch.zeros(9, 16, dtype=torch.float64)
for _k, _row in enumerate(_SHEPPERD_ROWS):
    for _c, _terms in enumerate(_row):
        for _entry, _sign in _terms.items():
            _SHEPPERD_MATRIX[_entry, 4 * _k + _c] = _sign
_SHEPPERD_CONSTANT = torch.eye(4, dtype=torch.float64).reshape(16)  # the "1 +" of the diagonal
_SHEPPERD_CACHE: dict = {}


def _shepperd_constants(like: torch.Tensor):
    key = (like.dtype, like.device)
    if key not in _SHEPPERD_CACHE:
        # Made outside inference mode whatever the caller's mode: a tensor created under
        # torch.inference_mode can never take part in autograd, and this cache outlives
        # the call (the first solve in a process would break every later backward pass).
        with torch.inference_mode(False):
            _SHEPPERD_CACHE[key] = (_SHEPPERD_MATRIX.to(like), _SHEPPERD_CONSTANT.to(like))
    return _SHEPPERD_CACHE[key]


def matrix_to_quaternion(matrix: torch.Tensor) -> torch.Tensor:
    """Rotation matrix ``(..., 3, 3)`` → unit quaternion ``(x, y, z, w)`` with ``w >= 0``.

    Shepperd's method: of the four candidate rows ``4·q_k·q`` it keeps the one with the
    largest ``q_k²`` and normalises it, so it is accurate near 180° as well. The rows are
    one matrix product (a handful of operations, which is what counts at batch 1).
    """
    batch_shape = matrix.shape[:-2]
    weights, constant = _shepperd_constants(matrix)
    rows = torch.addmm(constant, matrix.reshape(-1, 9), weights).reshape(-1, 4, 4)
    # argmax over the strided diagonal view is about twice as slow at batch 64 (19 joints)
    # as copying the 4 diagonal entries out first (benchmarks/bench_solve_speed.py).
    best = rows.diagonal(dim1=-2, dim2=-1).contiguous().argmax(dim=-1)
    row = torch.gather(rows, 1, best.view(-1, 1, 1).expand(-1, 1, 4)).squeeze(1)
    # Dividing by the row's norm undoes its scale 4·|q_k|; taking the sign of its w entry
    # (4·q_k·w) as well leaves w >= 0.
    scale = torch.copysign(row.norm(dim=-1, keepdim=True).clamp_min(1e-12).reciprocal(), row[:, 3:4])
    return (row * scale).reshape(batch_shape + (4,))


def axis_rotation(axis: str, angle: torch.Tensor) -> torch.Tensor:
    """Rotation by ``angle`` (radians, any shape) about ``"X"``, ``"Y"`` or ``"Z"``."""
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(angle), torch.zeros_like(angle)
    if axis == "X":
        flat = (one, zero, zero, zero, c, -s, zero, s, c)
    elif axis == "Y":
        flat = (c, zero, s, zero, one, zero, -s, zero, c)
    elif axis == "Z":
        flat = (c, -s, zero, s, c, zero, zero, zero, one)
    else:
        raise ValueError(f"axis must be 'X', 'Y' or 'Z', got {axis!r}")
    return torch.stack(flat, dim=-1).reshape(angle.shape + (3, 3))


def rotation_y(angle: torch.Tensor) -> torch.Tensor:
    """Rotation about the vertical (Y) axis by ``angle`` radians."""
    return axis_rotation("Y", angle)


def _check_order(order: str) -> str:
    order = order.upper()
    if len(order) != 3 or set(order) != set("XYZ"):
        raise ValueError(f"Euler order must be a permutation of 'XYZ', got {order!r}")
    return order


def euler_to_matrix(angles: torch.Tensor, order: str = "XYZ", degrees: bool = False) -> torch.Tensor:
    """Euler angles ``(..., 3)`` → matrix ``(..., 3, 3)``.

    ``angles[..., i]`` is the angle about axis ``order[i]`` and
    ``R = R_order[0] @ R_order[1] @ R_order[2]`` (intrinsic rotations, as in BVH).
    """
    order = _check_order(order)
    if degrees:
        angles = angles * (math.pi / 180.0)
    r = axis_rotation(order[0], angles[..., 0])
    r = r @ axis_rotation(order[1], angles[..., 1])
    return r @ axis_rotation(order[2], angles[..., 2])


def matrix_to_euler(matrix: torch.Tensor, order: str = "XYZ", degrees: bool = False) -> torch.Tensor:
    """Rotation matrix → Euler angles in ``order`` (inverse of :func:`euler_to_matrix`).

    The middle angle lies in ``[-90°, 90°]``; at gimbal lock the first angle is 0.
    """
    order = _check_order(order)
    i, j, k = (_AXES[a] for a in order)
    # sign of the permutation decides the formula's signs
    sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    m = matrix
    # atan2 of (sin, cos) rather than asin: asin loses half the digits near ±90°.
    cos_middle = torch.sqrt(m[..., i, i] ** 2 + m[..., i, j] ** 2)
    middle = torch.atan2(sign * m[..., i, k], cos_middle)
    first = torch.atan2(-sign * m[..., j, k], m[..., k, k])
    last = torch.atan2(-sign * m[..., i, j], m[..., i, i])
    # Near the lock first and last come from entries ~cos(middle) in size, so rounding
    # (eps) makes them wrong by eps/cos; forcing the lock errs by ~cos. Switch where the
    # two are equal: cos(middle) < sqrt(eps).
    locked = cos_middle < torch.finfo(m.dtype).eps ** 0.5
    if bool(locked.any()):
        first = torch.where(locked, torch.zeros_like(first), first)
        last_locked = torch.atan2(sign * m[..., j, i], m[..., j, j])
        last = torch.where(locked, last_locked, last)
    angles = torch.stack((first, middle, last), dim=-1)
    return angles * (180.0 / math.pi) if degrees else angles


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Axis-angle ``(..., 3)`` → matrix by Rodrigues' formula (exact near zero)."""
    angle = axis_angle.norm(dim=-1, keepdim=True)
    half = 0.5 * angle
    small = angle < 1e-6
    # sin(half)/angle, with its Taylor series near zero to stay finite and smooth
    safe = torch.where(small, torch.ones_like(angle), angle)
    scale = torch.where(small, 0.5 - angle * angle / 48.0, torch.sin(half) / safe)
    q = torch.cat((axis_angle * scale, torch.cos(half)), dim=-1)
    return quaternion_to_matrix(q)


def matrix_to_axis_angle(matrix: torch.Tensor) -> torch.Tensor:
    """Rotation matrix → axis-angle ``(..., 3)`` with angle in ``[0, π]``."""
    q = matrix_to_quaternion(matrix)  # w >= 0, so half angle in [0, π/2]
    xyz, w = q[..., :3], q[..., 3:]
    sin_half = xyz.norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(sin_half, w)
    small = sin_half < 1e-7
    safe = torch.where(small, torch.ones_like(sin_half), sin_half)
    scale = torch.where(small, 2.0 / w.clamp_min(1e-12), angle / safe)
    return xyz * scale


def geodesic_angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle (radians, ``[0, π]``) of the rotation between matrices ``a`` and ``b``.

    Equals ``arccos((trace(aᵀ b) − 1) / 2)`` but is computed as
    ``atan2(sin θ, cos θ)`` from the skew and trace parts of ``aᵀ b``: exact at 0 and π
    and with a finite gradient everywhere (a tiny constant keeps the norm's gradient
    defined when the rotations coincide).
    """
    rel = a.transpose(-1, -2) @ b
    cos = (rel[..., 0, 0] + rel[..., 1, 1] + rel[..., 2, 2] - 1.0) * 0.5
    skew = torch.stack(
        (rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0], rel[..., 1, 0] - rel[..., 0, 1]),
        dim=-1,
    )
    sin = 0.5 * torch.sqrt((skew * skew).sum(dim=-1) + 1e-20)
    return torch.atan2(sin, cos)
