"""Blend weights are relative: the same request at every weight scale gives one pose.

A floor on the network's weight sum (1e-8) once made a single effector at weight 1e-9
miss by 61 cm and at 1e-12 by 2.2 m, though validation accepted both. Service-marked:
the runtime and the shipped model only.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from protores.client import PoseClient, position
from protores.effectors import POSITION, Effector, EffectorBatch
from protores.networks import weighted_mean_rows
from protores.service.validation import validate_request
from protores.v1 import protores_pb2 as pb


pytestmark = pytest.mark.service

SCALES = [1.0, 1e-3, 1e-9, 1e-12]
# A hand reaching forward, and the same hand asked to be in two places (weights decide).
REACH = [0.3, 1.5, 0.5]
LEFT, RIGHT = [0.6, 1.3, 0.3], [-0.1, 1.6, 0.3]


@pytest.fixture(scope="module")
def solver(shipped_solver):
    return shipped_solver


def _hand(solver) -> int:
    return solver.skeleton.index("rHand")


def _pose(result):
    return torch.cat((result.root_positions.reshape(-1), result.global_positions.reshape(-1),
                      result.local_rotations.reshape(-1).abs()))


def _solve(solver, effectors, refine=0):
    return _pose(solver.solve(EffectorBatch.from_effectors([effectors]), refine_iterations=refine))


@pytest.mark.parametrize("refine", [0, 3])
def test_one_effector_means_the_same_at_every_weight(solver, refine):
    poses = [_solve(solver, [Effector(_hand(solver), POSITION, position=REACH, weight=w)], refine)
             for w in SCALES]
    for scale, pose in zip(SCALES, poses):
        torch.testing.assert_close(pose, poses[0], atol=1e-5, rtol=0, msg=f"weight {scale}")


@pytest.mark.parametrize("refine", [0, 3])
def test_only_the_ratio_of_weights_matters(solver, refine):
    hand = _hand(solver)

    def two_targets(w_left, w_right):
        return _solve(solver, [Effector(hand, POSITION, position=LEFT, weight=w_left),
                               Effector(hand, POSITION, position=RIGHT, weight=w_right)], refine)

    one_to_three = two_targets(1.0, 3.0)
    for scale in SCALES[1:]:
        torch.testing.assert_close(two_targets(scale, 3 * scale), one_to_three, atol=1e-5, rtol=0)
    # ... and the ratio itself counts: swapping the weights moves the pose
    assert float((two_targets(3.0, 1.0) - one_to_three).abs().max()) > 1e-3


def test_validated_requests_mean_the_same_at_every_weight(solver):
    """The service path: wire request -> validation -> solver (weights below float32's
    range included: the wire's float32 holds 1e-40 only as a subnormal, which validation
    makes relative in double precision)."""
    joint_index = {name: i for i, name in enumerate(solver.skeleton.names)}
    poses = []
    for w in SCALES + [1e-40]:
        request = pb.SolveRequest(effectors=[pb.Effector(
            joint_name="rHand", type=pb.EFFECTOR_TYPE_POSITION, target_position=pb.Vec3(x=REACH[0], y=REACH[1], z=REACH[2]),
            weight=w)])
        valid = validate_request(request, joint_index, solver.max_effectors)
        poses.append(_pose(solver.solve(valid.batch)))
    for pose in poses:
        torch.testing.assert_close(pose, poses[0], atol=1e-5, rtol=0)
    # made relative and marked checked, so the solver neither re-checks nor rescales
    assert float(valid.batch.weights.max()) == 1.0 and valid.batch.validated


def test_weighted_mean_has_no_floor_on_the_weight_sum():
    values = torch.tensor([[[2.0, -4.0], [6.0, 8.0]]])
    for scale in SCALES:
        mean = weighted_mean_rows(values, torch.tensor([[1.0, 3.0]]) * scale)
        torch.testing.assert_close(mean, torch.tensor([[5.0, 5.0]]), atol=1e-6, rtol=0)
    assert weighted_mean_rows(values, torch.zeros(1, 2)).tolist() == [[0.0, 0.0]]


def test_a_served_tiny_weight_lands_where_weight_one_does(serve):
    server = serve()
    try:
        with PoseClient(server.address) as client:
            poses = [client.solve([position("rHand", REACH, weight=w)], refine_iterations=-1) for w in SCALES]
            hand = client.skeleton.index("rHand")
    finally:
        assert server.stop() == 0
    for pose in poses[1:]:
        np.testing.assert_allclose(pose.global_positions, poses[0].global_positions, atol=1e-5)
        np.testing.assert_allclose(pose.root_position, poses[0].root_position, atol=1e-5)
    # the network alone lands within centimetres (12 here), not 0.6-2.2 m as with the floor
    assert float(np.linalg.norm(poses[-1].global_positions[hand] - REACH)) < 0.25
