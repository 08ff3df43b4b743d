"""Contract tests of the ProtoRes network (protores.networks.protores), on the real CMU skeleton.

The poses the requests are taken from are a real CMU clip committed in ``tests/data``
(conftest's ``cmu_clip``), and the requests are built here from their FK: a runtime test,
it needs neither the motion capture nor the training package (whose effector sampler
tests/training/test_sampling.py covers).
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch
from protores.kinematics import forward_kinematics
from protores.networks import (ARCHITECTURES, PRESETS, ModelOutput, ProtoRes, count_parameters,
                            register_architecture, resolve_config, weighted_mean_rows)
from protores.errors import ProtoresError
from protores.rotations import matrix_to_rotation_6d
from protores.skeleton import Skeleton


@pytest.fixture(scope="module")
def clip(cmu_clip):
    """Skeleton, local rotations (F, 19, 3, 3) and roots (F, 3) of CMU clip 09/09_02."""
    return cmu_clip


@pytest.fixture(scope="module")
def skeleton(clip):
    return clip[0]


@pytest.fixture(scope="module")
def model(skeleton):
    torch.manual_seed(0)
    return ProtoRes(resolve_config({"width": 64, "layers": 2, "encoder_blocks": 3}), skeleton).eval()


def effectors_for(clip, seed=0, n=8, batch=6, min_positions=3):
    """``batch`` requests of ``n`` effectors on every third frame of the clip: distinct
    joints per request, the first ``min_positions`` positions and the rest a seeded mix of
    positions, rotations and look-ats (aim 0.5-2 m along a random joint-frame direction),
    each exactly the pose's FK, with seeded tolerances in [0, 0.1) and weight 1."""
    skeleton, local, root = clip
    gen = torch.Generator().manual_seed(seed)
    frames = torch.arange(batch) * 3
    g_rot, g_pos = forward_kinematics(local[frames], root[frames], skeleton.offsets, skeleton.parents)
    joint_ids = torch.rand(batch, skeleton.num_joints, generator=gen).argsort(dim=1)[:, :n]
    types = torch.tensor([POSITION, ROTATION, LOOK_AT])[torch.randint(0, 3, (batch, n), generator=gen)]
    types[:, :min_positions] = POSITION
    rows = torch.arange(batch).unsqueeze(-1)
    joint_pos, joint_rot = g_pos[rows, joint_ids], g_rot[rows, joint_ids]
    direction = torch.nn.functional.normalize(torch.randn(batch, n, 3, generator=gen, dtype=torch.float64), dim=-1)
    distance = 0.5 + 1.5 * torch.rand(batch, n, 1, generator=gen, dtype=torch.float64)
    target = joint_pos + distance * (joint_rot @ direction.unsqueeze(-1)).squeeze(-1)
    kind = types.unsqueeze(-1)
    data = torch.where(kind == POSITION, torch.cat((joint_pos, torch.zeros_like(joint_pos)), dim=-1),
                       torch.where(kind == ROTATION, matrix_to_rotation_6d(joint_rot),
                                   torch.cat((target, direction), dim=-1)))
    tolerances = 0.1 * torch.rand(batch, n, generator=gen)
    return EffectorBatch(joint_ids, types, data.float(), tolerances, torch.ones(batch, n))


def test_effectors_for_builds_what_it_says(clip):
    """The helper's requests: exact FK targets, distinct joints, the kinds asked for."""
    skeleton, local, root = clip
    e = effectors_for(clip, seed=4, n=12, min_positions=3)
    assert e.joint_ids.shape == (6, 12) and e.data.dtype == torch.float32
    assert all(len(set(row.tolist())) == 12 for row in e.joint_ids)
    assert bool((e.types[:, :3] == POSITION).all()) and bool((e.types == ROTATION).any()) and bool((e.types == LOOK_AT).any())
    g_rot, g_pos = forward_kinematics(local[::3][:6], root[::3][:6], skeleton.offsets, skeleton.parents)
    rows = torch.arange(6).unsqueeze(-1).expand(6, 12)
    pos, rot, look = (e.types == k for k in (POSITION, ROTATION, LOOK_AT))
    torch.testing.assert_close(e.positions[pos], g_pos[rows, e.joint_ids][pos].float())
    torch.testing.assert_close(e.rotation_matrices[rot], g_rot[rows, e.joint_ids][rot].float(), atol=1e-6, rtol=0)
    # a look-at target lies along the joint's world aim of its direction
    aim = (g_rot[rows, e.joint_ids][look].float() @ e.look_at_directions[look].unsqueeze(-1)).squeeze(-1)
    offset = e.look_at_targets[look] - g_pos[rows, e.joint_ids][look].float()
    torch.testing.assert_close(torch.nn.functional.normalize(offset, dim=-1), aim, atol=1e-5, rtol=0)


def close(a: ModelOutput, b: ModelOutput, atol=1e-5):
    for name in ("gpd_positions", "local_rotations", "root_positions", "global_rotations", "global_positions"):
        torch.testing.assert_close(getattr(a, name), getattr(b, name), atol=atol, rtol=0)


def test_output_shapes_and_fk(model, clip, skeleton):
    e = effectors_for(clip)
    out = model(e)
    j = skeleton.num_joints
    assert out.gpd_positions.shape == (6, j, 3) and out.local_rotations.shape == (6, j, 3, 3)
    assert out.root_positions.shape == (6, 3) and out.global_rotations.shape == (6, j, 3, 3)
    g_rot, g_pos = forward_kinematics(out.local_rotations, out.root_positions, skeleton.offsets,
                                      skeleton.parents)
    torch.testing.assert_close(out.global_positions, g_pos)
    torch.testing.assert_close(out.global_rotations, g_rot)
    torch.testing.assert_close(out.root_positions, out.gpd_positions[:, 0])
    eye = torch.eye(3).expand_as(out.local_rotations)
    torch.testing.assert_close(out.local_rotations @ out.local_rotations.transpose(-1, -2), eye, atol=1e-5, rtol=0)


def test_effector_order_does_not_matter(model, clip):
    e = effectors_for(clip, n=10)
    perm = torch.randperm(10, generator=torch.Generator().manual_seed(3))
    shuffled = EffectorBatch(e.joint_ids[:, perm], e.types[:, perm], e.data[:, perm],
                             e.tolerances[:, perm], e.weights[:, perm])
    close(model(e), model(shuffled))
    # a different set does change the answer (so the check above can fail)
    fewer = EffectorBatch(e.joint_ids[:, :5], e.types[:, :5], e.data[:, :5], e.tolerances[:, :5], e.weights[:, :5])
    assert (model(fewer).global_positions - model(e).global_positions).abs().max() > 1e-4


def test_weight_zero_padding_changes_nothing(model, clip, skeleton):
    e = effectors_for(clip, n=5)
    pad = 7
    garbage = torch.randn(6, pad, 6, generator=torch.Generator().manual_seed(1)) * 10
    padded = EffectorBatch(
        torch.cat((e.joint_ids, torch.randint(0, skeleton.num_joints, (6, pad))), dim=1),
        torch.cat((e.types, torch.randint(0, 3, (6, pad))), dim=1),
        torch.cat((e.data, garbage), dim=1),
        torch.cat((e.tolerances, torch.rand(6, pad)), dim=1),
        torch.cat((e.weights, torch.zeros(6, pad)), dim=1),
    )
    close(model(e), model(padded))
    # the same rows with weight 1 are not ignored
    padded.weights[:, 5:] = 1.0
    assert (model(padded).global_positions - model(e).global_positions).abs().max() > 1e-3


def test_requests_of_different_sizes_batch_through_padding(model, clip):
    a, b = effectors_for(clip, seed=1, n=4, batch=2), effectors_for(clip, seed=2, n=9, batch=3)
    joint = model(EffectorBatch.concatenate([a, b]))
    close(ModelOutput(*(t[:2] for t in vars(joint).values())), model(a))
    close(ModelOutput(*(t[2:] for t in vars(joint).values())), model(b))


def test_translation_moves_the_pose_and_keeps_local_rotations(model, clip):
    torch.manual_seed(5)
    e = effectors_for(clip, seed=4, n=12, min_positions=3)
    assert bool((e.types == LOOK_AT).any()) and bool((e.types == ROTATION).any())
    shift = torch.tensor([0.7, -0.3, 2.5])
    is_point = ((e.types == POSITION) | (e.types == LOOK_AT)).unsqueeze(-1).float()
    moved_data = e.data.clone()
    moved_data[..., :3] += shift * is_point
    moved = EffectorBatch(e.joint_ids, e.types, moved_data, e.tolerances, e.weights)
    out, out_moved = model(e), model(moved)
    torch.testing.assert_close(out_moved.local_rotations, out.local_rotations, atol=1e-5, rtol=0)
    torch.testing.assert_close(out_moved.global_positions, out.global_positions + shift, atol=1e-5, rtol=0)
    torch.testing.assert_close(out_moved.root_positions, out.root_positions + shift, atol=1e-5, rtol=0)
    torch.testing.assert_close(out_moved.gpd_positions, out.gpd_positions + shift, atol=1e-5, rtol=0)


@pytest.mark.parametrize("kind", [ROTATION, LOOK_AT])
def test_no_positional_effector_gives_finite_output(model, clip, kind):
    e = effectors_for(clip, seed=6, n=6, min_positions=0)
    e.types[:] = kind
    if kind == LOOK_AT:
        e.data[..., 3:] = torch.nn.functional.normalize(torch.randn(6, 6, 3), dim=-1)
    out = model(e)
    for value in vars(out).values():
        assert bool(torch.isfinite(value).all())
    # and gradients stay finite too (training can meet such a batch)
    model.train()
    try:
        model(e).global_positions.sum().backward()
    finally:
        model.eval()
    assert all(bool(torch.isfinite(p.grad).all()) for p in model.parameters() if p.grad is not None)
    model.zero_grad()


def test_all_weights_zero_is_finite(model, clip):
    e = effectors_for(clip, n=4)
    e.weights.zero_()
    assert all(bool(torch.isfinite(v).all()) for v in vars(model(e)).values())


def test_weighted_mean_rows_by_hand():
    values = torch.tensor([[[1.0, 2.0], [3.0, 6.0], [100.0, 100.0]]])
    weights = torch.tensor([[1.0, 3.0, 0.0]])
    torch.testing.assert_close(weighted_mean_rows(values, weights), torch.tensor([[2.5, 5.0]]))
    torch.testing.assert_close(weighted_mean_rows(values, torch.zeros(1, 3)), torch.zeros(1, 2))


def test_paper_preset_has_about_41m_parameters(skeleton):
    model = ProtoRes(resolve_config(preset="paper"), skeleton)
    n = count_parameters(model)
    # The paper reports about 41 M; this reading of its blocks (no unused backcast on a
    # stack's last block) gives 36.5 M on the 19-joint CMU rig.
    assert 35e6 < n < 43e6, n
    assert model.config["width"] == 1024 and model.config["encoder_blocks"] == 3 and model.config["layers"] == 3


def test_paper_preset_on_the_papers_rig_with_unused_backcasts_is_41m():
    """Where the gap to "about 41 M" comes from: the paper's rig has 64 joints (its
    section 3.3) and a stack's last block may carry a backcast layer nobody reads. Both
    together give 41.4 M, so the architecture itself matches the paper's count."""
    rig = Skeleton([f"joint{i}" for i in range(64)], [-1] + list(range(63)), np.full((64, 3), 0.1))
    model = ProtoRes(resolve_config(preset="paper"), rig)
    last_blocks = [model.encoder[-1], model.gpd.blocks[-1], model.ikd.blocks[-1]]
    assert all(block.backcast_skip is None for block in last_blocks)
    unused_backcasts = sum(count_parameters(torch.nn.Linear(block.linears[0].in_features, 1024))
                           for block in last_blocks)
    total = count_parameters(model) + unused_backcasts
    assert 40.5e6 < total < 42e6, total


def test_presets_and_config_errors(skeleton):
    assert set(PRESETS) >= {"paper", "small", "tiny"}
    sizes = [count_parameters(ProtoRes(resolve_config(preset=p), skeleton)) for p in ("tiny", "small", "medium")]
    assert sizes == sorted(sizes)
    with pytest.raises(ProtoresError, match="widht"):
        resolve_config({"widht": 3})
    with pytest.raises(ProtoresError, match="unknown preset"):
        resolve_config(preset="huge")


def test_registry():
    assert ARCHITECTURES["protores"] is ProtoRes
    with pytest.raises(ValueError):
        register_architecture("protores", torch.nn.Linear)


def test_several_effectors_on_one_joint(model, clip, skeleton):
    """Position and rotation on the same joint are both taken into account."""
    e = effectors_for(clip, seed=8, n=4, min_positions=4)
    hand = skeleton.index("rHand")
    e.joint_ids[:, 0] = hand
    both = EffectorBatch(torch.cat((e.joint_ids, torch.full((6, 1), hand)), 1),
                         torch.cat((e.types, torch.full((6, 1), ROTATION)), 1),
                         torch.cat((e.data, torch.tensor([[[0.0, 0, 1, 1, 0, 0]]]).expand(6, 1, 6)), 1),
                         torch.cat((e.tolerances, torch.zeros(6, 1)), 1), torch.cat((e.weights, torch.ones(6, 1)), 1))
    with torch.no_grad():
        out_both, out_pos = model(both), model(e)
    assert all(bool(torch.isfinite(v).all()) for v in vars(out_both).values())
    assert float((out_both.global_rotations - out_pos.global_rotations).abs().max()) > 1e-4
