"""Metric functions on hand-made cases with known answers."""
import math

import pytest
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch, effector_errors
from protores.rotations import axis_angle_to_matrix, matrix_to_rotation_6d
from protores_training.metrics import (
    MetricAccumulator,
    fk_squared_error,
    local_geodesic,
    look_at_errors_deg,
    pose_metric_samples,
    position_effector_errors_mm,
    root_squared_error,
    rotation_effector_errors_deg,
    summarize,
)


def _random_rotations(shape, seed=0):
    g = torch.Generator().manual_seed(seed)
    return axis_angle_to_matrix(torch.randn(*shape, 3, generator=g, dtype=torch.float64))


def _batch(joint_ids, types, data, tolerances=None, weights=None):
    joint_ids = torch.as_tensor(joint_ids)
    shape = joint_ids.shape
    return EffectorBatch(
        joint_ids,
        torch.as_tensor(types),
        torch.as_tensor(data, dtype=torch.float64),
        torch.zeros(shape, dtype=torch.float64) if tolerances is None else torch.as_tensor(tolerances, dtype=torch.float64),
        torch.ones(shape, dtype=torch.float64) if weights is None else torch.as_tensor(weights, dtype=torch.float64),
    )


def test_pose_equal_to_truth_scores_zero():
    local = _random_rotations((4, 5))
    glob = _random_rotations((4, 5), seed=1)
    root = torch.randn(4, 3, dtype=torch.float64)
    positions = torch.randn(4, 5, 3, dtype=torch.float64)
    data = torch.cat((positions[:, :2], torch.zeros(4, 2, 3, dtype=torch.float64)), -1)
    rot6 = matrix_to_rotation_6d(glob[:, 3:4])
    effectors = _batch([[0, 1, 3]] * 4, [[POSITION, POSITION, ROTATION]] * 4, torch.cat((data, rot6), 1))
    s = summarize(pose_metric_samples(effectors, root, local, glob, positions, root, local, positions))
    for key in ("root_mse", "fk_mse", "position_effector_mm_mean", "position_effector_mm_p95"):
        assert s[key] == pytest.approx(0.0, abs=1e-12), key
    assert s["local_geodesic"] == pytest.approx(0.0, abs=1e-6)
    assert s["rotation_effector_deg_mean"] == pytest.approx(0.0, abs=1e-4)
    assert s["look_at_deg_mean"] is None  # no look-at effector to score
    assert s["num_poses"] == 4


def test_known_root_and_fk_errors():
    root = torch.zeros(2, 3, dtype=torch.float64)
    shift = torch.tensor([0.01, 0.02, 0.03], dtype=torch.float64)
    assert root_squared_error(root + shift, root).tolist() == pytest.approx([14e-4 / 3] * 2)
    positions = torch.zeros(2, 4, 3, dtype=torch.float64)
    moved = positions.clone()
    moved[:, 1, 0] = 0.02  # one joint of four off by 2 cm along x
    assert fk_squared_error(moved, positions).tolist() == pytest.approx([4e-4 / 12] * 2)


def test_known_rotation_error_gives_known_angle():
    truth = _random_rotations((3, 6))
    pred = truth.clone()
    angle = math.radians(30.0)
    delta = axis_angle_to_matrix(torch.tensor([0.0, angle, 0.0], dtype=torch.float64))
    pred[:, 2] = truth[:, 2] @ delta  # one joint of six off by 30°
    assert local_geodesic(pred, truth).tolist() == pytest.approx([angle / 6] * 3, rel=1e-9)


def test_position_effector_distance_strict_only_and_weighted():
    positions = torch.zeros(1, 3, 3, dtype=torch.float64)
    data = torch.zeros(1, 4, 6, dtype=torch.float64)
    data[0, 0, 0] = 0.005  # 5 mm
    data[0, 1, 1] = 0.012  # 12 mm
    data[0, 2, 2] = 0.5  # not strict: ignored
    data[0, 3, 2] = 0.9  # weight 0 (padding): ignored
    effectors = _batch([[0, 1, 2, 2]], [[POSITION] * 4], data, tolerances=[[0, 0, 0.05, 0]], weights=[[1, 1, 1, 0]])
    errors = position_effector_errors_mm(effectors, positions)
    assert sorted(errors.tolist()) == pytest.approx([5.0, 12.0])
    assert position_effector_errors_mm(effectors, positions, strict_only=False).numel() == 3


def test_rotation_effector_error_degrees():
    glob = _random_rotations((2, 3))
    target = glob[:, 1] @ axis_angle_to_matrix(torch.tensor([math.radians(10.0), 0.0, 0.0], dtype=torch.float64))
    effectors = _batch([[1], [1]], [[ROTATION], [ROTATION]], matrix_to_rotation_6d(target).unsqueeze(1))
    assert rotation_effector_errors_deg(effectors, glob).tolist() == pytest.approx([10.0, 10.0], rel=1e-6)


def test_look_at_error_degrees():
    glob = torch.eye(3, dtype=torch.float64).expand(3, 2, 3, 3).clone()
    positions = torch.zeros(3, 2, 3, dtype=torch.float64)
    positions[:, 1] = torch.tensor([0.0, 1.0, 0.0])
    # joint 1 aims along its local +z (= world +z here); targets: straight ahead,
    # 90° to the side, and 45° up.
    targets = torch.tensor([[0.0, 1.0, 2.0], [3.0, 1.0, 0.0], [0.0, 2.0, 1.0]], dtype=torch.float64)
    data = torch.cat((targets, torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand(3, 3)), -1).unsqueeze(1)
    effectors = _batch([[1]] * 3, [[LOOK_AT]] * 3, data)
    assert look_at_errors_deg(effectors, glob, positions).tolist() == pytest.approx([0.0, 90.0, 45.0], abs=1e-6)


def _met_effectors(count=64, seed=1):
    """``count`` poses of 3 joints whose position, rotation and look-at effectors (one of
    each, on random joints) are met exactly, up to float64 rounding."""
    g = torch.Generator().manual_seed(seed)
    rotations = _random_rotations((count, 3), seed)
    positions = torch.randn(count, 3, 3, generator=g, dtype=torch.float64)
    joints = torch.randint(0, 3, (count, 3), generator=g)
    index = torch.arange(count)
    direction = torch.nn.functional.normalize(torch.randn(count, 3, generator=g, dtype=torch.float64), dim=-1)
    aim = (rotations[index, joints[:, 2]] @ direction[..., None])[..., 0]
    rows = torch.stack((
        torch.cat((positions[index, joints[:, 0]], torch.zeros(count, 3, dtype=torch.float64)), -1),
        matrix_to_rotation_6d(rotations[index, joints[:, 1]]),
        torch.cat((positions[index, joints[:, 2]] + 2.7 * aim, direction), -1),
    ), dim=1)
    return _batch(joints, [[POSITION, ROTATION, LOOK_AT]] * count, rows), rotations, positions


def test_met_effectors_read_as_zero_not_as_rounding_noise():
    # acos of a cosine rounded to 1 - 1e-16 reads about 1.5e-8 rad; atan2 reads ~1e-16.
    effectors, rotations, positions = _met_effectors()
    errors = effector_errors(rotations, positions, effectors)
    assert errors[:, 0].max().item() < 1e-12  # metres
    assert errors[:, 1].max().item() < 1e-9  # radians (geodesic_angle keeps a 1e-10 floor for its gradient)
    assert errors[:, 2].max().item() < 1e-12  # radians


def test_metrics_are_the_shared_effector_errors_in_mm_and_degrees():
    effectors, rotations, positions = _met_effectors(seed=2)
    turned = rotations @ axis_angle_to_matrix(torch.tensor([0.0, 0.3, 0.0], dtype=torch.float64))
    moved = positions + 0.01
    errors = effector_errors(turned, moved, effectors)
    assert torch.equal(position_effector_errors_mm(effectors, moved), errors[:, 0] * 1000.0)
    assert torch.equal(rotation_effector_errors_deg(effectors, turned), torch.rad2deg(errors[:, 1]))
    assert torch.equal(look_at_errors_deg(effectors, turned, moved), torch.rad2deg(errors[:, 2]))


def test_pooling_is_concatenation():
    samples = []
    for offset, count in ((0.01, 1), (0.03, 3)):
        root_pred = torch.full((count, 3), offset, dtype=torch.float64)
        local = torch.eye(3, dtype=torch.float64).expand(count, 2, 3, 3)
        pos = torch.zeros(count, 2, 3, dtype=torch.float64)
        eff = _batch([[0]] * count, [[POSITION]] * count, torch.zeros(count, 1, 6))
        samples.append(pose_metric_samples(eff, root_pred, local, local, pos, torch.zeros(count, 3), local, pos))
    pooled = MetricAccumulator(samples).summary()
    assert pooled["num_poses"] == 4
    assert pooled["root_mse"] == pytest.approx((1 * 1e-4 + 3 * 9e-4) / 4)
    assert pooled["position_effector_mm_p95"] == pytest.approx(0.0)
    assert pooled["rotation_effector_deg_mean"] is None
