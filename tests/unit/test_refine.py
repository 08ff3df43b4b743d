"""Refinement (protores.refine): exact effectors on real CMU poses.

The skeleton and poses come from a real CMU clip (09/09_02, 19 joints) as the project's
importer reads it, committed as ``tests/data/cmu-09_02.npz`` (conftest's ``cmu_clip``;
``tests/data/make_fixtures.py`` writes it), so these runtime tests need neither the motion
capture nor the training package; targets are taken from the FK of real
frames, and refinement starts from a perturbed version of the pose (or from the exact
pose, or from an unreachable request).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION, Effector, EffectorBatch
from protores.kinematics import forward_kinematics
from protores.refine import RECOMMENDED_REFINE_ITERATIONS, RefineResult, RefineSettings, effector_errors, refine_pose
from protores.refine.geometry import _forward_kinematics_3x4
from protores.refine.objective import _evaluate, _make_problem
from protores.rotations import axis_angle_to_matrix, matrix_to_quaternion

FRAMES = [3, 11, 19, 27]


@pytest.fixture(scope="module")
def clip(cmu_clip):
    """Skeleton, local rotations (F, J, 3, 3) and roots (F, 3) of a real CMU clip, float64
    (conftest's ``cmu_clip``)."""
    return cmu_clip


def _fk(skeleton, local, root):
    return forward_kinematics(local.double(), root.double(), torch.as_tensor(skeleton.offsets), skeleton.parents)


def _perturb(local, root, angle_std=0.12, root_std=0.03, seed=0):
    generator = torch.Generator().manual_seed(seed)
    noise = angle_std * torch.randn(local.shape[:-1], generator=generator, dtype=torch.float64)
    shifted = root + root_std * torch.randn(root.shape, generator=generator, dtype=torch.float64)
    return local @ axis_angle_to_matrix(noise), shifted


def _request(skeleton, rotations, positions, frame):
    """Strict position effectors on hips, both hands and feet, a head rotation, a look-at."""
    names = skeleton.names
    effectors = [Effector(names.index(n), POSITION, position=positions[frame, names.index(n)].tolist())
                 for n in ("hip", "rHand", "lHand", "rFoot", "lFoot", "chest")]
    head = names.index("head")
    effectors.append(Effector(head, ROTATION, rotation=matrix_to_quaternion(rotations[frame, head]).tolist()))
    hand = names.index("lHand")
    direction = torch.tensor([0.3, 0.2, 0.93], dtype=torch.float64)
    direction = direction / direction.norm()
    target = positions[frame, hand] + 0.8 * (rotations[frame, hand] @ direction)
    effectors.append(Effector(hand, LOOK_AT, target=target.tolist(), direction=direction.tolist()))
    return effectors


def _errors(skeleton, local, root, batch):
    rotations, positions = _fk(skeleton, local, root)
    return effector_errors(rotations, positions, batch)


def _problem(skeleton, local, root, batch):
    return _make_problem(local.double().numpy(), root.double().numpy(), batch, skeleton.offsets,
                         skeleton.parents, RefineSettings())


def _refined_pose(*args, **kwargs):
    """:func:`refine_pose`'s pose as ``(local rotations, root positions)``."""
    result = refine_pose(*args, **kwargs)
    return result.local_rotations, result.root_positions


def test_level_forward_kinematics_matches_kinematics_module(clip):
    skeleton, local, root = clip
    problem = _problem(skeleton, local, root,
                       EffectorBatch.from_effectors([[Effector(0, POSITION, position=[0, 0, 0])]] * local.shape[0]))
    world = _forward_kinematics_3x4(problem.start_rotations, problem.start_root, problem.offset_frames,
                                    problem.tables)
    world = torch.from_numpy(world[:, problem.tables.slot_of_joint])
    rotations, positions = _fk(skeleton, local, root)
    assert torch.allclose(world[..., :3], rotations, atol=1e-12)
    assert torch.allclose(world[..., 3], positions, atol=1e-12)


def test_analytic_gradient_matches_finite_differences(clip):
    """Jᵀr + P x (the analytic geometric Jacobian) equals half the cost's numeric gradient."""
    skeleton, local, root = clip
    rotations, positions = _fk(skeleton, local, root)
    batch = EffectorBatch.from_effectors([_request(skeleton, rotations, positions, 5)], dtype=torch.float64)
    start, start_root = _perturb(local[5:6], root[5:6])
    problem = _problem(skeleton, start, start_root, batch)
    num_joints = skeleton.num_joints
    generator = np.random.default_rng(1)
    x = 0.3 * generator.standard_normal((1, 3 * num_joints + 3))
    local0, root0 = problem.start_rotations, problem.start_root
    state = _evaluate(problem, x, local0, root0, with_model=True)
    analytic = state.gradient + problem.prior_precision * x

    def cost(step):
        turn = axis_angle_to_matrix(torch.from_numpy(step[:, :3 * num_joints].reshape(1, num_joints, 3))).numpy()
        return _evaluate(problem, x + step, local0 @ turn, root0 + step[:, 3 * num_joints:], False).cost

    eps = 1e-6
    numeric = np.zeros_like(x)
    for i in range(x.shape[1]):
        step = np.zeros_like(x)
        step[0, i] = eps
        numeric[0, i] = ((cost(step) - cost(-step)) / (4 * eps))[0]
    scale = np.abs(numeric).max()
    assert scale > 1.0  # the perturbed pose is far from its targets: a real test
    np.testing.assert_allclose(analytic, numeric, atol=1e-5 * scale, rtol=1e-5)


def test_strict_reachable_targets_are_met(clip):
    skeleton, local, root = clip
    rotations, positions = _fk(skeleton, local, root)
    batch = EffectorBatch.from_effectors([_request(skeleton, rotations, positions, f) for f in FRAMES])
    start, start_root = _perturb(local[FRAMES], root[FRAMES])
    before = _errors(skeleton, start, start_root, batch)
    refined, refined_root = _refined_pose(start.float(), start_root.float(), batch,
                                           torch.as_tensor(skeleton.offsets, dtype=torch.float32), skeleton.parents, 12)
    assert refined.dtype == torch.float32 and refined.shape == start.shape
    after = _errors(skeleton, refined, refined_root, batch)
    positional = batch.types == POSITION
    assert before[positional].max() > 0.05  # the start misses by centimetres
    assert after[positional].max() < 1e-3  # strict positions: within 1 mm
    assert torch.rad2deg(after[batch.types == ROTATION]).max() < 0.5
    assert torch.rad2deg(after[batch.types == LOOK_AT]).max() < 0.5
    # plain least squares (no Huber tail) meets them too
    plain = _refined_pose(start, start_root, batch, skeleton.offsets, skeleton.parents, 12,
                           RefineSettings(robust_threshold=math.inf))
    assert _errors(skeleton, *plain, batch)[positional].max() < 1e-3
    # rotations stay rotations (bone lengths are exact by construction)
    eye = torch.eye(3, dtype=torch.float64)
    assert torch.allclose(refined.double().transpose(-1, -2) @ refined.double(), eye.expand_as(refined), atol=1e-5)


@pytest.mark.parametrize("kinds", [(POSITION, ROTATION, LOOK_AT), (POSITION,), (POSITION, LOOK_AT),
                                   (POSITION, ROTATION), (ROTATION, LOOK_AT)])
def test_default_iterations_land_strict_effectors_from_a_near_pose(clip, kinds):
    """From a pose a few centimetres off (the network's typical error) the default suffices,
    whichever kinds of effector a request mixes."""
    skeleton, local, root = clip
    rotations, positions = _fk(skeleton, local, root)
    requests = [[e for e in _request(skeleton, rotations, positions, f) if e.kind in kinds] for f in FRAMES]
    if kinds == (ROTATION, LOOK_AT):  # anchor the body, else the root may float
        requests = [r + [Effector(0, POSITION, position=positions[f, 0].tolist())] for r, f in zip(requests, FRAMES)]
    batch = EffectorBatch.from_effectors(requests)
    start, start_root = _perturb(local[FRAMES], root[FRAMES], angle_std=0.05, root_std=0.02, seed=3)
    before = _errors(skeleton, start, start_root, batch)
    refined, refined_root = _refined_pose(start.float(), start_root.float(), batch, skeleton.offsets,
                                           skeleton.parents, RECOMMENDED_REFINE_ITERATIONS)
    after = _errors(skeleton, refined, refined_root, batch)
    real = batch.weights > 0
    positional = (batch.types == POSITION) & real
    assert before[real].max() > 0.02
    assert after[positional].max() < 1e-3
    angular = ~positional & real
    assert not angular.any() or torch.rad2deg(after[angular]).max() < 0.5


def test_large_tolerance_moves_the_pose_less_than_strict(clip):
    skeleton, local, root = clip
    frame = FRAMES[1]
    rotations, positions = _fk(skeleton, local[frame:frame + 1], root[frame:frame + 1])
    hand = skeleton.index("rHand")
    target = (positions[0, hand] + torch.tensor([0.0, 0.06, 0.04], dtype=torch.float64)).tolist()
    pins = [Effector(skeleton.index(n), POSITION, position=positions[0, skeleton.index(n)].tolist())
            for n in ("hip", "lFoot", "rFoot")]

    def moved(tolerance):
        batch = EffectorBatch.from_effectors([pins + [Effector(hand, POSITION, position=target, tolerance=tolerance)]])
        refined, refined_root = _refined_pose(local[frame:frame + 1], root[frame:frame + 1], batch,
                                               skeleton.offsets, skeleton.parents, 8)
        _, new_positions = _fk(skeleton, refined, refined_root)
        return (new_positions[0, hand] - positions[0, hand]).norm().item()

    strict, tolerant = moved(0.0), moved(0.1)
    assert strict == pytest.approx(math.hypot(0.06, 0.04), abs=1e-3)  # lands on the target
    assert tolerant < 0.5 * strict  # a 10 cm tolerance barely pulls
    assert tolerant > 1e-4  # ... but it does pull


def test_unreachable_target_straightens_the_arm_without_nan(clip):
    skeleton, local, root = clip
    frame = FRAMES[2]
    rotations, positions = _fk(skeleton, local[frame:frame + 1], root[frame:frame + 1])
    shoulder, elbow, hand = (skeleton.index(n) for n in ("rShldr", "rForeArm", "rHand"))
    reach = float(skeleton.bone_lengths()[[elbow, hand]].sum())
    target = positions[0, shoulder] + torch.tensor([-1.0, 0.4, 0.6], dtype=torch.float64) / math.sqrt(1.52) * 2.0
    pins = [Effector(skeleton.index(n), POSITION, position=positions[0, skeleton.index(n)].tolist())
            for n in ("hip", "lFoot", "rFoot", "chest")]
    batch = EffectorBatch.from_effectors([pins + [Effector(hand, POSITION, position=target.tolist())]])
    report = refine_pose(local[frame:frame + 1], root[frame:frame + 1], batch,
                         skeleton.offsets, skeleton.parents, 40)
    assert torch.isfinite(report.local_rotations).all() and torch.isfinite(report.root_positions).all()
    assert report.final_cost.item() < report.initial_cost.item()
    _, new_positions = _fk(skeleton, report.local_rotations, report.root_positions)
    p = new_positions[0]
    # The closest reach from the pinned chest: chest → shoulder → hand all pointing at the target.
    chest = skeleton.index("chest")
    closest = (target - positions[0, chest]).norm().item() - float(skeleton.bone_lengths()[shoulder]) - reach
    assert closest > 0.5  # really out of reach
    assert (p[hand] - target).norm().item() == pytest.approx(closest, abs=5e-3)  # as far as it can
    arm, to_target = p[hand] - p[shoulder], target - p[shoulder]
    angle = torch.rad2deg(torch.acos((arm @ to_target) / (arm.norm() * to_target.norm()))).item()
    assert angle < 2.0  # the arm points straight at the target ...
    assert arm.norm().item() > 0.995 * reach  # ... fully extended
    # the pinned effectors hold: the unreachable one is demoted to best effort
    assert report.demoted[0].tolist() == [False, False, False, False, True]
    pinned = [skeleton.index(n) for n in ("hip", "lFoot", "rFoot", "chest")]
    assert (p[pinned] - positions[0, pinned]).norm(dim=-1).max().item() < 1e-3
    # converged: more iterations barely change the answer
    more = refine_pose(local[frame:frame + 1], root[frame:frame + 1], batch, skeleton.offsets,
                       skeleton.parents, 80)
    _, more_positions = _fk(skeleton, more.local_rotations, more.root_positions)
    more_gap = (more_positions[0, hand] - target).norm().item()
    assert more_gap == pytest.approx((p[hand] - target).norm().item(), abs=5e-4)
    # (final_cost is of the last stage's objective — the settle's, after a demotion — so
    # the pose, not the cost, is what more iterations must leave alone)


def test_exact_pose_is_left_unchanged(clip):
    skeleton, local, root = clip
    local32, root32 = local[FRAMES].float(), root[FRAMES].float()
    offsets32 = torch.as_tensor(skeleton.offsets, dtype=torch.float32)
    rotations, positions = forward_kinematics(local32, root32, offsets32, skeleton.parents)
    batch = EffectorBatch.from_effectors([_request(skeleton, rotations.double(), positions.double(), i)
                                          for i in range(len(FRAMES))])
    refined, refined_root = _refined_pose(local32, root32, batch, offsets32, skeleton.parents,
                                           RECOMMENDED_REFINE_ITERATIONS)
    assert (refined - local32).abs().max().item() < 1e-6
    assert (refined_root - root32).abs().max().item() < 1e-6


def test_padding_and_batching_do_not_change_answers(clip):
    """Each pose in a batch gets exactly the answer it gets alone (padding rows, different
    effector counts, poses that stop iterating at different times)."""
    skeleton, local, root = clip
    rotations, positions = _fk(skeleton, local, root)
    requests = [_request(skeleton, rotations, positions, f) for f in FRAMES]
    requests[1] = requests[1][:3]  # different effector counts → padding rows in the batch
    start, start_root = _perturb(local[FRAMES], root[FRAMES])
    start[3], start_root[3] = local[FRAMES[3]], root[FRAMES[3]]  # already exact: stops at once
    for iterations in (3, RECOMMENDED_REFINE_ITERATIONS, 12):
        together = _refined_pose(start, start_root, EffectorBatch.from_effectors(requests), skeleton.offsets,
                                  skeleton.parents, iterations)
        for i, request in enumerate(requests):
            garbage = Effector(4, ROTATION, rotation=[0.3, 0.1, 0.2, 0.9], weight=0.0)
            alone = _refined_pose(start[i:i + 1], start_root[i:i + 1],
                                   EffectorBatch.from_effectors([request + [garbage]]),
                                   skeleton.offsets, skeleton.parents, iterations)
            assert torch.allclose(together[0][i], alone[0][0], atol=1e-9)
            assert torch.allclose(together[1][i], alone[1][0], atol=1e-9)


def test_no_effectors_or_no_iterations_return_the_input(clip):
    skeleton, local, root = clip
    start, start_root = _perturb(local[:2], root[:2])
    empty = EffectorBatch.from_effectors([[Effector(3, POSITION, position=[1, 2, 3], weight=0.0)]] * 2)
    same = _refined_pose(start, start_root, empty, skeleton.offsets, skeleton.parents, 5)
    assert torch.equal(same[0], start) and torch.equal(same[1], start_root)
    rotations, positions = _fk(skeleton, local, root)
    batch = EffectorBatch.from_effectors([_request(skeleton, rotations, positions, f) for f in (0, 1)])
    same = _refined_pose(start, start_root, batch, skeleton.offsets, skeleton.parents, 0)
    assert torch.equal(same[0], start) and torch.equal(same[1], start_root)


def test_effector_errors_measure_each_kind(clip):
    skeleton, local, root = clip
    rotations, positions = _fk(skeleton, local[:1], root[:1])
    hand = skeleton.index("rHand")
    turn = axis_angle_to_matrix(torch.tensor([0.0, math.radians(10.0), 0.0], dtype=torch.float64))
    batch = EffectorBatch.from_effectors([[
        Effector(hand, POSITION, position=(positions[0, hand] + torch.tensor([0.0, 0.0, 0.02],
                                                                              dtype=torch.float64)).tolist()),
        Effector(hand, ROTATION, rotation=matrix_to_quaternion(turn @ rotations[0, hand]).tolist()),
        Effector(hand, LOOK_AT, target=(positions[0, hand] + rotations[0, hand] @ (turn @ torch.tensor(
            [0.0, 0.0, 1.0], dtype=torch.float64))).tolist(), direction=[0.0, 0.0, 1.0]),
        Effector(hand, POSITION, position=[9.0, 9.0, 9.0], weight=0.0),
    ]], dtype=torch.float64)
    errors = effector_errors(rotations, positions, batch)[0]
    assert errors[0].item() == pytest.approx(0.02, abs=1e-9)
    assert math.degrees(errors[1].item()) == pytest.approx(10.0, abs=1e-6)
    assert math.degrees(errors[2].item()) == pytest.approx(10.0, abs=1e-6)
    assert math.isnan(errors[3].item())


def test_world_pose_returned_is_the_fk_of_the_refined_pose(clip):
    """The result's world pose (what the solver uses) is the FK of its answer, chunked or not."""
    skeleton, local, root = clip
    rotations, positions = _fk(skeleton, local, root)
    requests = [_request(skeleton, rotations, positions, f) for f in FRAMES]
    requests[2] = [Effector(0, POSITION, position=[0.0, 0.0, 0.0], weight=0.0)]  # nothing to refine
    batch = EffectorBatch.from_effectors(requests)
    start, start_root = _perturb(local[FRAMES], root[FRAMES])
    offsets32 = torch.as_tensor(skeleton.offsets, dtype=torch.float32)
    answers = []
    for chunk in (256, 2):
        settings = RefineSettings(chunk_size=chunk)
        out = refine_pose(start.float(), start_root.float(), batch, offsets32, skeleton.parents,
                          RECOMMENDED_REFINE_ITERATIONS, settings)
        assert all(t.dtype == torch.float32 for t in
                   (out.local_rotations, out.root_positions, out.global_rotations, out.global_positions))
        expected = forward_kinematics(out.local_rotations, out.root_positions, offsets32, skeleton.parents)
        assert torch.allclose(out.global_rotations, expected[0], atol=1e-5)
        assert torch.allclose(out.global_positions, expected[1], atol=1e-5)
        assert torch.allclose(out.local_rotations[2], start[2].float())  # the request without effectors is untouched
        # each pose reports the iterations it ran: none without effectors, 1..N otherwise
        assert out.iterations.tolist()[2] == 0
        assert all(1 <= k <= RECOMMENDED_REFINE_ITERATIONS for k in out.iterations.tolist()[:2])
        answers.append(out)
    assert torch.equal(answers[0].local_rotations, answers[1].local_rotations)
    assert torch.equal(answers[0].root_positions, answers[1].root_positions)


def test_an_empty_batch_gives_an_empty_result(clip):
    skeleton, local, root = clip
    empty = EffectorBatch.from_effectors([[Effector(0, POSITION, position=[0.0, 0.0, 0.0])]])
    empty = EffectorBatch(*(getattr(empty, n)[:0] for n in ("joint_ids", "types", "data", "tolerances", "weights")))
    out = refine_pose(local[:0], root[:0], empty, skeleton.offsets, skeleton.parents)
    assert isinstance(out, RefineResult)
    assert out.local_rotations.shape == (0,) + tuple(local.shape[1:]) and out.global_positions.shape == (0, local.shape[1], 3)
    assert out.final_cost.numel() == 0 and out.accepted_steps.dtype == torch.int64


def test_degenerate_requests_stay_finite(clip):
    """A look-at target on its own joint, rotation-only requests and conflicting duplicates."""
    skeleton, local, root = clip
    rotations, positions = _fk(skeleton, local[:1], root[:1])
    hand, head = skeleton.index("rHand"), skeleton.index("head")
    requests = [
        [Effector(head, LOOK_AT, target=positions[0, head].tolist(), direction=[0.0, 0.0, 1.0])],
        [Effector(head, ROTATION, rotation=[0.0, 0.7071, 0.0, 0.7071]),
         Effector(hand, ROTATION, rotation=[0.0, 0.0, 0.0, 1.0])],
        [Effector(hand, POSITION, position=(positions[0, hand] + 0.2).tolist()),
         Effector(hand, POSITION, position=(positions[0, hand] - 0.2).tolist())],
    ]
    batch = EffectorBatch.from_effectors(requests)
    start, start_root = local[:1].expand(3, -1, -1, -1), root[:1].expand(3, -1)
    result = refine_pose(start, start_root, batch, skeleton.offsets, skeleton.parents, 10)
    refined, refined_root = result.local_rotations, result.root_positions
    assert torch.isfinite(refined).all() and torch.isfinite(refined_root).all()
    errors = _errors(skeleton, refined, refined_root, batch)
    assert torch.rad2deg(errors[1]).max() < 0.5  # rotation-only request met
    # two strict targets 0.69 m apart on one joint cannot both be met: one is demoted to
    # best effort, the other is met (the classic refinement ended between them)
    assert result.demoted[2].sum().item() == 1
    kept = int((~result.demoted[2][:2]).nonzero()[0])
    assert errors[2, kept].item() < 1e-3
    assert errors[2, 1 - kept].item() == pytest.approx(0.4 * math.sqrt(3.0), abs=2e-3)
    classic = refine_pose(start, start_root, batch, skeleton.offsets, skeleton.parents, 10,
                          settings=RefineSettings.classic())
    _, new_positions = _fk(skeleton, classic.local_rotations[2:3], classic.root_positions[2:3])
    assert (new_positions[0, hand] - positions[0, hand]).norm().item() < 0.05


def _hip_look_at_requests(skeleton, rotations, positions, start_positions, frame, tolerance, distance):
    """Strict hip and feet positions plus a hip look-at whose target sits ``distance``
    from the start pose's hip, along a direction 20 degrees off the true aim."""
    names = skeleton.names
    hip = names.index("hip")
    effectors = [Effector(names.index(n), POSITION, position=positions[frame, names.index(n)].tolist())
                 for n in ("hip", "rFoot", "lFoot")]
    turn = axis_angle_to_matrix(torch.tensor([0.0, math.radians(20.0), 0.0], dtype=torch.float64))
    aim = turn @ rotations[frame, hip] @ torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    target = start_positions[0, hip] + distance * aim
    effectors.append(Effector(hip, LOOK_AT, target=target.tolist(), direction=[0.0, 0.0, 1.0],
                              tolerance=tolerance))
    return effectors


def test_a_look_at_tolerance_is_metres_at_the_target(clip):
    """Training moves a look-at target by the tolerance (metres), so refinement reads it
    as metres at the target: twice as far with twice the tolerance is the same angular
    allowance, so the same pose; and the tolerance does loosen the aim."""
    skeleton, local, root = clip
    frame = 11
    rotations, positions = _fk(skeleton, local, root)
    start, start_root = _perturb(local[frame:frame + 1], root[frame:frame + 1])
    start_positions = _fk(skeleton, start, start_root)[1]
    settings = RefineSettings()  # the 1 mm floor is small next to these tolerances
    solved = {}
    for tolerance, distance in ((0.05, 1.0), (0.1, 2.0), (0.0, 1.0)):
        batch = EffectorBatch.from_effectors([_hip_look_at_requests(
            skeleton, rotations, positions, start_positions, frame, tolerance, distance)], dtype=torch.float64)
        out = refine_pose(start, start_root, batch, skeleton.offsets, skeleton.parents, 20, settings)
        pose = (out.local_rotations, out.root_positions)
        solved[(tolerance, distance)] = (pose, _errors(skeleton, *pose, batch)[0, -1].item())
    (near, near_error), (far, far_error) = solved[(0.05, 1.0)], solved[(0.1, 2.0)]
    assert far_error == pytest.approx(near_error, rel=0.05)  # read as radians: about twice
    assert torch.allclose(near[0], far[0], atol=5e-3)
    strict_error = solved[(0.0, 1.0)][1]
    assert strict_error < 0.5 * near_error  # the tolerance did loosen the aim
