"""The shipped model through protores.solver: loading, requests, errors, plausible answers.

The runtime alone: no test here needs the training package (the service-marked ones also
run on Debian 12's packages). Its accuracy on the frozen eval set, read by the training
package's reader, is tests/training/test_shipped_model_accuracy.py.
"""
from __future__ import annotations

import pytest
import torch

from protores.checkpoint import DEFAULT_CHECKPOINT, checkpoint_paths, read_metadata
from protores.effectors import LOOK_AT, POSITION, ROTATION, Effector, EffectorBatch
from protores.errors import ProtoresError
from protores.kinematics import forward_kinematics
from protores.rotations import quaternion_to_matrix
from protores.solver import MAX_EFFECTORS, SolveResult

CMU_JOINTS = ["hip", "abdomen", "chest", "neck", "head", "rShldr", "rForeArm", "rHand", "lShldr",
              "lForeArm", "lHand", "rThigh", "rShin", "rFoot", "rToe", "lThigh", "lShin", "lFoot", "lToe"]


@pytest.fixture(scope="module")
def solver(shipped_solver):
    return shipped_solver


def five_point(solver, positions):
    names = ["chest", "rHand", "lHand", "rFoot", "lFoot"]
    return [Effector(solver.skeleton.index(n), POSITION, position=p) for n, p in zip(names, positions)]


REST_LIKE = [[0.0, 1.25, 0.0], [-0.55, 1.3, 0.05], [0.55, 1.3, 0.05], [-0.1, 0.08, 0.0], [0.1, 0.08, 0.0]]


@pytest.mark.service
def test_shipped_model_loads_with_its_contract(solver):
    assert DEFAULT_CHECKPOINT.is_file() and checkpoint_paths(DEFAULT_CHECKPOINT)[1].is_file()
    assert DEFAULT_CHECKPOINT.stat().st_size < 25e6
    assert solver.skeleton.names == CMU_JOINTS
    assert solver.max_effectors == MAX_EFFECTORS == 64
    assert solver.model_id.startswith("default-") and len(solver.model_id) == len("default-") + 12
    meta = read_metadata(DEFAULT_CHECKPOINT)
    assert meta["architecture"] == "protores" and meta["training_command"].startswith("protores train")
    assert len(meta["data_manifest_sha256"]) == 64


@pytest.mark.service
def test_solve_returns_a_consistent_pose(solver):
    batch = EffectorBatch.from_effectors([five_point(solver, REST_LIKE),
                                          [Effector(solver.skeleton.index("head"), LOOK_AT, target=[0, 1.6, 3],
                                                    direction=[0, 0, 1]),
                                           Effector(0, ROTATION, rotation=[0, 0.38268343, 0, 0.92387953]),
                                           Effector(7, POSITION, position=[-0.3, 1.6, 0.4])]])
    result = solver.solve(batch)
    assert isinstance(result, SolveResult) and result.solve_seconds > 0
    j = solver.skeleton.num_joints
    assert result.local_rotations.shape == (2, j, 4) and result.global_rotations.shape == (2, j, 4)
    assert result.root_positions.shape == (2, 3) and result.global_positions.shape == (2, j, 3)
    for q in (result.local_rotations, result.global_rotations):
        assert q.dtype == torch.float32
        torch.testing.assert_close(q.norm(dim=-1), torch.ones(2, j), atol=1e-5, rtol=0)
        assert bool((q[..., 3] >= 0).all())
    g_rot, g_pos = forward_kinematics(quaternion_to_matrix(result.local_rotations.double()),
                                      result.root_positions.double(), solver.skeleton.offsets, solver.skeleton.parents)
    torch.testing.assert_close(result.global_positions.double(), g_pos, atol=1e-5, rtol=0)
    torch.testing.assert_close(quaternion_to_matrix(result.global_rotations.double()), g_rot, atol=1e-5, rtol=0)


@pytest.mark.service
def test_trained_model_reaches_plausible_five_point_targets(solver):
    """A standing five-point request: the solved hands and feet land near their targets."""
    batch = EffectorBatch.from_effectors([five_point(solver, REST_LIKE)])
    result = solver.solve(batch)
    ids = batch.joint_ids[0]
    error = (result.global_positions[0, ids] - batch.positions[0]).norm(dim=-1)
    assert float(error.max()) < 0.15, error
    # the head ends up above the chest, the hips between hands and feet
    head, chest, hip = (result.global_positions[0, solver.skeleton.index(n)] for n in ("head", "chest", "hip"))
    assert float(head[1]) > float(chest[1]) > float(hip[1]) > 0.3


@pytest.mark.service
@pytest.mark.parametrize("requests, message", [
    ([[Effector(19, POSITION, position=[0, 1, 0])]], "joint id 19 is out of range"),
    ([[Effector(-1, POSITION, position=[0, 1, 0])]], "joint id -1"),
    ([[Effector(3, POSITION, position=[0, float("nan"), 0])]], "NaN"),
    ([[Effector(3, POSITION, position=[0, 1, 0], weight=-1.0)]], "weights must be >= 0"),
    ([[Effector(3, POSITION, position=[0, 1, 0], tolerance=-0.1)]], "tolerances must be >= 0"),
    ([[Effector(3, POSITION, position=[0, 1, 0])] * 65], "65 effectors in one request; the limit is 64"),
])
def test_bad_requests_are_refused_clearly(solver, requests, message):
    with pytest.raises(ProtoresError, match=message):
        solver.solve(EffectorBatch.from_effectors(requests))


@pytest.mark.service
def test_unknown_effector_type_is_refused(solver):
    batch = EffectorBatch.from_effectors([[Effector(3, POSITION, position=[0, 1, 0])]])
    batch.types[0, 0] = 5
    with pytest.raises(ProtoresError, match="unknown effector type 5"):
        solver.solve(batch)


@pytest.mark.service
def test_batch_and_single_answers_agree(solver):
    a = five_point(solver, REST_LIKE)
    b = [Effector(7, POSITION, position=[-0.3, 1.6, 0.4]), Effector(0, POSITION, position=[0, 1.0, 0])]
    both = solver.solve(EffectorBatch.from_effectors([a, b]))
    alone = solver.solve(EffectorBatch.from_effectors([b]))
    torch.testing.assert_close(both.global_positions[1], alone.global_positions[0], atol=1e-5, rtol=0)


@pytest.mark.service
def test_refinement_is_used_only_when_asked(solver):
    pytest.importorskip("protores.refine")
    batch = EffectorBatch.from_effectors([five_point(solver, REST_LIKE)])
    plain = solver.solve(batch, refine_iterations=0)
    refined = solver.solve(batch, refine_iterations=20)
    ids = batch.joint_ids[0]
    before = (plain.global_positions[0, ids] - batch.positions[0]).norm(dim=-1).max()
    after = (refined.global_positions[0, ids] - batch.positions[0]).norm(dim=-1).max()
    assert bool(torch.isfinite(refined.global_positions).all())
    assert float(after) < float(before)
