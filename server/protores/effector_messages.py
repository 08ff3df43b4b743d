"""Effectors as ``protores.v1.Effector`` messages, built from plain values:
:func:`position`, :func:`rotation`, :func:`look_at` (re-exported by
:mod:`protores.client`, where they are normally imported from).

Conventions: right-handed, Y up, metres, quaternions ``(x, y, z, w)``. Joints go by
name (a ``str``) or index (an ``int``); a bad value raises
:class:`~protores.errors.ProtoresError` naming it.
"""
from __future__ import annotations

from typing import List, Optional, Sequence, Union

import numpy as np

from .errors import ProtoresError
from .v1 import protores_pb2 as pb

__all__ = ["JointRef", "position", "rotation", "look_at", "float_values"]

JointRef = Union[str, int]


def _set_joint(message: "pb.Effector", joint: JointRef) -> None:
    if isinstance(joint, str):
        message.joint_name = joint
    elif isinstance(joint, (int, np.integer)) and not isinstance(joint, bool) and joint >= 0:
        message.joint_index = int(joint)
    else:
        raise ProtoresError(f"joint must be a name or a non-negative index, got {joint!r}")


def float_values(values: Sequence[float], size: int, what: str) -> List[float]:
    """``values`` as ``size`` floats; otherwise a :class:`ProtoresError` naming ``what``."""
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError):
        raise ProtoresError(f"{what}: expected {size} numbers, got {values!r}") from None
    if len(out) != size:
        raise ProtoresError(f"{what}: expected {size} numbers, got {len(out)}")
    return out


def _common(message: "pb.Effector", tolerance: float, weight: Optional[float]) -> "pb.Effector":
    message.tolerance = float(tolerance)
    if weight is not None:
        message.weight = float(weight)
    return message


def position(joint: JointRef, target: Sequence[float], tolerance: float = 0.0,
             weight: Optional[float] = None) -> "pb.Effector":
    """Joint ``joint``'s world position should be ``target`` (metres)."""
    x, y, z = float_values(target, 3, "position target")
    message = pb.Effector(type=pb.EFFECTOR_TYPE_POSITION, target_position=pb.Vec3(x=x, y=y, z=z))
    _set_joint(message, joint)
    return _common(message, tolerance, weight)


def rotation(joint: JointRef, quaternion: Sequence[float], tolerance: float = 0.0,
             weight: Optional[float] = None) -> "pb.Effector":
    """Joint ``joint``'s world rotation should be ``quaternion`` ``(x, y, z, w)``."""
    x, y, z, w = float_values(quaternion, 4, "rotation quaternion")
    message = pb.Effector(type=pb.EFFECTOR_TYPE_ROTATION, rotation=pb.Quaternion(x=x, y=y, z=z, w=w))
    _set_joint(message, joint)
    return _common(message, tolerance, weight)


def look_at(joint: JointRef, target: Sequence[float], direction: Sequence[float] = (0.0, 0.0, 1.0),
            tolerance: float = 0.0, weight: Optional[float] = None) -> "pb.Effector":
    """Joint ``joint``'s local ``direction`` should point at the world point ``target``."""
    x, y, z = float_values(target, 3, "look-at target")
    dx, dy, dz = float_values(direction, 3, "look-at direction")
    message = pb.Effector(type=pb.EFFECTOR_TYPE_LOOK_AT, target_position=pb.Vec3(x=x, y=y, z=z),
                          look_at_direction=pb.Vec3(x=dx, y=dy, z=dz))
    _set_joint(message, joint)
    return _common(message, tolerance, weight)
