"""Posing behaviour (grounding, reaching, drags from the current pose), on the committed
eval sets and the shipped model.

Each test reads frozen requests made from the CMU test split (``eval_sets/``, plain npz:
no training package needed) and checks one promise of the solver's default behaviour:
sparse requests stand on the floor, drags are coherent, an unreachable target never
pulls pins off, and refinement never leaves a strict effector worse than the network.
The classic behaviour (``CLASSIC_POSING``) is run beside where it shows the test can fail.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from protores.effectors import POSITION, ROTATION, Effector, EffectorBatch, effector_errors
from protores.posing import CLASSIC_POSING, CurrentPose, foot_joints, leg_joints
from protores.refine import RECOMMENDED_REFINE_ITERATIONS
from protores.rotations import quaternion_to_matrix

REPO = Path(__file__).resolve().parents[2]
EDITING = REPO / "eval_sets" / "cmu-editing"
PAPER = REPO / "eval_sets" / "cmu-test"
FIELDS = ("joint_ids", "types", "data", "tolerances", "weights")


def _load(folder: Path, name: str, rows=None):
    """``(EffectorBatch, arrays)`` of one eval-set file (``rows``: a slice or index array)."""
    with np.load(folder / f"{name}.npz", allow_pickle=False) as data:
        arrays = {key: data[key] if rows is None else data[key][rows] for key in data.files}
    batch = EffectorBatch(*(torch.from_numpy(np.ascontiguousarray(arrays[key])) for key in FIELDS))
    return batch, arrays


def _errors(result, batch: EffectorBatch) -> torch.Tensor:
    return effector_errors(quaternion_to_matrix(result.global_rotations.double()), result.global_positions.double(),
                           batch.with_relative_weights())


def _feet(solver):
    """Per foot (ankle and toe joints), its joint indices."""
    contacts = foot_joints(solver.skeleton)
    names = solver.skeleton.names
    return [[j for j in contacts if names[j].startswith(side)] for side in ("r", "l")]


def test_the_cmu_rig_stands_on_feet_and_toes(shipped_solver):
    names = shipped_solver.skeleton.names
    assert sorted(names[j] for j in foot_joints(shipped_solver.skeleton)) == ["lFoot", "lToe", "rFoot", "rToe"]
    assert len(leg_joints(shipped_solver.skeleton)) == 8  # thighs, shins, feet, toes


def test_feet_are_found_by_name_on_a_rig_whose_rest_pose_does_not_stand(bandai_skeleton):
    # Bandai's rest offsets all point along X: the rest pose says nothing about height
    names = bandai_skeleton.names
    assert [names[j] for j in foot_joints(bandai_skeleton)] == ["Foot_L", "Toes_L", "Foot_R", "Toes_R"]
    assert sorted(names[j] for j in leg_joints(bandai_skeleton)) == sorted(
        ["UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L", "UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R"])


@pytest.mark.parametrize("name", ["sparse-hand", "sparse-head"])
def test_a_sparse_request_keeps_both_feet_on_the_floor(shipped_solver, name):
    batch, _ = _load(EDITING, name, slice(0, 48))
    result = shipped_solver.solve(batch, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    heights = torch.stack([result.global_positions[:, foot, 1].min(dim=1).values for foot in _feet(shipped_solver)],
                          dim=1)  # (B, 2): each foot's lowest joint above the floor (y = 0)
    assert heights.abs().max().item() < 0.05  # both feet within 5 cm, every request
    assert _errors(result, batch).nan_to_num(0).max().item() < 1e-3  # and the target is met
    # the classic behaviour floats or sinks the character: this test can fail
    classic = shipped_solver.solve(batch, refine_iterations=RECOMMENDED_REFINE_ITERATIONS, posing=CLASSIC_POSING)
    classic_heights = torch.stack([classic.global_positions[:, foot, 1].min(dim=1).values
                                   for foot in _feet(shipped_solver)], dim=1)
    assert classic_heights.abs().max().item() > 0.05


def test_without_refinement_a_second_grounding_round_lands_the_feet(shipped_solver):
    # The network lands the feet near, not on, its foot targets: a second round, from
    # targets its first answer gave, brings them down. With the shipped model the lowest
    # foot of the 200 one-hand requests ends 46.3 mm up at p95 after one round and 35.3 mm
    # after two (the first model needed the second round to pass the 5 cm bar: 50.6 -> 45.2).
    from dataclasses import replace

    from protores.posing import DEFAULT_POSING

    batch, _ = _load(EDITING, "sparse-hand", slice(None))

    def lowest_foot_p95(rounds: int) -> float:
        result = shipped_solver.solve(batch, refine_iterations=0, posing=replace(DEFAULT_POSING, ground_rounds=rounds))
        lowest = result.global_positions[:, foot_joints(shipped_solver.skeleton), 1].min(dim=1).values
        return float(np.percentile(lowest.numpy(), 95))

    two_rounds, one_round = lowest_foot_p95(DEFAULT_POSING.ground_rounds), lowest_foot_p95(1)
    assert DEFAULT_POSING.ground_rounds == 2
    assert two_rounds < 0.045 and two_rounds < one_round - 0.005, (two_rounds, one_round)


def test_free_feet_leaves_them_where_the_network_puts_them(shipped_solver):
    from protores.posing import FREE_FEET_POSING

    batch, _ = _load(EDITING, "sparse-hand", slice(0, 16))
    free = shipped_solver.solve(batch, posing=FREE_FEET_POSING)
    classic = shipped_solver.solve(batch, posing=CLASSIC_POSING)
    assert torch.allclose(free.local_rotations, classic.local_rotations)  # the network's answer, untouched


def test_a_30_step_drag_never_jumps_past_the_ratio_bound(shipped_solver):
    batch, arrays = _load(EDITING, "drag")
    sequences = np.unique(arrays["sequence_ids"])[:6]
    num_joints = shipped_solver.skeleton.num_joints
    worst_ratio, worst_final = 0.0, 0.0
    for sequence in sequences:
        rows = np.flatnonzero(arrays["sequence_ids"] == sequence)
        rows = rows[np.argsort(arrays["step_indices"][rows])]
        assert len(rows) == 30
        focus = int(arrays["focus_effector"][rows[0]])
        constrained = set(arrays["joint_ids"][rows[0]].tolist())
        free = [j for j in range(num_joints) if j not in constrained]
        current = CurrentPose(torch.from_numpy(arrays["local_rotations"][rows[:1]]),
                              torch.from_numpy(arrays["root_positions"][rows[:1]]))
        previous = torch.from_numpy(arrays["global_positions"][rows[0]])
        previous_target = None
        for step, row in enumerate(rows):
            one = EffectorBatch(*(getattr(batch, key)[row:row + 1] for key in FIELDS))
            result = shipped_solver.solve(one, refine_iterations=RECOMMENDED_REFINE_ITERATIONS, current_pose=current)
            target = one.data[0, focus, :3]
            if previous_target is not None:
                moved = (result.global_positions[0, free] - previous[free]).norm(dim=-1).max().item()
                worst_ratio = max(worst_ratio, moved / (target - previous_target).norm().item())
            previous_target, previous = target, result.global_positions[0]
            current = CurrentPose(result.local_rotations, result.root_positions)
        worst_final = max(worst_final, _errors(result, one)[0, focus].item())
    assert worst_ratio <= 3.0
    assert worst_final < 1e-3  # the dragged effector reaches its target


@pytest.mark.parametrize("name", ["unreachable", "unreachable-far"])
def test_an_unreachable_hand_leaves_pinned_feet_within_1mm(shipped_solver, name):
    batch, arrays = _load(EDITING, name, slice(0, 48))
    result = shipped_solver.solve(batch, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    errors = _errors(result, batch)
    focus = torch.from_numpy(arrays["focus_effector"]).long()
    hand = torch.zeros_like(errors, dtype=torch.bool)
    hand[torch.arange(len(focus)), focus] = True
    pins = (batch.weights > 0) & ~hand
    positions = pins & (batch.types == POSITION)
    rotations = pins & (batch.types == ROTATION)
    assert errors[positions].max().item() < 1e-3
    assert math.degrees(errors[rotations].max().item()) < 0.2  # met: 3 mrad (RefineSettings.done_error)
    if name == "unreachable-far":  # out of reach for certain: reported, and reached for
        assert result.demoted[hand].all()
        joints = shipped_solver.skeleton.names
        shoulder, hand_joint = joints.index("rShldr"), joints.index("rHand")
        reach = float(shipped_solver.skeleton.bone_lengths()[[joints.index("rForeArm"), hand_joint]].sum())
        rows = batch.joint_ids[torch.arange(len(focus)), focus] == hand_joint
        arm = (result.global_positions[rows, hand_joint] - result.global_positions[rows, shoulder]).norm(dim=-1)
        assert arm.min().item() > 0.95 * reach  # the arm stretched towards the target


@pytest.mark.parametrize("name", ["random-06", "random-12", "look-at", "five-point"])
def test_refinement_never_increases_a_strict_effectors_error(shipped_solver, name):
    batch, _ = _load(PAPER, name, slice(0, 120))
    plain = shipped_solver.solve(batch, refine_iterations=0)
    refined = shipped_solver.solve(batch, refine_iterations=RECOMMENDED_REFINE_ITERATIONS)
    before, after = _errors(plain, batch), _errors(refined, batch)
    strict = (batch.tolerances == 0) & (batch.weights > 0)
    positions = strict & (batch.types == POSITION)
    angles = strict & (batch.types != POSITION)
    # "met" is 0.1 mm for a position and about 1 mrad for an angle (refinement stops there)
    assert (after[positions] <= torch.clamp(before[positions], min=1e-4) + 1e-6).all()
    assert (after[angles] <= torch.clamp(before[angles], min=1.2e-3) + 1e-6).all()
    assert after[positions].max().item() < 1e-3  # every strict position of a reachable request, max
    assert (refined.demoted == False).all()  # noqa: E712 — all reachable: nothing demoted


def test_a_rig_without_feet_is_served_without_grounding():
    from protores.networks import PRESETS, ProtoRes
    from protores.skeleton import Skeleton
    from protores.solver import Solver

    # a chain of three joints, none named "foot": nothing to keep on the floor
    skeleton = Skeleton(["root", "mid", "tip"], [-1, 0, 1], np.array([[0, 0, 0], [0, 0.5, 0], [0, 0.5, 0.0]]))
    torch.manual_seed(0)
    solver = Solver(ProtoRes(dict(PRESETS["tiny"]), skeleton), {}, "no-feet", jit=False)
    batch = EffectorBatch.from_effectors([[Effector(2, POSITION, position=[0.2, 0.8, 0.1])]])
    result = solver.solve(batch, refine_iterations=5)
    assert torch.isfinite(result.global_positions).all()
    assert _errors(result, batch)[0, 0].item() < 1e-3  # refined onto its target, no foot effectors added


def test_strict_angles_that_trap_a_pose_get_a_second_try():
    # random-09 request 157 of the frozen CMU files: nine strict effectors (hip, thigh,
    # knee and toe positions, a foot and a shoulder rotation), met exactly by the
    # captured pose. From the first shipped model's answer (kept as a test fixture: the
    # model shipped now traps no request of the frozen files, worst 0.81 mm without the
    # second try) the strict rotations hold the pelvis and spine in a wrong basin:
    # without the second try the hip ends 2.4 mm off, with three times the budget too;
    # with it (positions first, then the angles back) every strict position is within 1 mm.
    from dataclasses import replace

    from protores.cpu_threads import set_cpu_threads
    from protores.posing import DEFAULT_POSING
    from protores.refine import RefineSettings
    from protores.solver import Solver

    set_cpu_threads(1)
    first_model = Solver.load(Path(__file__).resolve().parents[1] / "data" / "first-model.pt")

    stored = np.load(PAPER / "random-09.npz")
    batch = EffectorBatch(*(torch.from_numpy(stored[k][157:158])
                            for k in ("joint_ids", "types", "data", "tolerances", "weights")))
    strict_positions = (batch.types == POSITION) & (batch.tolerances == 0) & (batch.weights > 0)

    def worst_position_mm(restart: bool, budget: int = RECOMMENDED_REFINE_ITERATIONS) -> float:
        posing = replace(DEFAULT_POSING, refine=RefineSettings(restart_positions_first=restart))
        result = first_model.solve(batch, refine_iterations=budget, posing=posing)
        errors = effector_errors(quaternion_to_matrix(result.global_rotations.double()),
                                 result.global_positions.double(), batch)
        return float(errors[strict_positions].max()) * 1e3

    assert worst_position_mm(restart=False) > 2.0
    assert worst_position_mm(restart=False, budget=3 * RECOMMENDED_REFINE_ITERATIONS) > 2.0  # not a matter of budget
    assert worst_position_mm(restart=True) < 1.0
