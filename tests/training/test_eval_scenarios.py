"""Editing-scenario eval sets and posing metrics: known answers, the maker, the scoring.

Metric functions on hand-made poses whose answers are known (a jump ratio, a grounding
height, nearest-neighbour distances); the maker deterministic, its files loadable and
holding what they promise; sequences solved in order from the previous answer; and a
tiny end-to-end ``protores eval`` of scenario files with the shipped solver.
"""
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from protores.cli import main as protores_main
from protores.effectors import LOOK_AT, POSITION, ROTATION, effector_errors
from protores.kinematics import forward_kinematics, rotate_pose_about_vertical
from protores.rotations import axis_angle_to_matrix, matrix_to_quaternion, quaternion_to_matrix
from protores_training.eval_set_maker import make_eval_set
from protores_training.eval_set_requests import find_landmarks
from protores_training.eval_sets import load_eval_set
from protores_training.metrics import summarize, pose_metric_samples
from protores_training.posing_metrics import (
    NaturalnessReference,
    heading_angles,
    jump_ratios,
    lowest_joint_height,
    nearest_pose_distances,
    nearest_rotation_angles,
    percentiles,
    remove_heading,
    step_displacements,
)
from protores_training.scenario_maker import (
    DRAG_LENGTH_RANGE,
    EDITING_FILES,
    FAR_MARGIN,
    LOOK_AROUND_RADIUS,
    REACH_MARGIN,
    UNREACHABLE_FACTOR,
    chain_length,
    foot_joints,
    limb_top,
    make_editing_eval_set,
    rest_forward,
)

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "eval_sets" / "cmu-editing"
SMALL = dict(max_poses=24, drag_sequences=3, drag_steps=6, look_around_sequences=2, look_around_steps=8)


def _sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _x_rotation_quaternion(degrees):
    half = math.radians(degrees) / 2
    return torch.tensor([math.sin(half), 0.0, 0.0, math.cos(half)], dtype=torch.float64)


# ---------------------------------------------------------------- metric functions
def test_lowest_joint_height_is_the_lowest_listed_joint_above_the_floor():
    positions = torch.zeros(2, 4, 3, dtype=torch.float64)
    positions[0, :, 1] = torch.tensor([0.9, 0.07, 0.03, -1.0])  # joint 3 is not a foot joint
    positions[1, :, 1] = torch.tensor([0.9, -0.02, 0.40, 0.0])
    assert lowest_joint_height(positions, [1, 2]).tolist() == pytest.approx([0.03, -0.02])
    assert lowest_joint_height(positions, [1, 2], floor=0.01).tolist() == pytest.approx([0.02, -0.03])


def test_jump_ratio_is_the_largest_free_joint_move_over_the_step():
    previous = torch.zeros(2, 4, 3, dtype=torch.float64)
    current = previous.clone()
    current[:, 0, 0] = 1.0    # joint 0 is constrained: its move does not count
    current[:, 1, 1] = 0.03   # a free joint moves 3 cm
    current[:, 2, 2] = 0.012  # another free joint moves 1.2 cm
    free = torch.tensor([[False, True, True, True], [False, False, True, True]])
    step = torch.tensor([0.01, 0.004], dtype=torch.float64)
    assert step_displacements(previous, current, free).tolist() == pytest.approx([0.03, 0.012])
    assert jump_ratios(previous, current, free, step).tolist() == pytest.approx([3.0, 3.0])
    # No free joint: nothing can jump.
    assert step_displacements(previous, current, torch.zeros(2, 4, dtype=torch.bool)).tolist() == [0.0, 0.0]


def test_nearest_rotation_angle_per_joint_either_quaternion_sign():
    # Reference: joint 0 at 0° or 90° about X; joint 1 always at 45°.
    reference = torch.stack([
        torch.stack([_x_rotation_quaternion(0), _x_rotation_quaternion(45)]),
        torch.stack([_x_rotation_quaternion(90), _x_rotation_quaternion(45)]),
    ])
    queries = torch.stack([
        torch.stack([_x_rotation_quaternion(20), _x_rotation_quaternion(45)]),
        torch.stack([-_x_rotation_quaternion(80), _x_rotation_quaternion(-15)]),  # the sign does not matter
    ])
    angles = torch.rad2deg(nearest_rotation_angles(queries, reference))
    assert angles.tolist() == [pytest.approx([20.0, 0.0], abs=1e-9), pytest.approx([10.0, 60.0], abs=1e-9)]


def test_nearest_pose_distance_is_the_rms_joint_distance_to_the_nearest_pose():
    reference = torch.zeros(3, 4, 3, dtype=torch.float64)
    reference[1] += 0.5  # a far-away pose
    reference[2, :, 0] = 0.2
    query = torch.zeros(2, 4, 3, dtype=torch.float64)
    query[0, 2, 1] = 0.03      # one joint of four 3 cm off the first pose: RMS 1.5 cm
    query[1, :, 0] = 0.21      # 1 cm from the third pose at every joint
    assert nearest_pose_distances(query, reference, chunk=1).tolist() == pytest.approx([0.015, 0.01])


def test_heading_and_translation_do_not_change_naturalness(cmu_skeleton):
    sk = cmu_skeleton
    g = torch.Generator().manual_seed(0)
    local = axis_angle_to_matrix(0.3 * torch.randn(5, sk.num_joints, 3, generator=g, dtype=torch.float64))
    root = torch.randn(5, 3, generator=g, dtype=torch.float64)
    _, positions = forward_kinematics(local, root, sk.offsets, sk.parents)
    forward = rest_forward(sk)
    assert forward.tolist() == pytest.approx([0.0, 0.0, 1.0], abs=0.1)  # the CMU rig faces +Z
    reference = NaturalnessReference(matrix_to_quaternion(local), root, positions, forward)
    turned_local, turned_root = rotate_pose_about_vertical(local, root, torch.full((5,), 1.1, dtype=torch.float64))
    turned_root = turned_root + torch.tensor([0.4, 0.0, -2.0], dtype=torch.float64)
    _, turned_positions = forward_kinematics(turned_local, turned_root, sk.offsets, sk.parents)
    turn = heading_angles(turned_local[:, 0], forward) - heading_angles(local[:, 0], forward)
    assert torch.remainder(turn - 1.1 + math.pi, 2 * math.pi) - math.pi == pytest.approx(torch.zeros(5), abs=1e-9)
    a_local, a_rel = remove_heading(turned_local, turned_positions, turned_root, forward)
    b_local, b_rel = remove_heading(local, positions, root, forward)
    assert torch.allclose(a_local, b_local, atol=1e-9) and torch.allclose(a_rel, b_rel, atol=1e-9)
    angles, distances = reference.score(turned_local, turned_positions, turned_root)
    assert float(angles.max()) < 1e-6 and float(distances.max()) < 1e-9
    # A pose with one joint bent 30° further than any reference pose is 30° from the nearest.
    bent = local.clone()
    bent[:, 9] = bent[:, 9] @ axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.radians(30)], dtype=torch.float64))
    _, bent_positions = forward_kinematics(bent, root, sk.offsets, sk.parents)
    angles, distances = reference.score(bent, bent_positions, root)
    assert torch.rad2deg(angles[:, 9]).min() <= 30.0 + 1e-6 and float(distances.min()) > 0.0


def test_percentiles_and_the_paper_summary_max():
    assert percentiles([1.0, 2.0, 3.0, 4.0], "x", 10.0, ("p50", "max", "min", "mean")) == {
        "x_p50": 25.0, "x_max": 40.0, "x_min": 10.0, "x_mean": 25.0}
    assert percentiles([], "x") == {"x_p50": None, "x_p95": None, "x_max": None}
    # The paper summary carries the strict position max (and rotation p95 / max) too.
    from protores.effectors import EffectorBatch

    positions = torch.zeros(1, 3, 3, dtype=torch.float64)
    data = torch.zeros(1, 2, 6, dtype=torch.float64)
    data[0, 0, 0], data[0, 1, 1] = 0.004, 0.150  # 4 mm and 150 mm off
    batch = EffectorBatch(torch.tensor([[0, 1]]), torch.tensor([[POSITION, POSITION]]), data,
                          torch.zeros(1, 2, dtype=torch.float64), torch.ones(1, 2, dtype=torch.float64))
    eye = torch.eye(3, dtype=torch.float64).expand(1, 3, 3, 3)
    s = summarize(pose_metric_samples(batch, positions[:, 0], eye, eye, positions, positions[:, 0], eye, positions))
    assert s["position_effector_mm_max"] == pytest.approx(150.0)
    assert s["rotation_effector_deg_max"] is None and s["look_at_deg_p95"] is None


# ---------------------------------------------------------------- the maker
@pytest.fixture(scope="module")
def editing_set(cmu_small_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("editing") / "cmu-editing"
    make_editing_eval_set(cmu_small_data, out, seed=5, **SMALL)
    return out


def test_maker_is_deterministic_and_seeded(cmu_small_data, editing_set, tmp_path):
    again = tmp_path / "again"
    make_editing_eval_set(cmu_small_data, again, seed=5, **SMALL)
    names = sorted(p.name for p in editing_set.iterdir())
    assert names == sorted(p.name for p in again.iterdir())
    assert len(names) == 2 * len(EDITING_FILES) + 1
    for name in names:
        assert _sha(editing_set / name) == _sha(again / name), name
    other = tmp_path / "other"
    make_editing_eval_set(cmu_small_data, other, seed=6, **SMALL)
    assert _sha(editing_set / "drag.npz") != _sha(other / "drag.npz")


def test_cli_writes_the_editing_scenarios(cmu_small_data, tmp_path, capsys):
    out = tmp_path / "cli"
    assert protores_main(["evalset", "make", "--data", str(cmu_small_data), "--out", str(out), "--seed", "1",
                          "--scenarios", "editing", "--max-poses", "80"]) == 0
    assert "wrote the editing scenarios" in capsys.readouterr().out
    index, _, files = load_eval_set(out)
    assert index["scenarios"] == "editing" and [f.name for f in files] == list(EDITING_FILES)
    sizes = {f.name: f.num_poses for f in files}
    # The small split has fewer than 80 grounded frames: all of them, drags going round again.
    assert sizes["sparse-hand"] == index["num_poses"] <= 80 and sizes["drag"] == 20 * 30 and sizes["look-around"] == 10 * 36


def test_scenario_files_hold_what_they_promise(editing_set):
    index, sk, files = load_eval_set(editing_set)
    by_name = {f.name: f for f in files}
    assert list(by_name) == list(EDITING_FILES)
    lm = find_landmarks(sk)
    feet, hands, head = [lm["left_foot"], lm["right_foot"]], [lm["left_hand"], lm["right_hand"]], lm["head"]
    foot_set = foot_joints(sk)
    assert [sk.names[j] for j in foot_set] == ["rFoot", "rToe", "lFoot", "lToe"]
    for f in files:
        e = f.effectors
        assert torch.all(e.tolerances == 0) and torch.all(e.weights == 1)
        # Every pose is grounded: its lowest foot joint within 10 cm of the floor.
        assert f.global_positions[:, foot_set, 1].min(axis=1).max() <= 0.10
        local = quaternion_to_matrix(torch.from_numpy(f.local_rotations).double())
        rot, pos = forward_kinematics(local, torch.from_numpy(f.root_positions).double(), sk.offsets, sk.parents)
        errors = effector_errors(rot, pos, e)
        kind = f.header["kind"]
        if kind == "sparse":
            assert f.sequence_ids is None and f.focus_effector is None
            assert float(errors.max()) < 1e-5  # the test pose meets a sparse request
            continue
        assert f.focus_effector is not None and np.all(f.focus_effector == 4)
        # Feet pinned, position then rotation, from the test pose.
        assert e.joint_ids[:, :4].tolist() == [[feet[0], feet[0], feet[1], feet[1]]] * f.num_poses
        assert e.types[:, :4].tolist() == [[POSITION, ROTATION, POSITION, ROTATION]] * f.num_poses
        assert float(errors[:, :4].max()) < 1e-5
        rows = torch.arange(f.num_poses)
        mover = e.joint_ids[:, 4]
        target = e.data[:, 4, :3].double()
        if kind == "drag":
            assert f.is_sequence and np.all(f.step_indices == np.tile(np.arange(6), 3))
            assert set(mover.tolist()) <= set(hands + [head]) and torch.all(e.types[:, 4] == POSITION)
            for s in range(3):
                r = np.flatnonzero(f.sequence_ids == s)
                start = pos[r[0], mover[r[0]]]
                path = torch.cat((start[None], target[r]))
                steps = (path[1:] - path[:-1]).norm(dim=-1)
                assert float(steps.max()) < DRAG_LENGTH_RANGE[1] / 6 * 1.5  # small, even steps
                assert DRAG_LENGTH_RANGE[0] - 1e-6 <= float((target[r[-1]] - start).norm()) <= DRAG_LENGTH_RANGE[1] + 1e-6
                top = limb_top(sk, int(mover[r[0]]))
                reach = chain_length(sk, top, int(mover[r[0]]))
                assert float((target[r] - pos[r[0], top]).norm(dim=-1).max()) <= REACH_MARGIN * reach + 1e-5
        elif kind == "unreachable":
            assert not f.is_sequence and set(mover.tolist()) <= set(hands)
            tops = torch.tensor([limb_top(sk, int(h)) for h in mover])
            reach = torch.tensor([chain_length(sk, int(t), int(h)) for t, h in zip(tops, mover)], dtype=torch.float64)
            distance = (target - pos[rows, tops]).norm(dim=-1)
            assert float(target[:, 1].min()) >= 0.15
            assert f.header["arm_reach_m"]["lHand"] == pytest.approx(0.2823 + 0.2367, abs=2e-3)
            if f.name == "unreachable":
                assert distance.tolist() == pytest.approx((UNREACHABLE_FACTOR * reach).tolist(), abs=1e-5)
            else:  # beyond every pinned foot's chain to the hand: no pose with the feet pinned reaches it
                assert torch.all(distance >= UNREACHABLE_FACTOR * reach - 1e-5)
                for foot in feet:
                    body = torch.tensor([chain_length(sk, 0, foot) + chain_length(sk, 0, int(h)) for h in mover],
                                        dtype=torch.float64)
                    assert torch.all((target - pos[:, foot]).norm(dim=-1) > body + FAR_MARGIN - 1e-5)
        elif kind == "look_around":
            assert f.is_sequence and torch.all(e.types[:, 4] == LOOK_AT) and torch.all(mover == head)
            centre = pos[rows, head]
            offset = target - centre
            assert offset[:, 1].abs().max() < 1e-5  # at the head's height
            assert offset.norm(dim=-1).tolist() == pytest.approx([LOOK_AROUND_RADIUS] * f.num_poses, abs=1e-5)
            for s in range(2):
                r = np.flatnonzero(f.sequence_ids == s)
                heading = torch.atan2(offset[r, 0], offset[r, 2])
                turns = torch.remainder(heading[1:] - heading[:-1] + math.pi, 2 * math.pi) - math.pi
                assert turns.abs().tolist() == pytest.approx([2 * math.pi / 8] * 7, abs=1e-4)  # even steps
                assert abs(float(turns.sum())) == pytest.approx(2 * math.pi * 7 / 8, abs=1e-3)  # one way round


def test_old_eval_sets_still_load_without_the_new_arrays(cmu_small_data, tmp_path):
    make_eval_set(cmu_small_data, tmp_path / "old", max_poses=5)
    _, _, files = load_eval_set(tmp_path / "old")
    assert all(not f.is_sequence and f.focus_effector is None for f in files)
    assert all(f.subset(3).num_poses == 3 for f in files)


def test_committed_editing_eval_set_is_intact():
    index = json.loads((COMMITTED / "eval_set.json").read_text())
    assert [e["name"] for e in index["files"]] == list(EDITING_FILES)
    for entry in index["files"]:
        header = json.loads((COMMITTED / f"{entry['name']}.json").read_text())
        assert header["npz_sha256"] == _sha(COMMITTED / f"{entry['name']}.npz")
    _, skeleton, files = load_eval_set(COMMITTED)
    assert skeleton.num_joints == 19
    sizes = {f.name: f.num_poses for f in files}
    assert sizes == {"sparse-hand": 200, "sparse-head": 200, "sparse-hips": 200, "sparse-foot": 200,
                     "sparse-two": 200, "drag": 600, "unreachable": 200, "look-around": 360,
                     "unreachable-far": 200}
    assert sum(p.stat().st_size for p in COMMITTED.iterdir()) < 1_000_000


@pytest.mark.slow
def test_committed_editing_eval_set_regenerates_byte_identically(mocap_dir, tmp_path):
    from protores_training.dataset_builder import BuildOptions, build_dataset

    data = tmp_path / "cmu"
    build_dataset(BuildOptions(bvh_dir=mocap_dir / "cmu-daz", out_dir=data,
                               joints=REPO / "training" / "protores_training" / "configs" / "cmu.json",
                               fps=30.0, seed=0, progress=False))
    out = tmp_path / "cmu-editing"
    assert protores_main(["evalset", "make", "--data", str(data), "--split", "test", "--out", str(out),
                          "--seed", "0", "--scenarios", "editing"]) == 0
    for path in sorted(COMMITTED.iterdir()):
        if path.suffix == ".npz":
            assert _sha(out / path.name) == _sha(path), path.name
        else:  # headers name the source manifest, whose sha256 depends on the build command's paths
            made, committed = (json.loads(p.read_text()) for p in (out / path.name, path))
            for d in (made, committed):
                d.pop("source_manifest_sha256")
                d.pop("npz_sha256", None)
            assert made == committed, path.name


# ---------------------------------------------------------------- scoring
def test_sequences_are_solved_in_order_from_the_previous_answer(editing_set):
    """A fake solver that answers with the current pose it was given, shifted by 1 cm in
    x: after k steps a sequence has moved k cm, so the order and the hand-over show."""
    from protores_training.evaluate import SolvedPoses
    from protores_training.scenario_eval import score_scenario_file, solve_scenario_file

    index, sk, files = load_eval_set(editing_set)
    drag = next(f for f in files if f.name == "drag")
    calls = []

    def solve(batch, current_pose):
        calls.append(current_pose)
        local = quaternion_to_matrix(current_pose.local_rotations.double())
        root = current_pose.root_positions.double() + torch.tensor([0.01, 0.0, 0.0], dtype=torch.float64)
        rot, pos = forward_kinematics(local, root, sk.offsets, sk.parents)
        return SolvedPoses(root, local, rot, pos, current_pose.local_rotations)

    solved = solve_scenario_file(solve, drag)
    assert len(calls) == 6 and all(c.root_positions.shape == (3, 3) for c in calls)
    first = np.flatnonzero(drag.step_indices == 0)
    assert torch.allclose(calls[0].root_positions.double(), torch.from_numpy(drag.root_positions[first]).double())
    for step in range(6):
        rows = np.flatnonzero(drag.step_indices == step)
        moved = solved["root"][rows] - torch.from_numpy(drag.root_positions[rows]).double()
        assert moved[:, 0].tolist() == pytest.approx([0.01 * (step + 1)] * 3, abs=1e-6)
    summary = score_scenario_file(solve, drag, sk)
    # Every step moves every joint 1 cm: the jump ratio is 1 cm over each step's length.
    assert summary["step_mm_max"] == pytest.approx(10.0, abs=1e-3)
    assert summary["jump_ratio_max"] > 0 and math.isfinite(summary["jump_ratio_max"])


def _tiny_dataset(folder: Path, skeleton, files) -> Path:
    """A dataset folder whose train split is a few poses of ``files`` (for naturalness)."""
    from protores_training.npzfile import write_npz_deterministic

    folder.mkdir()
    (folder / "skeleton.json").write_text(json.dumps(skeleton.to_dict()))
    (folder / "manifest.json").write_text(json.dumps({"format": "protores.dataset/1", "name": "tiny"}))
    f = files[0].subset(40)
    write_npz_deterministic(folder / "train.npz", {
        "local_rotations": f.local_rotations, "root_positions": f.root_positions,
        "global_positions": f.global_positions, "clip_ids": np.zeros(f.num_poses, dtype=np.int32)})
    return folder


def test_end_to_end_scenario_eval_with_the_shipped_solver(tmp_path, capsys):
    """The committed scenario files (the shipped model's skeleton), a few poses of each."""
    from service_support import shipped_checkpoint

    _, skeleton, files = load_eval_set(COMMITTED)
    data = _tiny_dataset(tmp_path / "tiny", skeleton, files)
    out = tmp_path / "out"
    rc = protores_main(["eval", "--checkpoint", str(shipped_checkpoint()), "--eval-sets", str(COMMITTED),
                        "--data", str(data), "--posing", "both", "--refine-iterations", "2",
                        "--max-poses", "12", "--timing-solves", "1", "--out", str(out), "--no-progress"])
    assert rc == 0
    printed = capsys.readouterr().out
    for title in ("strict effectors", "Sparse requests", "Drag", "Unreachable hand", "Look-around", "naturalness"):
        assert title in printed, title
    assert "| ProtoRes + refine 2 (classic posing) | drag |" in printed
    results = json.loads((out / "results.json").read_text())
    entry = next(iter(results["datasets"].values()))
    assert set(entry["methods"]) == {"ProtoRes", "ProtoRes (classic posing)", "ProtoRes + refine 2",
                                     "ProtoRes + refine 2 (classic posing)"}
    assert entry["scenario_reference"]["naturalness_pose_mm_p95"] >= 0
    expected = {
        "sparse": ("fk_mse", "grounding_mm_p95", "grounding_mm_max", "grounding_change_mm_p95", "position_mm_max"),
        "drag": ("jump_ratio_p95", "jump_ratio_max", "final_error_mm_max", "pins_mm_max", "step_mm_p95"),
        "unreachable": ("pins_mm_p95", "pins_mm_max", "pins_deg_max", "target_mm_p50", "arm_extension_p50",
                        "aim_deg_p95"),
        "look_around": ("focus_look_at_deg_p95", "focus_look_at_deg_max", "step_mm_max", "pins_mm_max"),
    }
    for label, method in entry["methods"].items():
        assert set(method["scenarios"]) == set(EDITING_FILES), label
        for name, s in method["scenarios"].items():
            keys = expected[s["kind"]] + ("naturalness_rotation_deg_p95", "naturalness_pose_mm_p95")
            if name == "sparse-foot":  # a foot is constrained: no grounding to score
                keys = tuple(k for k in keys if not k.startswith("grounding"))
            for key in keys:
                assert s[key] is not None and math.isfinite(s[key]), (label, name, key)
    refined = entry["methods"]["ProtoRes + refine 2"]["scenarios"]
    plain = entry["methods"]["ProtoRes"]["scenarios"]
    assert refined["sparse-hand"]["position_mm_max"] < plain["sparse-hand"]["position_mm_max"]
    assert (out / "results.md").read_text() in printed
