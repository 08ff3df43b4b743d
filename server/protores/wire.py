"""The wire protocol's Python side, shared by the server (:mod:`protores.service`) and
the client (:mod:`protores.client`): its version, the effector-type mapping, and
conversion between messages and the runtime's objects (skeletons, poses, effectors),
both directions on each side: the client encodes requests (:func:`encode_request`) and
decodes responses (:func:`decode_response`), the server decodes requests
(:func:`decode_request`, then :mod:`protores.service.validation`'s checks) and encodes
responses (:func:`encode_response`).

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
from .errors import ProtoresError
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
    "encode_request",
    "decode_request",
    "encode_response",
    "decode_response",
    "lenient_parser",
    "Undecodable",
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


def encode_request(effectors, sequence: int = 0, return_global: bool = True, refine_iterations: int = 0,
                   free_feet: bool = False, current_pose=None) -> "pb.SolveRequest":
    """A ``SolveRequest`` (the client's side).

    ``effectors``: wire ``Effector`` messages or runtime :class:`Effector` s (by index).
    ``refine_iterations``: 0 = the server's default, -1 = off, N > 0 = up to N.
    ``current_pose``: anything with ``root_position`` (3,) and ``local_rotations``
    (J, 4) xyzw (e.g. a client ``Pose``), or None.
    """
    request = pb.SolveRequest(
        sequence=int(sequence),
        effectors=[effector if isinstance(effector, pb.Effector) else _effector_message(effector)
                   for effector in effectors],
        options=pb.SolveOptions(return_global=bool(return_global), refine_iterations=int(refine_iterations),
                                free_feet=bool(free_feet)),
    )
    if current_pose is not None:
        request.current_pose.root_position.extend(np.asarray(current_pose.root_position, np.float32).ravel().tolist())
        request.current_pose.local_rotations.extend(
            np.asarray(current_pose.local_rotations, np.float32).ravel().tolist())
    return request


def _effector_message(effector) -> "pb.Effector":
    if isinstance(effector, Effector):
        return effector_to_message(effector)
    raise ProtoresError(f"expected a protores.v1.Effector or protores.effectors.Effector, got {effector!r}")


class Undecodable:
    """Stands in for a request whose bytes are not a valid message (see :func:`decode_request`)."""

    def __init__(self, type_name: str, error: Exception):
        self.message = f"request: not a valid {type_name} ({type(error).__name__})"


def lenient_parser(message_class):
    """A deserializer for ``message_class`` that never raises: bad bytes give an :class:`Undecodable`.

    gRPC answers a deserializer's exception with INTERNAL; garbage from a client is the
    client's error, which the server answers with INVALID_ARGUMENT.
    """
    type_name = message_class.DESCRIPTOR.full_name
    from_string = message_class.FromString

    def parse(data: bytes):
        try:
            return from_string(data)
        except Exception as exc:  # DecodeError, or anything the parser raises
            return Undecodable(type_name, exc)

    return parse


# The server's side of a request: bytes -> message (or Undecodable); the checks that
# turn the message into solver input are protores.service.validation's.
decode_request = lenient_parser(pb.SolveRequest)


def encode_response(pose, sequence: int, skipped: int, model_id: str, return_global: bool) -> "pb.SolveResponse":
    """A ``SolveResponse`` for one solved pose (the server's side).

    ``pose`` has ``root_position`` (3,), ``local_rotations`` (J, 4), ``global_positions``
    (J, 3), ``global_rotations`` (J, 4) (float32 numpy), ``solve_seconds``,
    ``batch_size``, ``refine_iterations`` and ``unmet_effectors``; the world arrays are
    sent only with ``return_global``. (One constructor call: field by field costs more.)
    """
    if return_global:
        return pb.SolveResponse(
            sequence=sequence, skipped=skipped, model_id=model_id, solve_seconds=pose.solve_seconds,
            batch_size=pose.batch_size, refine_iterations=pose.refine_iterations,
            unmet_effectors=pose.unmet_effectors, root_position=pose.root_position.tolist(),
            local_rotations=pose.local_rotations.ravel().tolist(),
            global_positions=pose.global_positions.ravel().tolist(),
            global_rotations=pose.global_rotations.ravel().tolist())
    return pb.SolveResponse(
        sequence=sequence, skipped=skipped, model_id=model_id, solve_seconds=pose.solve_seconds,
        batch_size=pose.batch_size, refine_iterations=pose.refine_iterations,
        unmet_effectors=pose.unmet_effectors, root_position=pose.root_position.tolist(),
        local_rotations=pose.local_rotations.ravel().tolist())


# Widths of the packed pose arrays of a SolveResponse (values per joint).
_POSE_ARRAYS = {"local_rotations": 4, "global_positions": 3, "global_rotations": 4}


def decode_response(message: "pb.SolveResponse") -> dict:
    """Every field of a ``SolveResponse`` as Python values (the client's side).

    Pose arrays become float32 numpy: ``root_position`` (3,), the per-joint ones
    ``(J, width)``, or None when empty (world arrays not asked for); other repeated
    fields become tuples, scalars Python numbers and strings.
    """
    out = {}
    for descriptor in message.DESCRIPTOR.fields:
        name = descriptor.name
        value = getattr(message, name)
        if name == "root_position":
            out[name] = np.asarray(value, dtype=np.float32)
        elif name in _POSE_ARRAYS:
            out[name] = np.asarray(value, dtype=np.float32).reshape(-1, _POSE_ARRAYS[name]) if len(value) else None
        elif descriptor.label == descriptor.LABEL_REPEATED:
            out[name] = tuple(value)
        elif descriptor.type == descriptor.TYPE_FLOAT or descriptor.type == descriptor.TYPE_DOUBLE:
            out[name] = float(value)
        else:
            out[name] = value
    return out
