"""Eval sets (frozen accuracy test files): contents, determinism, the committed CMU set, errors."""
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from protores.cli import main as protores_main
from protores.effectors import LOOK_AT, POSITION, ROTATION
from protores.kinematics import forward_kinematics
from protores.rotations import quaternion_to_matrix
from protores.skeleton import Skeleton
from protores_training.eval_set_maker import make_eval_set
from protores_training.eval_set_requests import find_landmarks, limb_groups
from protores_training.eval_sets import load_eval_set, skeleton_sha256
from protores_training.metrics import look_at_errors_deg, position_effector_errors_mm, rotation_effector_errors_deg

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "eval_sets" / "cmu-test"
FILE_NAMES = [f"random-{n:02d}" for n in range(6, 13)] + ["five-point", "six-point", "look-at"]


@pytest.fixture(scope="module")
def cmu_bench(cmu_small_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "cmu"
    make_eval_set(cmu_small_data, out, split="test", seed=3, max_poses=30)
    return out


def _sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def test_limb_groups_and_landmarks_for_both_skeletons(cmu_small_data, bandai_small_data):
    cmu = Skeleton.load(cmu_small_data / "skeleton.json")
    names = lambda sk, groups: [[sk.names[j] for j in g] for g in groups]  # noqa: E731
    assert names(cmu, limb_groups(cmu)) == [
        ["hip", "abdomen", "chest", "neck", "head"],
        ["rShldr", "rForeArm", "rHand"],
        ["lShldr", "lForeArm", "lHand"],
        ["rThigh", "rShin", "rFoot", "rToe"],
        ["lThigh", "lShin", "lFoot", "lToe"],
    ]
    lm = {k: cmu.names[v] for k, v in find_landmarks(cmu).items()}
    assert lm == {"hips": "hip", "chest": "chest", "neck": "neck", "head": "head", "left_hand": "lHand",
                  "right_hand": "rHand", "left_foot": "lFoot", "right_foot": "rFoot"}
    bandai = Skeleton.load(bandai_small_data / "skeleton.json")
    groups = names(bandai, limb_groups(bandai))
    assert groups[0] == ["Hips", "Spine", "Chest", "Neck", "Head"] and len(groups) == 5
    assert sorted(j for g in groups for j in g) == sorted(bandai.names)  # a partition
    lm = {k: bandai.names[v] for k, v in find_landmarks(bandai).items()}
    assert lm["left_hand"] == "Hand_L" and lm["right_foot"] == "Foot_R" and lm["hips"] == "Hips"


def test_files_hold_what_the_format_promises(cmu_bench):
    index, skeleton, files = load_eval_set(cmu_bench)
    assert [f.name for f in files] == FILE_NAMES
    assert index["seed"] == 3 and index["num_poses"] == 30
    assert index["skeleton_sha256"] == skeleton_sha256(skeleton)
    groups = limb_groups(skeleton)
    lm = find_landmarks(skeleton)
    for f in files:
        e = f.effectors
        assert f.num_poses == 30
        assert torch.all(e.tolerances == 0) and torch.all((e.weights == 0) | (e.weights == 1))
        if f.header["kind"] == "random":
            n = int(f.name.split("-")[1])
            assert e.num_effectors == n and torch.all(e.weights == 1)
            assert set(e.types.unique().tolist()) <= {POSITION, ROTATION}
            for i in range(f.num_poses):
                joints = e.joint_ids[i].tolist()
                assert len(set(joints)) == n  # distinct joints
                positional = {j for j, t in zip(joints, e.types[i].tolist()) if t == POSITION}
                assert all(positional & set(g) for g in groups)  # one position per limb group
    fixed = {f.name: f for f in files}
    five = fixed["five-point"].effectors
    assert five.joint_ids[0].tolist() == [lm[k] for k in ("chest", "left_hand", "right_hand", "left_foot", "right_foot")]
    assert torch.all(five.types == POSITION)
    six = fixed["six-point"].effectors
    assert six.joint_ids[0].tolist() == [lm[k] for k in ("hips", "neck", "left_hand", "right_hand", "left_foot", "right_foot")]
    look = fixed["look-at"].effectors
    assert (look.types == LOOK_AT).sum(dim=1).tolist() == [1] * 30
    assert torch.all(look.joint_ids[look.types == LOOK_AT] == lm["head"])


def test_ground_truth_satisfies_every_effector(cmu_bench):
    _, skeleton, files = load_eval_set(cmu_bench)
    for f in files:
        local = quaternion_to_matrix(torch.from_numpy(f.local_rotations).double())
        rot, pos = forward_kinematics(local, torch.from_numpy(f.root_positions).double(), skeleton.offsets, skeleton.parents)
        assert np.allclose(pos.numpy(), f.global_positions, atol=1e-5)
        assert float(position_effector_errors_mm(f.effectors, pos).max()) < 0.01
        rot_err = rotation_effector_errors_deg(f.effectors, rot)
        assert rot_err.numel() == 0 or float(rot_err.max()) < 0.05
        look_err = look_at_errors_deg(f.effectors, rot, pos)
        assert look_err.numel() == 0 or float(look_err.max()) < 0.05


def test_same_inputs_and_seed_give_identical_files(cmu_small_data, cmu_bench, tmp_path):
    again = tmp_path / "again"
    assert protores_main(["evalset", "make", "--data", str(cmu_small_data), "--out", str(again),
                          "--seed", "3", "--max-poses", "30"]) == 0
    produced = sorted(p.name for p in cmu_bench.iterdir())
    assert produced == sorted(p.name for p in again.iterdir())
    for name in produced:
        assert _sha(cmu_bench / name) == _sha(again / name), name
    other = tmp_path / "other-seed"
    make_eval_set(cmu_small_data, other, seed=4, max_poses=30)
    assert _sha(cmu_bench / "random-08.npz") != _sha(other / "random-08.npz")


def test_committed_cmu_eval_set_is_intact():
    index = json.loads((COMMITTED / "eval_set.json").read_text())
    assert [e["name"] for e in index["files"]] == FILE_NAMES
    for entry in index["files"]:
        header = json.loads((COMMITTED / f"{entry['name']}.json").read_text())
        assert header["npz_sha256"] == _sha(COMMITTED / f"{entry['name']}.npz")
    _, skeleton, files = load_eval_set(COMMITTED)
    assert skeleton.num_joints == 19 and all(f.num_poses == index["num_poses"] for f in files)
    assert sum(p.stat().st_size for p in COMMITTED.iterdir()) < 5_000_000


def test_bad_input_is_a_clear_cli_error(tmp_path, capsys, cmu_bench):
    assert protores_main(["evalset", "make", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "no such dataset folder" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    for p in cmu_bench.iterdir():
        (broken / p.name).write_bytes(p.read_bytes())
    (broken / "random-07.npz").write_bytes(b"not a zip")
    assert protores_main(["eval", "--eval-sets", str(broken), "--classic-ik", "--data", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "random-07.npz" in err and "cannot read: not a complete .npz archive" in err
    assert "protores evalset make" in err and "zip" not in err.split("random-07.npz", 1)[1]  # not zipfile's words


def test_an_npz_of_pickled_objects_is_refused_without_numpy_advice(tmp_path, capsys, cmu_bench):
    pickled = tmp_path / "pickled"
    pickled.mkdir()
    for p in cmu_bench.iterdir():
        (pickled / p.name).write_bytes(p.read_bytes())
    np.savez(pickled / "random-07.npz", joint_ids=np.array([{"not": "an array"}], dtype=object))
    assert protores_main(["eval", "--eval-sets", str(pickled), "--classic-ik", "--data", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "random-07.npz: refused: it holds Python objects (pickled), not plain arrays" in err
    assert "allow_pickle" not in err  # numpy's message would point at loading it with pickles allowed


def test_a_folder_in_the_earlier_format_is_refused_with_the_command_that_remakes_it(tmp_path, capsys):
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    index = json.loads((COMMITTED / "eval_set.json").read_text())
    (earlier / "benchmark.json").write_text(json.dumps(dict(index, format="protores.benchmark/1")))
    assert protores_main(["eval", "--eval-sets", str(earlier), "--classic-ik", "--data", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "earlier format (benchmark.json)" in err and "protores evalset make" in err
