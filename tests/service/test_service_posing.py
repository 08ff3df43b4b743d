"""Posing behaviour over the wire: a real ``protores serve`` with the shipped model, on loopback.

``free_feet`` turns grounding off, ``current_pose`` makes a refined drag start from the
pose on screen, ``unmet_effectors`` names a strict target out of reach, and a bad
``current_pose`` is ``INVALID_ARGUMENT`` naming the field. Requests come from the
committed editing eval set (read with numpy: the service tests run without the
training package).
"""
from __future__ import annotations

from pathlib import Path

import grpc
import numpy as np
import pytest

from protores.client import PoseClient, ServiceError, position, rotation
from protores.refine import RECOMMENDED_REFINE_ITERATIONS
from protores.rotations import matrix_to_quaternion, rotation_6d_to_matrix
from protores.v1 import protores_pb2 as pb

pytestmark = pytest.mark.service

EDITING = Path(__file__).resolve().parents[2] / "eval_sets" / "cmu-editing"


@pytest.fixture(scope="module")
def client(serve):
    server = serve()
    with PoseClient(server.address) as c:
        yield c


def _wire(name: str, row: int):
    """A request of an eval-set file as wire effectors, and the file's arrays."""
    import torch

    with np.load(EDITING / f"{name}.npz", allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    effectors = []
    for joint, kind, values, weight in zip(arrays["joint_ids"][row], arrays["types"][row], arrays["data"][row],
                                           arrays["weights"][row]):
        if weight <= 0:
            continue
        if kind == 0:
            effectors.append(position(int(joint), values[:3].tolist()))
        else:
            matrix = rotation_6d_to_matrix(torch.tensor(values, dtype=torch.float64))
            effectors.append(rotation(int(joint), matrix_to_quaternion(matrix).tolist()))
    return effectors, arrays


def _lowest_foot(client, pose):
    names = list(client.info.joint_names)
    feet = [names.index(n) for n in ("rFoot", "rToe", "lFoot", "lToe")]
    return float(pose.global_positions[feet, 1].min())


def test_grounding_is_on_by_default_and_free_feet_turns_it_off(client):
    effectors, _ = _wire("sparse-hand", 0)
    grounded = client.solve(effectors, refine_iterations=-1)
    free = client.solve(effectors, refine_iterations=-1, free_feet=True)
    assert abs(_lowest_foot(client, grounded)) < 0.05
    assert not np.allclose(grounded.local_rotations, free.local_rotations)  # the flag reaches the solver
    refined = client.solve(effectors, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    assert 0.0 < _lowest_foot(client, refined) < 0.05
    assert refined.unmet_effectors == ()


def test_a_refined_drag_starts_from_the_current_pose(client):
    effectors, arrays = _wire("drag", 0)
    start = client.solve(effectors, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    # the next step, 1 cm further: from the pose on screen it barely moves elsewhere
    moved = [pb.Effector() for _ in effectors]
    for new, old in zip(moved, effectors):
        new.CopyFrom(old)
    focus = int(arrays["focus_effector"][0])
    moved[focus].target_position.x += 0.01
    follow = client.solve(moved, refine_iterations=RECOMMENDED_REFINE_ITERATIONS, current_pose=start)
    fresh = client.solve(moved, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    joint = moved[focus].joint_index
    others = [j for j in range(len(client.info.joint_names)) if j != joint]
    step = np.linalg.norm(follow.global_positions[others] - start.global_positions[others], axis=1).max()
    assert step < 0.03  # a 1 cm drag step moves no other joint by more than 3 cm
    assert np.linalg.norm(follow.global_positions[joint] - np.array(
        [moved[focus].target_position.x, moved[focus].target_position.y, moved[focus].target_position.z])) < 1e-3
    assert not np.allclose(follow.local_rotations, fresh.local_rotations, atol=1e-4)  # the current pose was used


def test_an_unreachable_target_is_reported_and_the_pins_hold(client):
    effectors, arrays = _wire("unreachable-far", 0)
    pose = client.solve(effectors, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    focus = int(arrays["focus_effector"][0])
    assert pose.unmet_effectors == (focus,)
    for i, effector in enumerate(effectors):
        if i != focus and effector.type == pb.EFFECTOR_TYPE_POSITION:
            target = np.array([effector.target_position.x, effector.target_position.y, effector.target_position.z])
            assert np.linalg.norm(pose.global_positions[effector.joint_index] - target) < 1e-3


@pytest.mark.parametrize("root, local, field", [
    ([0.0, 0.9], None, "current_pose.root_position"),
    ([0.0, 0.9, 0.0], "short", "current_pose.local_rotations"),
    ([0.0, float("nan"), 0.0], None, "current_pose.root_position"),
    ([0.0, 0.9, 0.0], "zero", "current_pose.local_rotations"),
])
def test_a_bad_current_pose_names_its_field(client, root, local, field):
    effectors, _ = _wire("sparse-hand", 0)
    num_joints = len(client.info.joint_names)
    rotations = np.tile([0.0, 0.0, 0.0, 1.0], (num_joints, 1))
    if local == "short":
        rotations = rotations[:-1]
    elif local == "zero":
        rotations[3] = 0.0

    class Shown:
        root_position = np.array(root, dtype=np.float32)
        local_rotations = rotations

    with pytest.raises(ServiceError) as caught:
        client.solve(effectors, refine_iterations=RECOMMENDED_REFINE_ITERATIONS, current_pose=Shown)
    assert caught.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert field in str(caught.value)
    # the server lives on
    assert client.solve(effectors, refine_iterations=-1).local_rotations.shape == (num_joints, 4)
