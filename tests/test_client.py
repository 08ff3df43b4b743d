"""Client helpers, effector JSON, request validation and the batcher, without a server."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from protores.client import Pose, effector_from_dict, effectors_from_json, look_at, position, rotation
from protores.effectors import LOOK_AT, POSITION, ROTATION, Effector, EffectorBatch
from protores.errors import ProtoresError
from protores.rotations import matrix_to_rotation_6d, quaternion_to_matrix
from protores.service.batching import Batcher, SolveJob
from protores.wire import effector_to_message, skeleton_from_message, skeleton_to_message
from protores.service.validation import RequestError, quaternion_to_6d, validate_request
from protores.solver import Solver
from protores.v1 import protores_pb2 as pb

from service_support import shipped_checkpoint

pytestmark = pytest.mark.service


@pytest.fixture(scope="module")
def solver():
    torch.set_num_threads(1)
    return Solver.load(shipped_checkpoint())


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


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-2, 2), min_size=4, max_size=4).filter(lambda q: math.sqrt(sum(v * v for v in q)) > 0.1))
def test_scalar_quaternion_to_6d_matches_the_rotations_module(q):
    norm = math.sqrt(sum(v * v for v in q))
    unit = [v / norm for v in q]
    expected = matrix_to_rotation_6d(quaternion_to_matrix(torch.tensor(q, dtype=torch.float64)))
    np.testing.assert_allclose(quaternion_to_6d(*unit), expected.numpy(), atol=1e-12)


def test_validation_builds_the_same_batch_as_the_runtime_effectors(solver):
    names = solver.skeleton.names
    index = {n: i for i, n in enumerate(names)}
    runtime = [
        Effector(3, POSITION, position=[0.1, 1.2, -0.3], tolerance=0.02),
        Effector(0, ROTATION, rotation=[0.1, 0.5, -0.2, 0.8], weight=0.5),
        Effector(4, LOOK_AT, target=[0.0, 1.5, 2.0], direction=[0.0, 0.0, 3.0]),
    ]
    request = pb.SolveRequest(sequence=7, effectors=[effector_to_message(e) for e in runtime],
                              options=pb.SolveOptions(return_global=True, refine_iterations=-1))
    valid = validate_request(request, index, 64)
    expected = EffectorBatch.from_effectors([runtime])
    assert valid.sequence == 7 and valid.return_global and valid.refine_iterations == -1
    for field in ("joint_ids", "types"):
        assert torch.equal(getattr(valid.batch, field), getattr(expected, field))
    for field in ("data", "tolerances", "weights"):
        torch.testing.assert_close(getattr(valid.batch, field), getattr(expected, field), atol=1e-6, rtol=0)
    with pytest.raises(RequestError, match=r"effectors\[0\].joint_name: unknown joint 'nope'"):
        validate_request(pb.SolveRequest(effectors=[position("nope", (0, 0, 0))]), index, 64)


def test_skeleton_message_round_trip(solver):
    assert skeleton_from_message(skeleton_to_message(solver.skeleton)) == solver.skeleton


def test_pose_from_message_without_globals():
    message = pb.SolveResponse(sequence=3, root_position=[1, 2, 3], local_rotations=[0, 0, 0, 1] * 2)
    pose = Pose.from_message(message)
    assert pose.local_rotations.shape == (2, 4) and pose.global_positions is None and pose.sequence == 3


def _job(solver, k, iterations=0):
    names = solver.skeleton.names
    effectors = [Effector(len(names) - 1, POSITION, position=[0.1 * k, 0.3, 0.2]),
                 Effector(0, ROTATION, rotation=[0, math.sin(0.1 * k), 0, math.cos(0.1 * k)])][: 1 + k % 2]
    return effectors, SolveJob(EffectorBatch.from_effectors([effectors]), iterations, sequence=k)


def test_batcher_gathers_concurrent_jobs_into_one_padded_pass(solver):
    batcher = Batcher(solver, max_batch=8, window_s=0.05)
    batcher._last_batch_size = 2  # as if concurrency had been seen: use the window
    jobs = [_job(solver, k) for k in range(8)]
    batcher.start()
    for _, job in jobs:
        batcher.submit(job)
    for _, job in jobs:
        assert job.done.wait(30) and job.error is None
    batcher.stop()
    assert batcher.passes == 1 and batcher.solved == 8
    for effectors, job in jobs:
        alone = solver.solve(EffectorBatch.from_effectors([effectors]))
        assert job.result.batch_size == 8
        np.testing.assert_allclose(job.result.global_positions, alone.global_positions[0].numpy(), atol=1e-4)


def test_batcher_with_max_batch_one_solves_one_at_a_time(solver):
    batcher = Batcher(solver, max_batch=1).start()
    jobs = [_job(solver, k)[1] for k in range(4)]
    for job in jobs:
        batcher.submit(job)
    for job in jobs:
        assert job.done.wait(30)
    batcher.stop()
    assert batcher.passes == 4 and all(job.result.batch_size == 1 for job in jobs)


def test_batcher_reports_solver_errors_and_keeps_working(solver):
    batcher = Batcher(solver, max_batch=4).start()
    bad = SolveJob(EffectorBatch.from_effectors([[Effector(999, POSITION, position=[0, 0, 0])]]), 0)
    batcher.solve_now(bad, timeout=30)
    assert isinstance(bad.error, ProtoresError)
    good = batcher.solve_now(_job(solver, 1)[1], timeout=30)
    batcher.stop()
    assert good.error is None and good.result is not None
