"""Client helpers, effector JSON and the skeleton and pose messages, without a server."""
from __future__ import annotations

import pytest

from protores.client import Pose, effectors_from_json, look_at, position, rotation
from protores.errors import ProtoresError
from protores.v1 import protores_pb2 as pb
from protores.wire import skeleton_from_message, skeleton_to_message

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def solver(shipped_solver):
    return shipped_solver


def test_helpers_build_wire_effectors_by_name_or_index():
    e = position("lHand", (0.1, 0.2, 0.3), tolerance=0.05, weight=0.5)
    assert e.joint_name == "lHand" and e.type == pb.EFFECTOR_TYPE_POSITION
    assert (e.target_position.x, e.target_position.y, e.target_position.z) == pytest.approx((0.1, 0.2, 0.3))
    assert e.tolerance == pytest.approx(0.05) and e.weight == 0.5
    r = rotation(3, (0, 0, 0, 2))
    assert r.WhichOneof("joint") == "joint_index" and r.joint_index == 3 and not r.HasField("weight")
    a = look_at("head", (0, 1, 2))
    assert (a.look_at_direction.x, a.look_at_direction.y, a.look_at_direction.z) == (0, 0, 1)
    with pytest.raises(ProtoresError, match="expected 3 numbers"):
        position("lHand", (1, 2))
    with pytest.raises(ProtoresError, match="joint must be a name or a non-negative index"):
        position(-1, (1, 2, 3))


def test_effector_json_round_trip_and_errors():
    entries = [
        {"joint": "lHand", "type": "position", "position": [0.1, 0.2, 0.3], "tolerance": 0.01},
        {"joint": 2, "type": "rotation", "rotation": [0, 0, 0, 1], "weight": 0.0},
        {"joint": "head", "type": "look_at", "target": [0, 1, 2], "direction": [0, 0, 1]},
    ]
    effectors = effectors_from_json({"comment": "ignored", "effectors": entries}, "f.json")
    assert [e.type for e in effectors] == [1, 2, 3]
    assert effectors[1].HasField("weight") and effectors[1].weight == 0.0
    bad = [
        ({"type": "position", "position": [1, 2, 3]}, "f.json: effectors[0].joint: missing"),
        ({"joint": "a", "type": "position"}, "effectors[0].position: missing"),
        ({"joint": "a", "type": "position", "position": [1, "x", 3]}, "effectors[0].position: expected 3 numbers"),
        ({"joint": "a", "type": "spin"}, "effectors[0].type: expected 'position', 'rotation' or 'look_at'"),
        ({"joint": True, "type": "position", "position": [1, 2, 3]}, "effectors[0].joint"),
        ({"joint": "a", "type": "position", "position": [1, 2, 3], "colour": 1}, "unknown field(s) ['colour']"),
        ({"joint": "a", "type": "position", "position": [1, 2, 3], "weight": "1"}, "effectors[0].weight"),
    ]
    for entry, message in bad:
        with pytest.raises(ProtoresError) as caught:
            effectors_from_json({"effectors": [entry]}, "f.json")
        assert message in str(caught.value)
    with pytest.raises(ProtoresError, match="'effectors' list"):
        effectors_from_json([], "f.json")


def test_skeleton_message_round_trip(solver):
    assert skeleton_from_message(skeleton_to_message(solver.skeleton)) == solver.skeleton


def test_pose_from_message_without_globals():
    message = pb.SolveResponse(sequence=3, root_position=[1, 2, 3], local_rotations=[0, 0, 0, 1] * 2)
    pose = Pose.from_message(message)
    assert pose.local_rotations.shape == (2, 4) and pose.global_positions is None and pose.sequence == 3
