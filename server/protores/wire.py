"""The wire protocol's Python side, shared by the server (:mod:`protores.service`) and
the client (:mod:`protores.client`): its version, the effector-type mapping, and
conversion between messages and the runtime's objects (skeletons, poses, effectors).

Depends only on the generated code (:mod:`protores.v1`) and the runtime's data types,
never on the service package, so a client does not load the server.

Wire layout (see ``proto/protores/v1/protores.proto``): packed float arrays, joint-major,
quaternions ``(x, y, z, w)``, metres, right-handed, Y up. The same conventions as the
rest of the runtime, so no conversion of frames happens here, only of containers.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .effectors import LOOK_AT, POSITION, ROTATION, Effector
from .skeleton import Skeleton
from .v1 import protores_pb2 as pb

__all__ = [
    "PROTOCOL_MAJOR",
    "PROTOCOL_VERSION",
    "SERVICE_NAME",
    "KIND_TO_WIRE",
    "WIRE_TO_KIND",
    "skeleton_to_message",
    "skeleton_from_message",
    "effector_to_message",
    "fill_response",
]

# A client refuses a server whose GetInfo reports another major version.
PROTOCOL_MAJOR = 1
PROTOCOL_VERSION = f"protores.v1/{PROTOCOL_MAJOR}"
SERVICE_NAME = "protores.v1.PoseService"

# The runtime's effector type id -> wire enum value (wire value = type id + 1; 0 is
# EFFECTOR_TYPE_UNSPECIFIED).
KIND_TO_WIRE = {
    POSITION: pb.EFFECTOR_TYPE_POSITION,
    ROTATION: pb.EFFECTOR_TYPE_ROTATION,
    LOOK_AT: pb.EFFECTOR_TYPE_LOOK_AT,
}
WIRE_TO_KIND = {wire: kind for kind, wire in KIND_TO_WIRE.items()}


def skeleton_to_message(skeleton: Skeleton) -> "pb.Skeleton":
    """The wire form of ``skeleton`` (offsets as float64 metres, pairs flattened)."""
    message = pb.Skeleton()
    message.joint_names.extend(skeleton.names)
    message.parents.extend(skeleton.parents)
    message.rest_offsets.extend(np.asarray(skeleton.offsets, dtype=np.float64).ravel().tolist())
    message.mirror_pairs.extend([index for pair in skeleton.mirror_pairs for index in pair])
    return message


def skeleton_from_message(message: "pb.Skeleton") -> Skeleton:
    """A :class:`Skeleton` from its wire form (raises ``SkeletonError`` if inconsistent)."""
    pairs = list(message.mirror_pairs)
    return Skeleton(
        names=list(message.joint_names),
        parents=list(message.parents),
        offsets=np.asarray(message.rest_offsets, dtype=np.float64).reshape(-1, 3),
        mirror_pairs=list(zip(pairs[0::2], pairs[1::2])),
    )


def effector_to_message(effector: Effector, joint_name: Optional[str] = None) -> "pb.Effector":
    """Wire form of a runtime :class:`Effector` (by ``joint_name`` if given, else index)."""
    message = pb.Effector(type=KIND_TO_WIRE[effector.kind], tolerance=float(effector.tolerance),
                          weight=float(effector.weight))
    if joint_name is not None:
        message.joint_name = joint_name
    else:
        message.joint_index = int(effector.joint)
    if effector.kind == POSITION:
        x, y, z = (float(v) for v in effector.position)
        message.target_position.CopyFrom(pb.Vec3(x=x, y=y, z=z))
    elif effector.kind == ROTATION:
        x, y, z, w = (float(v) for v in effector.rotation)
        message.rotation.CopyFrom(pb.Quaternion(x=x, y=y, z=z, w=w))
    else:
        x, y, z = (float(v) for v in effector.target)
        message.target_position.CopyFrom(pb.Vec3(x=x, y=y, z=z))
        x, y, z = (float(v) for v in effector.direction)
        message.look_at_direction.CopyFrom(pb.Vec3(x=x, y=y, z=z))
    return message


def fill_response(
    response: "pb.SolveResponse",
    root_position: np.ndarray,
    local_rotations: np.ndarray,
    global_positions: Optional[np.ndarray] = None,
    global_rotations: Optional[np.ndarray] = None,
) -> "pb.SolveResponse":
    """Write one pose's arrays into ``response`` (packed, joint-major, float32).

    ``root_position`` ``(3,)``, ``local_rotations`` ``(J, 4)`` xyzw, and optionally
    ``global_positions`` ``(J, 3)`` and ``global_rotations`` ``(J, 4)``.
    """
    response.root_position.extend(root_position.ravel().tolist())
    response.local_rotations.extend(local_rotations.ravel().tolist())
    if global_positions is not None:
        response.global_positions.extend(global_positions.ravel().tolist())
    if global_rotations is not None:
        response.global_rotations.extend(global_rotations.ravel().tolist())
    return response
