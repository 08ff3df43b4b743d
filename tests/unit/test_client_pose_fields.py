"""Field parity: every field of the wire's SolveResponse reaches protores.client.Pose.

Walks the message descriptor, so a field added to the proto without a Pose attribute
(or with one that from_message leaves at its default) fails here instead of being dropped
silently. No server needed.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from protores.client import Pose
from protores.v1 import protores_pb2 as pb

# Wire name -> Pose attribute, where they differ (none today; keep the map explicit).
NAME_MAP: dict = {}


def _attribute(field_name: str) -> str:
    return NAME_MAP.get(field_name, field_name)


def test_every_solve_response_field_has_a_pose_attribute():
    attributes = {f.name for f in dataclasses.fields(Pose)}
    missing = [f.name for f in pb.SolveResponse.DESCRIPTOR.fields if _attribute(f.name) not in attributes]
    assert not missing, f"SolveResponse fields that protores.client.Pose lacks: {missing}"


def _filled_response() -> pb.SolveResponse:
    """A response with every field set to a value unlike its default (2 joints)."""
    message = pb.SolveResponse()
    for field in pb.SolveResponse.DESCRIPTOR.fields:
        repeated = field.label == field.LABEL_REPEATED
        if field.name == "root_position":
            values = [0.1, 0.2, 0.3]
        elif field.name in ("local_rotations", "global_rotations"):
            values = [0.0, 0.0, 0.0, 1.0, 0.0, 0.6, 0.0, 0.8]
        elif field.name == "global_positions":
            values = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
        elif field.type == field.TYPE_STRING:
            values = "model-x"
        elif field.type in (field.TYPE_FLOAT, field.TYPE_DOUBLE):
            values = [0.25] if repeated else 0.25
        elif field.type in (field.TYPE_UINT32, field.TYPE_UINT64, field.TYPE_INT32, field.TYPE_INT64):
            values = [2, 0] if repeated else 7
        else:  # a new kind of field: this test must learn it
            raise AssertionError(f"test does not know how to fill {field.name} (type {field.type})")
        if repeated:
            getattr(message, field.name).extend(values)
        else:
            setattr(message, field.name, values)
    return message


def test_from_message_carries_every_field_value():
    message = _filled_response()
    pose = Pose.from_message(message)
    for field in pb.SolveResponse.DESCRIPTOR.fields:
        wire = getattr(message, field.name)
        got = getattr(pose, _attribute(field.name))
        assert got is not None, field.name
        if field.label == field.LABEL_REPEATED:
            np.testing.assert_allclose(np.asarray(got, dtype=np.float64).ravel(), np.asarray(list(wire), dtype=np.float64),
                                       rtol=1e-6, err_msg=field.name)
        else:
            assert got == wire or np.isclose(got, wire), f"{field.name}: {got!r} != {wire!r}"
