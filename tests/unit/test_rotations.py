"""Properties of protores.rotations on random rotations (float64, tolerance 1e-5)."""
from __future__ import annotations

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from protores import rotations as rot

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
TOL = 1e-5


def random_rotations(count: int, seed: int = 0) -> torch.Tensor:
    """Uniform random rotation matrices (count, 3, 3) from normalised Gaussian quaternions."""
    generator = torch.Generator().manual_seed(seed)
    q = torch.randn(count, 4, generator=generator, dtype=torch.float64)
    return rot.quaternion_to_matrix(q)


def assert_is_rotation(m: torch.Tensor) -> None:
    eye = torch.eye(3, dtype=m.dtype).expand_as(m)
    assert torch.allclose(m.transpose(-1, -2) @ m, eye, atol=1e-9)
    assert torch.allclose(torch.linalg.det(m), torch.ones(m.shape[:-2], dtype=m.dtype), atol=1e-9)


def test_random_rotations_are_rotations():
    assert_is_rotation(random_rotations(1000))


def test_6d_round_trip():
    m = random_rotations(2000, seed=1)
    d6 = rot.matrix_to_rotation_6d(m)
    assert d6.shape == (2000, 6)
    assert torch.allclose(d6[:, :3], m[:, :, 0]) and torch.allclose(d6[:, 3:], m[:, :, 1])
    assert torch.allclose(rot.rotation_6d_to_matrix(d6), m, atol=TOL)


def test_6d_gram_schmidt_of_arbitrary_input_is_a_rotation_keeping_first_direction():
    d6 = torch.randn(500, 6, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    m = rot.rotation_6d_to_matrix(d6)
    assert_is_rotation(m)
    first = d6[:, :3] / d6[:, :3].norm(dim=-1, keepdim=True)
    assert torch.allclose(m[:, :, 0], first, atol=1e-12)
    # the second column lies in the plane of the two input vectors, on a2's side
    assert torch.all((m[:, :, 1] * d6[:, 3:]).sum(-1) > 0)


def test_quaternion_round_trip_and_sign_convention():
    m = random_rotations(2000, seed=3)
    q = rot.matrix_to_quaternion(m)
    assert torch.all(q[:, 3] >= 0)
    assert torch.allclose(q.norm(dim=-1), torch.ones(2000, dtype=torch.float64), atol=1e-12)
    assert torch.allclose(rot.quaternion_to_matrix(q), m, atol=TOL)


def test_quaternion_from_matrix_matches_known_rotation():
    # 90 degrees about +Z: x -> y. Quaternion (0, 0, sin 45, cos 45), scalar last.
    m = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)
    s = math.sqrt(0.5)
    assert torch.allclose(rot.matrix_to_quaternion(m), torch.tensor([0.0, 0.0, s, s], dtype=torch.float64), atol=1e-12)


def test_quaternion_near_180_degrees():
    axes = torch.nn.functional.normalize(torch.randn(300, 3, generator=torch.Generator().manual_seed(4), dtype=torch.float64), dim=-1)
    angles = math.pi - torch.rand(300, 1, generator=torch.Generator().manual_seed(5), dtype=torch.float64) * 1e-6
    m = rot.axis_angle_to_matrix(axes * angles)
    assert torch.allclose(rot.quaternion_to_matrix(rot.matrix_to_quaternion(m)), m, atol=TOL)


def test_quaternion_multiply_matches_matrix_product():
    a, b = random_rotations(500, seed=6), random_rotations(500, seed=7)
    qa, qb = rot.matrix_to_quaternion(a), rot.matrix_to_quaternion(b)
    assert torch.allclose(rot.quaternion_to_matrix(rot.quaternion_multiply(qa, qb)), a @ b, atol=TOL)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("degrees", [False, True])
def test_euler_round_trip(order, degrees):
    m = random_rotations(2000, seed=8)
    angles = rot.matrix_to_euler(m, order, degrees=degrees)
    assert torch.allclose(rot.euler_to_matrix(angles, order, degrees=degrees), m, atol=TOL)
    limit = 90.0 if degrees else math.pi / 2
    assert torch.all(angles[:, 1].abs() <= limit + 1e-9)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_is_the_product_of_axis_rotations_in_order(order):
    angles = torch.tensor([[10.0, -35.0, 70.0]], dtype=torch.float64)
    expected = torch.eye(3, dtype=torch.float64)
    for axis, angle in zip(order, angles[0]):
        expected = expected @ rot.axis_rotation(axis, torch.deg2rad(angle))
    assert torch.allclose(rot.euler_to_matrix(angles, order, degrees=True)[0], expected, atol=1e-12)


def test_axis_rotation_is_right_handed():
    quarter = torch.tensor(math.pi / 2, dtype=torch.float64)
    x, y, z = torch.eye(3, dtype=torch.float64)
    assert torch.allclose(rot.axis_rotation("X", quarter) @ y, z, atol=1e-12)
    assert torch.allclose(rot.axis_rotation("Y", quarter) @ z, x, atol=1e-12)
    assert torch.allclose(rot.axis_rotation("Z", quarter) @ x, y, atol=1e-12)
    assert torch.allclose(rot.rotation_y(quarter), rot.axis_rotation("Y", quarter))


@pytest.mark.parametrize("order", ORDERS)
def test_euler_gimbal_lock_still_round_trips(order):
    angles = torch.tensor([[25.0, 90.0, -40.0], [0.0, -90.0, 15.0]], dtype=torch.float64)
    m = rot.euler_to_matrix(angles, order, degrees=True)
    back = rot.euler_to_matrix(rot.matrix_to_euler(m, order, degrees=True), order, degrees=True)
    assert torch.allclose(back, m, atol=TOL)


def test_euler_rejects_bad_order():
    with pytest.raises(ValueError, match="permutation"):
        rot.euler_to_matrix(torch.zeros(3), "XXY")


def test_axis_angle_round_trip():
    m = random_rotations(2000, seed=9)
    aa = rot.matrix_to_axis_angle(m)
    assert torch.all(aa.norm(dim=-1) <= math.pi + 1e-9)
    assert torch.allclose(rot.axis_angle_to_matrix(aa), m, atol=TOL)


def test_axis_angle_small_and_zero_angles():
    tiny = torch.tensor([[0.0, 0.0, 0.0], [1e-9, -2e-9, 3e-9], [0.0, 1e-4, 0.0]], dtype=torch.float64)
    m = rot.axis_angle_to_matrix(tiny)
    assert torch.allclose(m[0], torch.eye(3, dtype=torch.float64))
    assert torch.allclose(rot.matrix_to_axis_angle(m), tiny, atol=1e-12)


def test_geodesic_angle_values():
    m = random_rotations(1000, seed=10)
    axes = torch.nn.functional.normalize(torch.randn(1000, 3, generator=torch.Generator().manual_seed(11), dtype=torch.float64), dim=-1)
    angles = torch.rand(1000, generator=torch.Generator().manual_seed(12), dtype=torch.float64) * math.pi
    other = m @ rot.axis_angle_to_matrix(axes * angles[:, None])
    assert torch.allclose(rot.geodesic_angle(m, other), angles, atol=TOL)
    assert torch.allclose(rot.geodesic_angle(other, m), angles, atol=TOL)
    assert torch.allclose(rot.geodesic_angle(m, m), torch.zeros(1000, dtype=torch.float64), atol=1e-9)


def test_geodesic_angle_has_finite_gradient_at_zero_and_pi():
    a = random_rotations(2, seed=13).requires_grad_(True)
    half_turn = rot.axis_rotation("X", torch.tensor(math.pi, dtype=torch.float64))
    b = torch.stack((a[0].detach(), a[1].detach() @ half_turn))
    rot.geodesic_angle(a, b).sum().backward()
    assert torch.all(torch.isfinite(a.grad))


def test_float32_and_batch_shapes_are_kept():
    m = random_rotations(24, seed=14).to(torch.float32).reshape(2, 3, 4, 3, 3)
    assert rot.matrix_to_quaternion(m).shape == (2, 3, 4, 4)
    assert rot.matrix_to_quaternion(m).dtype == torch.float32
    assert rot.matrix_to_rotation_6d(m).shape == (2, 3, 4, 6)
    assert rot.matrix_to_euler(m, "ZXY").shape == (2, 3, 4, 3)
    assert rot.geodesic_angle(m, m).shape == (2, 3, 4)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=4, max_size=4).filter(
        lambda v: sum(x * x for x in v) > 1e-3
    ),
    st.sampled_from(ORDERS),
)
def test_hypothesis_every_conversion_round_trips(quaternion, order):
    m = rot.quaternion_to_matrix(torch.tensor(quaternion, dtype=torch.float64))
    assert torch.allclose(rot.quaternion_to_matrix(rot.matrix_to_quaternion(m)), m, atol=TOL)
    assert torch.allclose(rot.rotation_6d_to_matrix(rot.matrix_to_rotation_6d(m)), m, atol=TOL)
    assert torch.allclose(rot.axis_angle_to_matrix(rot.matrix_to_axis_angle(m)), m, atol=TOL)
    assert torch.allclose(rot.euler_to_matrix(rot.matrix_to_euler(m, order), order), m, atol=TOL)


def test_autograd_through_matrix_to_quaternion_after_a_solve():
    """The conversion's cached constants must not be inference tensors: a solve (which
    runs under torch.inference_mode) used to break every later backward pass."""
    from protores.effectors import POSITION, Effector, EffectorBatch
    from protores.solver import Solver

    rot._SHEPPERD_CACHE.clear()  # as in a fresh process
    Solver.load().solve(EffectorBatch.from_effectors([[Effector(0, POSITION, position=[0, 1, 0])]]))
    with torch.inference_mode():  # what the eager solve path does
        rot.matrix_to_quaternion(random_rotations(2).float())
    axis_angle = torch.tensor([[0.3, -0.2, 0.1]], requires_grad=True)
    rot.matrix_to_quaternion(rot.axis_angle_to_matrix(axis_angle))[..., :3].sum().backward()
    # d/da of sin(|a|/2) a/|a| summed is finite and close to 1/2 per axis near zero
    assert axis_angle.grad is not None and bool(torch.isfinite(axis_angle.grad).all())
    torch.testing.assert_close(axis_angle.grad, torch.full((1, 3), 0.5), atol=0.05, rtol=0)
