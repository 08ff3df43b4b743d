"""Request validation (``protores.service.validation``), without a server."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from protores.client import position
from protores.effectors import LOOK_AT, POSITION, ROTATION, Effector, EffectorBatch
from protores.rotations import matrix_to_rotation_6d, quaternion_to_matrix
from protores.service.validation import RequestError, quaternion_to_6d, validate_request
from protores.v1 import protores_pb2 as pb
from protores.wire import effector_to_message

pytestmark = pytest.mark.service

@pytest.fixture(scope="module")
def solver(shipped_solver):
    return shipped_solver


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
