"""Effector sampling (Algorithm 1) and augmentation, against hand-computed cases."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION
from protores.kinematics import forward_kinematics, mirror_pose
from protores.rotations import geodesic_angle, quaternion_to_matrix, rotation_6d_to_matrix
from protores_training.dataset import load_split
from protores_training.sampling import (SamplingConfig, augment_poses, loss_weight_from_tolerance,
                                        make_training_batch, poses_from_arrays, sample_effectors,
                                        tolerance_from_lambda)


@pytest.fixture(scope="module")
def split(cmu_small_data):
    return load_split(cmu_small_data, "train")


def poses(split, count=64):
    idx = np.arange(count) % split.num_frames
    return poses_from_arrays(split.local_rotations[idx], split.root_positions[idx], split.skeleton)


def test_tolerance_formula_by_hand():
    lam = torch.tensor([0.0, 0.5, 0.9, 1.0], dtype=torch.float64)
    expected = torch.tensor([0.0, 0.1 * 0.5 ** 13, 0.1 * 0.9 ** 13, 0.1], dtype=torch.float64)
    torch.testing.assert_close(tolerance_from_lambda(lam), expected)
    assert float(tolerance_from_lambda(torch.tensor(0.5))) == pytest.approx(1.220703125e-05)


def test_loss_weight_formula_by_hand():
    sigma = torch.tensor([0.0, 1e-5, 1e-3, 0.002, 0.1])
    torch.testing.assert_close(loss_weight_from_tolerance(sigma), torch.tensor([1000.0, 1000.0, 1000.0, 500.0, 10.0]))
    torch.testing.assert_close(loss_weight_from_tolerance(torch.tensor([0.01]), max_weight=50.0), torch.tensor([50.0]))


def test_the_weight_cap_is_refinements_tolerance_floor():
    """One constant: training's largest loss weight is 1 / the floor refinement adds."""
    from protores.effectors import TOLERANCE_FLOOR
    from protores.refine import RefineSettings

    assert RefineSettings().tolerance_floor == TOLERANCE_FLOOR == 1e-3
    assert SamplingConfig().max_weight == 1.0 / TOLERANCE_FLOOR
    assert loss_weight_from_tolerance(torch.tensor([0.0, 1e-4, 0.5])).tolist() == pytest.approx([1000.0, 1000.0, 2.0])


def test_noiseless_effectors_are_exact_and_look_at_targets_lie_on_the_ray(split):
    p = poses(split)
    config = SamplingConfig(sigma_max=0.0, min_positions=0)
    effectors, weights = sample_effectors(p, 12, torch.Generator().manual_seed(0), config)
    assert bool((effectors.tolerances == 0).all()) and bool((weights == 1000.0).all())
    rows = torch.arange(64).unsqueeze(-1)
    g_pos = p.global_positions[rows, effectors.joint_ids]
    g_rot = p.global_rotations[rows, effectors.joint_ids]
    pos, rot, look = (effectors.types == k for k in (POSITION, ROTATION, LOOK_AT))
    assert pos.sum() > 50 and rot.sum() > 50 and look.sum() > 50
    torch.testing.assert_close(effectors.data[..., :3][pos], g_pos[pos])
    assert bool((effectors.data[..., 3:][pos] == 0).all())
    angle = geodesic_angle(rotation_6d_to_matrix(effectors.data), g_rot)[rot]
    assert float(angle.max()) < 1e-3
    # look-at: target - joint is parallel to (and along) the joint's world aim G d
    direction = effectors.look_at_directions[look]
    torch.testing.assert_close(direction.norm(dim=-1), torch.ones(int(look.sum())))
    aim = (g_rot[look] @ direction.unsqueeze(-1)).squeeze(-1)
    offset = effectors.look_at_targets[look] - g_pos[look]
    distance = offset.norm(dim=-1)
    assert float(distance.min()) >= 1e-3 - 1e-6
    torch.testing.assert_close(offset / distance.unsqueeze(-1), aim, atol=1e-4, rtol=0)


def test_noise_has_the_tolerance_std(split):
    p = poses(split, 512)
    # eta = 0 makes every sigma exactly sigma_max, so the noise std is known
    config = SamplingConfig(sigma_max=0.05, eta=0.0, min_positions=0)
    effectors, weights = sample_effectors(p, 16, torch.Generator().manual_seed(1), config)
    torch.testing.assert_close(effectors.tolerances, torch.full_like(effectors.tolerances, 0.05))
    torch.testing.assert_close(weights, torch.full_like(weights, 20.0))
    rows = torch.arange(512).unsqueeze(-1)
    pos = effectors.types == POSITION
    noise = effectors.data[..., :3][pos] - p.global_positions[rows, effectors.joint_ids][pos]
    assert float(noise.std()) == pytest.approx(0.05, rel=0.05)
    assert abs(float(noise.mean())) < 0.005
    rot = effectors.types == ROTATION
    angle = geodesic_angle(rotation_6d_to_matrix(effectors.data), p.global_rotations[rows, effectors.joint_ids])[rot]
    # three independent N(0, s^2) Euler angles: E[angle^2] ~ 3 s^2 for small s
    assert float((angle ** 2).mean()) == pytest.approx(3 * 0.05 ** 2, rel=0.1)
    look = effectors.types == LOOK_AT
    g_rot = p.global_rotations[rows, effectors.joint_ids][look]
    aim = (g_rot @ effectors.look_at_directions[look].unsqueeze(-1)).squeeze(-1)
    offset = effectors.look_at_targets[look] - p.global_positions[rows, effectors.joint_ids][look]
    off_ray = offset - (offset * aim).sum(-1, keepdim=True) * aim  # 2 of the 3 noise components
    assert float((off_ray ** 2).sum(-1).mean()) == pytest.approx(2 * 0.05 ** 2, rel=0.1)


def test_joint_ids_types_and_counts(split):
    gen = torch.Generator().manual_seed(2)
    counts = set()
    for _ in range(40):
        batch = make_training_batch(split.local_rotations[:32], split.root_positions[:32], split.skeleton, gen)
        e = batch.effectors
        n = e.num_effectors
        counts.add(n)
        assert 3 <= n <= 16
        assert all(len(set(row.tolist())) == n for row in e.joint_ids)  # without replacement
        assert bool((e.types[:, :3] == POSITION).all())  # the authors' three positional anchors
        assert bool((e.weights == 1).all()) and bool((e.joint_ids < split.skeleton.num_joints).all())
    assert len(counts) > 6


def test_same_seed_same_batch(split):
    make = lambda seed: make_training_batch(split.local_rotations[:16], split.root_positions[:16],
                                            split.skeleton, torch.Generator().manual_seed(seed))
    a, b, c = make(7), make(7), make(8)
    assert torch.equal(a.effectors.data, b.effectors.data) and torch.equal(a.poses.global_positions, b.poses.global_positions)
    assert not (a.effectors.data.shape == c.effectors.data.shape and torch.equal(a.effectors.data, c.effectors.data))


def test_mirror_augmentation_uses_fk_on_the_training_skeleton(split):
    skeleton = split.skeleton
    local = quaternion_to_matrix(torch.as_tensor(split.local_rotations[:20]))
    root = torch.as_tensor(split.root_positions[:20])
    out = augment_poses(local, root, skeleton, torch.Generator().manual_seed(0), mirror_probability=1.0,
                        rotate_vertical=False)
    m_local, m_root = mirror_pose(local, root, skeleton)
    torch.testing.assert_close(out.local_rotations, m_local)
    torch.testing.assert_close(out.root_positions, m_root)
    _, expected = forward_kinematics(m_local, m_root, skeleton.offsets, skeleton.parents)
    torch.testing.assert_close(out.global_positions, expected)
    # bones keep the training skeleton's lengths
    parents = torch.tensor(skeleton.parents[1:])
    lengths = (out.global_positions[:, 1:] - out.global_positions[:, parents]).norm(dim=-1)
    torch.testing.assert_close(lengths, torch.as_tensor(skeleton.bone_lengths()[1:], dtype=torch.float32).expand_as(lengths),
                               atol=1e-5, rtol=0)
    # a mirrored pose really is different (the left hand is now roughly where the right was)
    assert float((out.global_positions - poses(split, 20).global_positions).abs().max()) > 0.05


def test_vertical_rotation_keeps_heights_and_shape(split):
    p = poses(split, 20)
    out = augment_poses(p.local_rotations, p.root_positions, split.skeleton, torch.Generator().manual_seed(3),
                        mirror_probability=0.0, rotate_vertical=True)
    torch.testing.assert_close(out.global_positions[..., 1], p.global_positions[..., 1], atol=1e-5, rtol=0)
    torch.testing.assert_close(out.global_positions.norm(dim=-1).pow(2) - out.global_positions[..., 1] ** 2,
                               p.global_positions.norm(dim=-1).pow(2) - p.global_positions[..., 1] ** 2,
                               atol=1e-4, rtol=0)
    assert float((out.global_positions - p.global_positions).abs().max()) > 0.1
