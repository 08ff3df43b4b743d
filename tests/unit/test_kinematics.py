"""protores.kinematics: FK against a plain loop, and its symmetries on real poses.

The real poses and rigs are one committed clip of each (conftest's ``cmu_clip`` and
``bandai_clip``, ``tests/data``): a runtime test, it needs neither the motion capture nor
the training package."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from protores import kinematics
from protores.kinematics import (
    forward_kinematics,
    joint_mirror_reflections,
    mirror_pose,
    mirror_positions,
    rotate_pose_about_vertical,
)
from protores.rotations import quaternion_to_matrix
from protores.skeleton import Skeleton


def random_pose(skeleton: Skeleton, batch: int, seed: int = 0):
    generator = torch.Generator().manual_seed(seed)
    q = torch.randn(batch, skeleton.num_joints, 4, generator=generator, dtype=torch.float64)
    root = torch.randn(batch, 3, generator=generator, dtype=torch.float64)
    return quaternion_to_matrix(q), root


def fk_by_homogeneous_matrices(local_rotations, root, skeleton):
    """Reference FK: one 4x4 matrix product per joint and pose (plain numpy loop)."""
    out = np.zeros(local_rotations.shape[:2] + (3,))
    for b in range(local_rotations.shape[0]):
        world = []
        for j, parent in enumerate(skeleton.parents):
            local = np.eye(4)
            local[:3, :3] = local_rotations[b, j]
            local[:3, 3] = root[b] if parent < 0 else skeleton.offsets[j]
            world.append(local if parent < 0 else world[parent] @ local)
            out[b, j] = world[j][:3, 3]
    return out


@pytest.fixture(scope="module")
def cmu_poses(cmu_clip):
    """Skeleton, local rotations (F, J, 3, 3) and roots of CMU clip 09/09_02 (33 poses)."""
    return cmu_clip


def test_fk_matches_homogeneous_matrix_loop(cmu_skeleton):
    rotations, root = random_pose(cmu_skeleton, 16, seed=1)
    global_rotations, positions = forward_kinematics(rotations, root, cmu_skeleton.offsets, cmu_skeleton.parents)
    expected = fk_by_homogeneous_matrices(rotations.numpy(), root.numpy(), cmu_skeleton)
    assert np.allclose(positions.numpy(), expected, atol=1e-12)
    # a child's world rotation is its parent's times its local one
    for j, parent in enumerate(cmu_skeleton.parents[1:], start=1):
        assert torch.allclose(global_rotations[:, j], global_rotations[:, parent] @ rotations[:, j])


def test_fk_identity_pose_places_joints_at_summed_offsets(cmu_skeleton):
    rotations = torch.eye(3, dtype=torch.float64).expand(1, cmu_skeleton.num_joints, 3, 3)
    root = torch.tensor([[0.5, 1.0, -2.0]], dtype=torch.float64)
    _, positions = forward_kinematics(rotations, root, cmu_skeleton.offsets, cmu_skeleton.parents)
    expected = np.zeros((cmu_skeleton.num_joints, 3))
    expected[0] = root[0].numpy()
    for j, parent in enumerate(cmu_skeleton.parents[1:], start=1):
        expected[j] = expected[parent] + cmu_skeleton.offsets[j]
    assert np.allclose(positions[0].numpy(), expected, atol=1e-12)


def test_fk_keeps_bone_lengths_and_batch_shape(cmu_skeleton):
    rotations, root = random_pose(cmu_skeleton, 12, seed=2)
    rotations, root = rotations.reshape(3, 4, cmu_skeleton.num_joints, 3, 3), root.reshape(3, 4, 3)
    global_rotations, positions = forward_kinematics(rotations, root, cmu_skeleton.offsets, cmu_skeleton.parents)
    assert positions.shape == (3, 4, cmu_skeleton.num_joints, 3)
    assert global_rotations.shape == (3, 4, cmu_skeleton.num_joints, 3, 3)
    parents = cmu_skeleton.parents
    lengths = (positions[..., 1:, :] - positions[..., parents[1:], :]).norm(dim=-1)
    assert torch.allclose(lengths, torch.from_numpy(cmu_skeleton.bone_lengths()[1:]).expand_as(lengths), atol=1e-12)


def test_fk_rejects_mismatched_skeleton(cmu_skeleton):
    rotations, root = random_pose(cmu_skeleton, 2)
    with pytest.raises(ValueError, match="joints"):
        forward_kinematics(rotations[:, :-1], root, cmu_skeleton.offsets, cmu_skeleton.parents)


@pytest.mark.parametrize("poses_fixture", ["cmu_poses", "bandai_poses"])
def test_mirroring_twice_is_identity(request, poses_fixture):
    skeleton, rotations, root = request.getfixturevalue(poses_fixture)
    once = mirror_pose(rotations, root, skeleton)
    twice = mirror_pose(*once, skeleton)
    assert not torch.allclose(once[0], rotations)
    assert torch.allclose(twice[0], rotations, atol=1e-12) and torch.allclose(twice[1], root)


@pytest.fixture(scope="module")
def bandai_poses(bandai_clip):
    """The same of Bandai clip dash_giant_001 (34 poses)."""
    return bandai_clip


def symmetrised(skeleton: Skeleton) -> Skeleton:
    """The rig made exactly mirror-symmetric: each offset averaged with its twin's image."""
    reflections = joint_mirror_reflections(skeleton)
    twin = skeleton.mirror_index
    offsets = skeleton.offsets.copy()
    for c in range(1, skeleton.num_joints):
        parent = skeleton.parents[c]
        offsets[c] = 0.5 * (skeleton.offsets[c] + reflections[parent] @ skeleton.offsets[twin[c]])
    return Skeleton(skeleton.names, skeleton.parents, offsets, skeleton.mirror_pairs)


def test_joint_mirror_reflections_of_the_shared_rigs(cmu_skeleton, bandai_skeleton):
    s = np.diag([-1.0, 1.0, 1.0])
    assert np.array_equal(joint_mirror_reflections(cmu_skeleton), np.broadcast_to(s, (cmu_skeleton.num_joints, 3, 3)))
    bandai = bandai_skeleton
    axes = ["xyz"[int(np.argmin(np.diag(t)))] for t in joint_mirror_reflections(bandai)]
    # Bandai's bones run along local X: the spine's frames mirror by negating z, the
    # hips' by negating y, the limbs' (twins pointing along +X and -X) by negating x
    assert axes[bandai.index("Spine")] == axes[bandai.index("Head")] == "z"
    assert axes[bandai.index("Hips")] == "y"
    assert axes[bandai.index("Hand_L")] == axes[bandai.index("Foot_R")] == "x"


@pytest.mark.parametrize("poses_fixture", ["cmu_poses", "bandai_poses"])
def test_fk_commutes_with_mirroring_on_a_symmetric_rig(request, poses_fixture):
    skeleton, rotations, root = request.getfixturevalue(poses_fixture)
    rig = symmetrised(skeleton)
    global_rotations, positions = forward_kinematics(rotations, root, rig.offsets, rig.parents)
    m_rotations, m_root = mirror_pose(rotations, root, rig)
    m_global, m_positions = forward_kinematics(m_rotations, m_root, rig.offsets, rig.parents)
    assert torch.allclose(m_positions, mirror_positions(positions, rig), atol=1e-10)
    # world rotations: twin j' gets S G_j T_j
    s = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))
    reflections = torch.from_numpy(joint_mirror_reflections(rig))
    perm = torch.as_tensor(rig.mirror_index)
    assert torch.allclose(m_global, s @ global_rotations[:, perm] @ reflections, atol=1e-10)


@pytest.mark.parametrize("poses_fixture, asymmetry", [("cmu_poses", 0.006), ("bandai_poses", 0.001)])
def test_mirrored_pose_on_the_real_rig_is_the_mirror_up_to_its_asymmetry(request, poses_fixture, asymmetry):
    skeleton, rotations, root = request.getfixturevalue(poses_fixture)
    _, positions = forward_kinematics(rotations, root, skeleton.offsets, skeleton.parents)
    m_rotations, m_root = mirror_pose(rotations, root, skeleton)
    _, m_positions = forward_kinematics(m_rotations, m_root, skeleton.offsets, skeleton.parents)
    gap = (m_positions - mirror_positions(positions, skeleton)).norm(dim=-1).max()
    assert gap < asymmetry
    # negating quaternion y and z (S R S) alone is only right for world-aligned frames
    s = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))
    naive = s @ rotations.index_select(-3, torch.as_tensor(skeleton.mirror_index)) @ s
    _, naive_positions = forward_kinematics(naive, m_root, skeleton.offsets, skeleton.parents)
    naive_gap = (naive_positions - mirror_positions(positions, skeleton)).norm(dim=-1).max()
    assert (naive_gap < asymmetry) == (poses_fixture == "cmu_poses")


def test_cmu_mirror_on_the_mirrored_skeleton_is_exact(cmu_poses):
    skeleton, rotations, root = cmu_poses
    _, positions = forward_kinematics(rotations, root, skeleton.offsets, skeleton.parents)
    mirrored_skeleton = skeleton.mirrored()
    m_rotations, m_root = mirror_pose(rotations, root, skeleton)
    _, m_positions = forward_kinematics(m_rotations, m_root, mirrored_skeleton.offsets, mirrored_skeleton.parents)
    assert torch.allclose(m_positions, mirror_positions(positions, skeleton), atol=1e-10)


def test_mirrored_positions_swap_hands(cmu_poses):
    skeleton, rotations, root = cmu_poses
    _, positions = forward_kinematics(rotations, root, skeleton.offsets, skeleton.parents)
    mirrored = mirror_positions(positions, skeleton)
    left, right = skeleton.index("lHand"), skeleton.index("rHand")
    assert torch.allclose(mirrored[:, left, 0], -positions[:, right, 0])
    assert torch.allclose(mirrored[:, left, 1:], positions[:, right, 1:])


@pytest.mark.parametrize("angle", [0.3, -2.0, math.pi])
def test_fk_commutes_with_vertical_rotation(cmu_poses, angle):
    skeleton, rotations, root = cmu_poses
    global_rotations, positions = forward_kinematics(rotations, root, skeleton.offsets, skeleton.parents)
    r_rotations, r_root = rotate_pose_about_vertical(rotations, root, torch.tensor(angle, dtype=torch.float64))
    r_global, r_positions = forward_kinematics(r_rotations, r_root, skeleton.offsets, skeleton.parents)
    c, s = math.cos(angle), math.sin(angle)
    ry = torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=torch.float64)
    assert torch.allclose(r_positions, positions @ ry.T, atol=1e-10)
    assert torch.allclose(r_global, ry @ global_rotations, atol=1e-10)
    # heights do not change under a turn about Y
    assert torch.allclose(r_positions[..., 1], positions[..., 1], atol=1e-12)


def test_vertical_rotation_per_pose_angles(cmu_poses):
    skeleton, rotations, root = cmu_poses
    angles = torch.linspace(-3.0, 3.0, rotations.shape[0], dtype=torch.float64)
    r_rotations, r_root = rotate_pose_about_vertical(rotations, root, angles)
    back_rotations, back_root = rotate_pose_about_vertical(r_rotations, r_root, -angles)
    assert torch.allclose(back_rotations, rotations, atol=1e-12) and torch.allclose(back_root, root, atol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_large_batch_path_equals_small_batch_path(cmu_skeleton, dtype):
    # FK switches to an elementwise layout for large CPU batches without autograd;
    # both must give the same numbers (and batch shapes) as the per-pose path.
    rotations, root = random_pose(cmu_skeleton, 2100, seed=5)
    rotations, root = rotations.to(dtype).reshape(3, 700, cmu_skeleton.num_joints, 3, 3), root.to(dtype).reshape(3, 700, 3)
    big = forward_kinematics(rotations, root, cmu_skeleton.offsets, cmu_skeleton.parents)
    small = [forward_kinematics(rotations[i, k:k + 100], root[i, k:k + 100], cmu_skeleton.offsets, cmu_skeleton.parents)
             for i in range(3) for k in range(0, 700, 100)]
    small_rotations = torch.cat([s[0] for s in small]).reshape(big[0].shape)
    small_positions = torch.cat([s[1] for s in small]).reshape(big[1].shape)
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    assert big[0].shape == (3, 700, cmu_skeleton.num_joints, 3, 3) and big[1].shape == (3, 700, cmu_skeleton.num_joints, 3)
    assert torch.allclose(big[0], small_rotations, atol=tol) and torch.allclose(big[1], small_positions, atol=tol)
    expected = fk_by_homogeneous_matrices(rotations[0, :5].double().numpy(), root[0, :5].double().numpy(), cmu_skeleton)
    assert np.allclose(big[1][0, :5].double().numpy(), expected, atol=tol * 10)
    # with autograd on, gradients flow (the matmul path is used)
    leaf = rotations.detach().clone().requires_grad_(True)
    forward_kinematics(leaf, root, cmu_skeleton.offsets, cmu_skeleton.parents)[1].sum().backward()
    assert leaf.grad is not None and torch.isfinite(leaf.grad).all()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("batch_shape", [(), (1,), (1, 1)])
def test_one_pose_path_equals_per_joint_path(cmu_skeleton, dtype, batch_shape):
    # One pose without autograd (a served request) takes pointer doubling: a few 4 x 4
    # products instead of one step per joint. Same numbers, same shapes.
    rotations, root = random_pose(cmu_skeleton, 1, seed=11)
    rotations = rotations.to(dtype).reshape(batch_shape + rotations.shape[1:])
    root = root.to(dtype).reshape(batch_shape + (3,))
    assert kinematics._use_doubling(rotations, root)
    with torch.no_grad():
        doubled = forward_kinematics(rotations, root, cmu_skeleton.offsets, cmu_skeleton.parents)
    leaf = rotations.clone().requires_grad_(True)  # autograd on: the per-joint path
    assert not kinematics._use_doubling(leaf, root)
    per_joint = forward_kinematics(leaf, root, cmu_skeleton.offsets, cmu_skeleton.parents)
    tol = 1e-6 if dtype == torch.float32 else 1e-12
    for got, expected in zip(doubled, per_joint):
        assert got.shape == expected.shape
        assert torch.allclose(got, expected.detach(), atol=tol, rtol=0)
    reference = fk_by_homogeneous_matrices(rotations.reshape((1,) + rotations.shape[-3:]).double().numpy(),
                                           root.reshape(1, 3).double().numpy(), cmu_skeleton)
    assert np.allclose(doubled[1].reshape(1, -1, 3).double().numpy(), reference, atol=tol * 10)


@pytest.mark.parametrize("num_joints", [1, 2, 40])
def test_one_pose_path_on_a_lone_root_and_a_long_chain(num_joints):
    # depth 0 (the root alone), 1, and 39 (six doubling steps)
    parents = [-1] + list(range(num_joints - 1))
    offsets = torch.randn(num_joints, 3, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    q = torch.randn(1, num_joints, 4, generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    rotations, root = quaternion_to_matrix(q), torch.tensor([[0.5, 1.0, -0.25]], dtype=torch.float64)
    with torch.no_grad():
        doubled = forward_kinematics(rotations, root, offsets, parents)
    per_joint = forward_kinematics(rotations.clone().requires_grad_(True), root, offsets, parents)
    # frames j -> world take depth + 1 <= num_joints hops; each step doubles the hop
    assert len(kinematics._doubling_steps(parents)) == math.ceil(math.log2(num_joints))
    for got, expected in zip(doubled, per_joint):
        assert torch.allclose(got, expected.detach(), atol=1e-12, rtol=0)
