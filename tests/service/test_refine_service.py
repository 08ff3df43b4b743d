"""Refinement end to end: a real ``protores serve`` with the shipped model, on loopback.

Requests are real CMU test poses from the frozen eval-set files (strict positions and
rotations taken from the FK of motion capture, so every target is reachable). The
server is started with ``--default-refine-iterations N``; a request's ``refine_iterations`` of
0 must mean N, -1 must mean off, and a refined solve must land every strict positional
effector within 1 mm and every rotation effector within 0.5°.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from protores.client import PoseClient, position, rotation
from protores.effectors import POSITION, ROTATION, EffectorBatch
from protores.refine import RECOMMENDED_REFINE_ITERATIONS, effector_errors
from protores.rotations import matrix_to_quaternion, quaternion_to_matrix, rotation_6d_to_matrix
from protores.service.validation import MAX_REFINE_ITERATIONS


pytestmark = pytest.mark.service

BENCH = Path(__file__).resolve().parents[2] / "eval_sets" / "cmu-test"
SERVER_DEFAULT = RECOMMENDED_REFINE_ITERATIONS + 1  # differs from the constant: proves the flag is used
POSES = [0, 7, 21]


@pytest.fixture(scope="module")
def server(serve):
    return serve("--default-refine-iterations", str(SERVER_DEFAULT))


@pytest.fixture(scope="module")
def client(server):
    with PoseClient(server.address) as c:
        yield c


@pytest.fixture(scope="module")
def requests():
    """``[(EffectorBatch of one request, wire effectors)]`` from random-08 (positions + rotations).

    Read with numpy, not the training package's reader: this is a service test, which
    must run where only the runtime is installed (``.ci/debian12.sh service``)."""
    dtypes = {"joint_ids": torch.int64, "types": torch.int64, "data": torch.float32,
              "tolerances": torch.float32, "weights": torch.float32}
    with np.load(BENCH / "random-08.npz", allow_pickle=False) as archive:
        arrays = {name: torch.from_numpy(archive[name][POSES]).to(dtype) for name, dtype in dtypes.items()}
    out = []
    for i in range(len(POSES)):
        batch = EffectorBatch(*(arrays[name][i:i + 1] for name in dtypes))
        wire = []
        for joint, kind, row in zip(batch.joint_ids[0].tolist(), batch.types[0].tolist(), batch.data[0].double()):
            if kind == POSITION:
                wire.append(position(joint, row[:3].tolist()))
            elif kind == ROTATION:
                wire.append(rotation(joint, matrix_to_quaternion(rotation_6d_to_matrix(row)).tolist()))
        assert len(wire) == batch.num_effectors and set(batch.types[0].tolist()) == {POSITION, ROTATION}
        out.append((batch, wire))
    return out


def _errors(pose, batch):
    rotations = quaternion_to_matrix(torch.from_numpy(pose.global_rotations).double())[None]
    positions = torch.from_numpy(pose.global_positions).double()[None]
    errors = effector_errors(rotations, positions, batch)[0]
    return errors[batch.types[0] == POSITION], torch.rad2deg(errors[batch.types[0] == ROTATION])


def test_server_default_refinement_lands_strict_effectors(client, requests):
    for batch, wire in requests:
        pose = client.solve(wire, return_global=True, refine_iterations=0)
        assert 1 <= pose.refine_iterations <= SERVER_DEFAULT  # the default, or fewer once met
        position_errors, rotation_errors = _errors(pose, batch)
        assert position_errors.max().item() < 1e-3
        assert rotation_errors.max().item() < 0.5


def test_off_and_explicit_counts_are_carried(client, requests):
    worst_plain = 0.0
    for batch, wire in requests:
        plain = client.solve(wire, return_global=True, refine_iterations=-1)
        assert plain.refine_iterations == 0
        worst_plain = max(worst_plain, _errors(plain, batch)[0].max().item())
        refined = client.solve(wire, return_global=True, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
        assert 1 <= refined.refine_iterations <= RECOMMENDED_REFINE_ITERATIONS
        assert _errors(refined, batch)[0].max().item() < 1e-3
    assert worst_plain > 3e-3  # the network alone misses by millimetres to centimetres


def test_service_matches_the_in_process_refined_solver(client, requests, shipped_solver):
    solver = shipped_solver
    batch, wire = requests[0]
    pose = client.solve(wire, return_global=True, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    expected = solver.solve(batch, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    np.testing.assert_allclose(pose.global_positions, expected.global_positions[0].numpy(), atol=1e-4)
    np.testing.assert_allclose(pose.root_position, expected.root_positions[0].numpy(), atol=1e-4)


def test_the_response_reports_the_iterations_the_pose_ran(client, requests, shipped_solver):
    """Asked for the most allowed, refinement stops once the effectors are met: the
    response says how many it ran (the same count as the in-process solver), not 1000."""
    solver = shipped_solver
    for batch, wire in requests:
        pose = client.solve(wire, return_global=True, refine_iterations=MAX_REFINE_ITERATIONS)
        ran = int(solver.solve(batch, refine_iterations=MAX_REFINE_ITERATIONS).refine_iterations[0])
        assert 1 <= pose.refine_iterations < MAX_REFINE_ITERATIONS
        assert pose.refine_iterations == ran
        assert _errors(pose, batch)[0].max().item() < 1e-3
