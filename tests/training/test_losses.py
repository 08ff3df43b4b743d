"""Training losses against hand-computed values (a 4-joint chain, exact numbers)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch
from protores.kinematics import forward_kinematics
from protores.networks import ModelOutput
from protores.rotations import axis_rotation, matrix_to_rotation_6d
from protores.skeleton import Skeleton
from protores_training.losses import (LossScales, look_at_loss, position_loss, protores_loss,
                                      vector_angle, world_rotation_loss)

SKELETON = Skeleton(["root", "a", "b", "c"], [-1, 0, 1, 2],
                    np.array([[0, 1, 0], [0, 0.5, 0], [0, 0.5, 0], [0.3, 0, 0]], dtype=np.float64))


def truth():
    local = axis_rotation("Z", torch.tensor([[0.1, 0.2, -0.3, 0.4]], dtype=torch.float64))
    root = torch.tensor([[0.2, 1.0, -0.5]], dtype=torch.float64)
    g_rot, g_pos = forward_kinematics(local, root, SKELETON.offsets, SKELETON.parents)
    return local, root, g_rot, g_pos


def output_from(local, root, gpd=None):
    g_rot, g_pos = forward_kinematics(local, root, SKELETON.offsets, SKELETON.parents)
    return ModelOutput(g_pos if gpd is None else gpd, local, root, g_rot, g_pos)


def effectors(g_rot, g_pos):
    """Position on joint 1, rotation on joint 2, look-at (local x axis) on joint 3."""
    aim = g_rot[0, 3] @ torch.tensor([1.0, 0, 0], dtype=torch.float64)
    target = g_pos[0, 3] + 2.0 * aim
    data = torch.stack((torch.cat((g_pos[0, 1], torch.zeros(3, dtype=torch.float64))),
                        matrix_to_rotation_6d(g_rot[0, 2]),
                        torch.cat((target, torch.tensor([1.0, 0, 0], dtype=torch.float64)))))[None]
    return EffectorBatch(torch.tensor([[1, 2, 3]]), torch.tensor([[POSITION, ROTATION, LOOK_AT]]), data,
                         torch.zeros(1, 3, dtype=torch.float64), torch.ones(1, 3, dtype=torch.float64))


def test_perfect_prediction_costs_nothing():
    local, root, g_rot, g_pos = truth()
    e = effectors(g_rot, g_pos)
    terms = protores_loss(output_from(local, root), local, g_rot, g_pos, e, torch.full((1, 3), 1000.0, dtype=torch.float64))
    for name, value in terms.items():
        assert float(value) < 1e-8, (name, float(value))


def test_position_loss_known_values():
    _, _, g_rot, g_pos = truth()
    e = effectors(g_rot, g_pos)
    w = torch.tensor([[40.0, 7.0, 9.0]], dtype=torch.float64)
    # every joint off by 0.3 m along x: squared error per joint = 0.09 / 3 coordinates
    shifted = g_pos + torch.tensor([0.3, 0, 0], dtype=torch.float64)
    assert float(position_loss(shifted, g_pos, e, w)) == pytest.approx(0.03 + 0.03)
    # only joint 1 (the position effector) off by (0, 0.6, 0): det = 0.12/4, rand = 0.12
    moved = g_pos.clone()
    moved[0, 1, 1] += 0.6
    assert float(position_loss(moved, g_pos, e, w)) == pytest.approx(0.12 / 4 + 0.12)
    # only joint 2 (a rotation effector, no position target) off: only the deterministic part
    moved = g_pos.clone()
    moved[0, 2, 2] += 0.6
    assert float(position_loss(moved, g_pos, e, w)) == pytest.approx(0.12 / 4)


def test_randomised_part_is_weighted_by_the_loss_weights():
    _, _, g_rot, g_pos = truth()
    e = EffectorBatch(torch.tensor([[1, 3]]), torch.tensor([[POSITION, POSITION]]),
                      torch.zeros(1, 2, 6, dtype=torch.float64), torch.zeros(1, 2, dtype=torch.float64),
                      torch.ones(1, 2, dtype=torch.float64))
    moved = g_pos.clone()
    moved[0, 1, 0] += 0.3  # squared error 0.03 at joint 1, 0 at joint 3
    w = torch.tensor([[30.0, 10.0]], dtype=torch.float64)
    assert float(position_loss(moved, g_pos, e, w)) == pytest.approx(0.03 / 4 + 0.03 * 30 / 40)
    # a weight-0 (padding) effector is ignored
    e.weights[0, 1] = 0.0
    assert float(position_loss(moved, g_pos, e, w)) == pytest.approx(0.03 / 4 + 0.03)


def test_rotation_terms_known_angles():
    local, root, g_rot, g_pos = truth()
    e = effectors(g_rot, g_pos)
    w = torch.full((1, 3), 5.0, dtype=torch.float64)
    # turn joint 2's local rotation by 0.25 rad about z: local geodesic = 0.25 / 4 joints;
    # joint 2's world rotation is off by 0.25 rad too
    wrong = local.clone()
    wrong[0, 2] = wrong[0, 2] @ axis_rotation("Z", torch.tensor(0.25, dtype=torch.float64))
    terms = protores_loss(output_from(wrong, root), local, g_rot, g_pos, e, w)
    assert float(terms["local_rotation"]) == pytest.approx(0.25 / 4, abs=1e-7)
    assert float(terms["world_rotation"]) == pytest.approx(0.25, abs=1e-7)
    # joint 3's aim turns by 0.25 rad as well, but its position moves too, so just > 0
    assert float(terms["look_at"]) > 0.1


def test_look_at_loss_known_angle():
    local, root, g_rot, g_pos = truth()
    e = effectors(g_rot, g_pos)
    w = torch.ones(1, 3, dtype=torch.float64)
    # aim with local y instead of x: 90 degrees off for the target placed along x
    e.data[0, 2, 3:] = torch.tensor([0.0, 1.0, 0.0])
    assert float(look_at_loss(g_rot, g_pos, e, w)) == pytest.approx(math.pi / 2, abs=1e-6)
    e.data[0, 2, 3:] = torch.tensor([-1.0, 0.0, 0.0])
    assert float(look_at_loss(g_rot, g_pos, e, w)) == pytest.approx(math.pi, abs=1e-6)


def test_vector_angle_and_gradient_at_zero():
    a = torch.tensor([[1.0, 0, 0], [1.0, 0, 0], [0, 2.0, 0]], requires_grad=True)
    b = torch.tensor([[1.0, 0, 0], [1.0, 1.0, 0], [0, -1.0, 0]])
    angle = vector_angle(a, b)
    torch.testing.assert_close(angle, torch.tensor([0.0, math.pi / 4, math.pi]), atol=1e-6, rtol=0)
    angle.sum().backward()
    assert bool(torch.isfinite(a.grad).all())


def test_terms_with_nothing_to_score_are_zero_and_scales_apply():
    local, root, g_rot, g_pos = truth()
    e = EffectorBatch(torch.tensor([[1]]), torch.tensor([[POSITION]]), torch.zeros(1, 1, 6, dtype=torch.float64),
                      torch.zeros(1, 1, dtype=torch.float64), torch.ones(1, 1, dtype=torch.float64))
    gpd = g_pos + torch.tensor([0.3, 0, 0], dtype=torch.float64)
    terms = protores_loss(output_from(local, root, gpd=gpd), local, g_rot, g_pos, e, torch.ones(1, 1, dtype=torch.float64))
    assert float(terms["world_rotation"]) == 0.0 and float(terms["look_at"]) == 0.0
    assert float(terms["gpd_position"]) == pytest.approx(0.06)
    assert float(terms["total"]) == pytest.approx(100 * 0.06, rel=1e-6)
    custom = protores_loss(output_from(local, root, gpd=gpd), local, g_rot, g_pos, e,
                           torch.ones(1, 1, dtype=torch.float64), LossScales(gpd_position=2.0))
    assert float(custom["total"]) == pytest.approx(2 * 0.06, rel=1e-6)
