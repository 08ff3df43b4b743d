"""The classic CCD IK baseline solves reachable targets with exact bone lengths."""
import numpy as np
import pytest
import torch

from protores.effectors import POSITION, EffectorBatch
from protores.kinematics import forward_kinematics
from protores.rotations import quaternion_to_matrix
from protores_training.baselines.classic_ik import ClassicIK, mean_pose, project_to_rotation
from protores_training.eval_set_requests import find_landmarks
from protores_training.dataset import load_split


def _position_batch(joints, positions):
    b, n = positions.shape[0], len(joints)
    data = torch.cat((positions[:, joints], torch.zeros(b, n, 3, dtype=positions.dtype)), -1)
    return EffectorBatch(torch.tensor(joints).repeat(b, 1), torch.full((b, n), POSITION),
                         data, torch.zeros(b, n, dtype=positions.dtype), torch.ones(b, n, dtype=positions.dtype))


@pytest.fixture(scope="module")
def cmu(cmu_small_data):
    return load_split(cmu_small_data, "train"), load_split(cmu_small_data, "test")


def _truth(split, count):
    # Poses spread over the split, not neighbouring frames.
    index = np.linspace(0, split.num_frames - 1, count).astype(int)
    local = quaternion_to_matrix(torch.from_numpy(split.local_rotations[index]).double())
    root = torch.from_numpy(split.root_positions[index]).double()
    _, positions = forward_kinematics(local, root, split.skeleton.offsets, split.skeleton.parents)
    return positions


def _bone_lengths(positions, skeleton):
    parents = skeleton.parents
    return (positions[:, 1:] - positions[:, parents[1:]]).norm(dim=-1)


def test_mean_pose_is_a_valid_pose(cmu):
    train, _ = cmu
    local, root = mean_pose(train.local_rotations, train.root_positions)
    eye = torch.eye(3, dtype=torch.float64)
    assert torch.allclose(local @ local.transpose(-1, -2), eye.expand_as(local), atol=1e-12)
    assert torch.allclose(torch.det(local), torch.ones(local.shape[0], dtype=torch.float64))
    assert root.tolist() == pytest.approx(train.root_positions.mean(axis=0).tolist(), abs=1e-6)


@pytest.mark.parametrize("landmark_set", ["five", "six"])
def test_reachable_targets_within_1mm_and_exact_bones(cmu, landmark_set):
    train, test = cmu
    skeleton = train.skeleton
    lm = find_landmarks(skeleton)
    names = {"five": ["chest", "left_hand", "right_hand", "left_foot", "right_foot"],
             "six": ["hips", "neck", "left_hand", "right_hand", "left_foot", "right_foot"]}[landmark_set]
    joints = [lm[n] for n in names]
    truth = _truth(test, 8)
    batch = _position_batch(joints, truth)
    ik = ClassicIK.from_split(train)  # the defaults the eval uses
    result = ik.solve(batch)
    distance_mm = (result.global_positions[:, joints] - truth[:, joints]).norm(dim=-1) * 1000
    assert float(distance_mm.max()) < 1.0, distance_mm
    rest = torch.from_numpy(skeleton.bone_lengths()[1:])
    assert torch.allclose(_bone_lengths(result.global_positions, skeleton), rest.expand(8, -1), atol=1e-9)
    # The output is a pose: FK of its local rotations gives its positions.
    _, fk = forward_kinematics(result.local_rotations, result.root_positions, skeleton.offsets, skeleton.parents)
    assert torch.allclose(fk, result.global_positions, atol=1e-12)
    # It started from the mean pose, so it did real work.
    assert result.iterations > 1


def test_unreachable_target_keeps_bone_lengths(cmu):
    train, test = cmu
    skeleton = train.skeleton
    lm = find_landmarks(skeleton)
    truth = _truth(test, 2)
    truth[:, lm["left_hand"]] += torch.tensor([3.0, 0.0, 0.0], dtype=torch.float64)  # 3 m away from the body
    joints = [lm["chest"], lm["left_hand"], lm["left_foot"], lm["right_foot"]]
    result = ClassicIK.from_split(train, iterations=50).solve(_position_batch(joints, truth))
    assert float((result.global_positions[:, lm["left_hand"]] - truth[:, lm["left_hand"]]).norm(dim=-1).min()) > 0.1
    rest = torch.from_numpy(skeleton.bone_lengths()[1:])
    assert torch.allclose(_bone_lengths(result.global_positions, skeleton), rest.expand(2, -1), atol=1e-9)


def test_project_to_rotation_fixes_reflections():
    reflection = torch.diag(torch.tensor([1.0, 1.0, -1.0], dtype=torch.float64))
    r = project_to_rotation(reflection * 2.0 + 0.01)
    assert float(torch.det(r)) == pytest.approx(1.0)
