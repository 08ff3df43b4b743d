"""The dataset builder and loader, checked against an independent BVH path.

The independent path is a deliberately plain parser and per-joint float64 loop written
here (it shares no code with the importer): it reads the BVH text, applies each joint's
channels one at a time with 3x3 numpy matrices, and gives world positions in metres.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import torch

from protores.cli import main as protores_main
from protores.errors import ProtoresError
from protores.kinematics import forward_kinematics
from protores.rotations import geodesic_angle, quaternion_slerp, quaternion_to_matrix
from protores_training.dataset import SPLITS, load_split
from protores_training.dataset_builder import BuildOptions, build_dataset, nominal_fps, resample_plan, split_clips

from conftest import BANDAI_SMALL_CLIPS, CMU_SMALL_CLIPS, CONFIGS


# ---------------------------------------------------------------------- independent path
def plain_bvh(path):
    """(nodes, frame lines): each node a dict name/parent/offset/channels/end."""
    text = open(path, encoding="latin-1").read().replace("\r", "")
    header, motion = text.split("MOTION", 1)
    tokens = header.split()
    nodes, stack, i = [], [], 0
    while i < len(tokens):
        token = tokens[i]
        if token in ("ROOT", "JOINT"):
            nodes.append({"name": tokens[i + 1], "parent": stack[-1] if stack else -1, "channels": [], "end": False})
            i += 2
        elif token == "End":
            nodes.append({"name": "End Site", "parent": stack[-1], "channels": [], "end": True})
            i += 2
        elif token == "{":
            stack.append(len(nodes) - 1)
            i += 1
        elif token == "}":
            stack.pop()
            i += 1
        elif token == "OFFSET":
            nodes[stack[-1]]["offset"] = [float(v) for v in tokens[i + 1:i + 4]]
            i += 4
        elif token == "CHANNELS":
            count = int(tokens[i + 1])
            nodes[stack[-1]]["channels"] = tokens[i + 2:i + 2 + count]
            i += 2 + count
        else:
            i += 1
    lines = [l for l in motion.split("\n") if l.strip()]
    assert lines[0].startswith("Frames:") and lines[1].startswith("Frame Time:")
    return nodes, lines[2:]


def plain_rotation(axis, degrees):
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def plain_world_positions(nodes, line, scale=0.01):
    """World position (metres) of every node for one frame line, one joint at a time."""
    values = [float(v) for v in line.split()]
    k, world_rotation, world_position = 0, [], []
    for node in nodes:
        translation, rotation = list(node["offset"]), np.eye(3)
        for channel in node["channels"]:
            if channel.endswith("position"):
                translation["XYZ".index(channel[0])] = values[k]
            else:
                rotation = rotation @ plain_rotation(channel[0], values[k])
            k += 1
        translation = np.array(translation) * scale
        if node["parent"] < 0:
            world_rotation.append(rotation)
            world_position.append(translation)
        else:
            parent = node["parent"]
            world_position.append(world_position[parent] + world_rotation[parent] @ translation)
            world_rotation.append(world_rotation[parent] @ rotation)
    return np.array(world_position)


def plain_node_of(nodes, name, end_sites):
    if name in end_sites:
        parent = next(i for i, n in enumerate(nodes) if n["name"] == end_sites[name])
        return next(i for i, n in enumerate(nodes) if n["end"] and n["parent"] == parent)
    return next(i for i, n in enumerate(nodes) if n["name"] == name and not n["end"])


def sha256_of_folder(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


# ---------------------------------------------------------------------- acceptance
@pytest.mark.parametrize(
    "fixture, sub, config, step, skip",
    [("cmu_small_data", "cmu-daz", "cmu.json", 4, 1), ("bandai_small_data", "bandai-1/data", "bandai.json", 1, 0)],
)
def test_builder_matches_independent_bvh_path(request, mocap_dir, fixture, sub, config, step, skip):
    data_dir = request.getfixturevalue(fixture)
    selection = json.loads((CONFIGS / config).read_text())
    end_sites = selection.get("end_sites", {})
    checked_clips = 0
    for split in SPLITS:
        data = load_split(data_dir, split)
        assert data.skeleton.names == selection["joints"]
        for clip_id in np.unique(data.clip_ids):
            clip = data.manifest["clips"][clip_id]
            nodes, lines = plain_bvh(mocap_dir / sub / clip["file"])
            assert len(lines) == clip["source_frames"]
            rows = np.flatnonzero(data.clip_ids == clip_id)
            frames = data.source_frames[rows]
            # which source frames survive: every step-th from `skip`, minus exact duplicates
            expected_frames = np.arange(skip, len(lines), step)
            assert set(frames.tolist()) <= set(expected_frames.tolist())
            assert len(rows) == len(expected_frames) - clip["duplicates_dropped"]
            kept_nodes = [plain_node_of(nodes, name, end_sites) for name in data.skeleton.names]
            for row, frame in zip(rows, frames):
                expected = plain_world_positions(nodes, lines[int(frame)])[kept_nodes]
                assert np.abs(data.global_positions[row] - expected).max() < 1e-4
            checked_clips += 1
    clips = {"cmu_small_data": CMU_SMALL_CLIPS, "bandai_small_data": BANDAI_SMALL_CLIPS}[fixture]
    assert checked_clips == len(clips)


@pytest.mark.parametrize("fixture", ["cmu_small_data", "bandai_small_data"])
def test_fk_of_stored_rotations_reproduces_stored_positions(request, fixture):
    data_dir = request.getfixturevalue(fixture)
    for split in SPLITS:
        data = load_split(data_dir, split)
        assert data.num_frames > 0
        assert data.local_rotations.dtype == np.float32 and np.all(data.local_rotations[..., 3] >= 0)
        assert np.allclose(np.linalg.norm(data.local_rotations, axis=-1), 1.0, atol=1e-6)
        rotations = quaternion_to_matrix(torch.from_numpy(data.local_rotations).double())
        _, positions = forward_kinematics(
            rotations, torch.from_numpy(data.root_positions).double(), data.skeleton.offsets, data.skeleton.parents
        )
        assert np.abs(positions.numpy() - data.global_positions).max() < 1e-5
        assert np.array_equal(data.global_positions[:, 0], data.root_positions)


def test_split_is_by_clip_and_manifest_counts_agree(cmu_small_data):
    manifest = json.loads((cmu_small_data / "manifest.json").read_text())
    seen = {}
    for split in SPLITS:
        data = load_split(cmu_small_data, split)
        ids = set(np.unique(data.clip_ids).tolist())
        assert all(manifest["clips"][i]["split"] == split for i in ids)
        assert not ids & set(seen), "a clip appears in two splits"
        seen.update(dict.fromkeys(ids, split))
        assert manifest["splits"][split]["frames"] == data.num_frames
    assert sorted(c["file"] for c in manifest["clips"]) == sorted(CMU_SMALL_CLIPS)
    for clip in manifest["clips"]:
        assert len(clip["sha256"]) == 64
        assert clip["kept_frames"] == clip["resampled_frames"] - clip["duplicates_dropped"]
    assert manifest["options"]["fps"] == 30 and manifest["options"]["seed"] == 0


def test_split_clips_is_seeded_80_10_10():
    names = split_clips(142, seed=0)
    assert (names.count("train"), names.count("val"), names.count("test")) == (114, 14, 14)
    assert split_clips(142, seed=0) == names and split_clips(142, seed=1) != names
    assert sorted(split_clips(6, seed=0)) == ["test", "train", "train", "train", "train", "val"]
    with pytest.raises(ProtoresError, match="at least 3 clips"):
        split_clips(2, seed=0)


def test_same_inputs_and_seed_give_identical_files(tmp_path, mocap_dir, bandai_small_data):
    out = tmp_path / "again"
    build_dataset(
        BuildOptions(
            bvh_dir=mocap_dir / "bandai-1" / "data", out_dir=out, joints=CONFIGS / "bandai.json",
            seed=0, progress=False, files=list(BANDAI_SMALL_CLIPS),
        )
    )
    assert sha256_of_folder(out) == sha256_of_folder(bandai_small_data)
    other_seed = tmp_path / "seed1"
    build_dataset(
        BuildOptions(
            bvh_dir=mocap_dir / "bandai-1" / "data", out_dir=other_seed, joints=CONFIGS / "bandai.json",
            seed=1, progress=False, files=list(BANDAI_SMALL_CLIPS),
        )
    )
    assert sha256_of_folder(other_seed)["train.npz"] != sha256_of_folder(out)["train.npz"]


def test_deterministic_npz_writer_keeps_shapes_and_bytes(tmp_path):
    from protores_training.npzfile import write_npz_deterministic

    arrays = {"text": np.array('{"a": 1}'), "scalar": np.array(2.5), "grid": np.arange(12.0).reshape(3, 4).T}
    for compress in (False, True):
        a, b = tmp_path / f"a{compress}.npz", tmp_path / f"b{compress}.npz"
        write_npz_deterministic(a, arrays, compress=compress)
        write_npz_deterministic(b, arrays, compress=compress)
        assert a.read_bytes() == b.read_bytes()
        with np.load(a, allow_pickle=False) as back:
            assert back.files == ["text", "scalar", "grid"]
            # 0-d arrays stay 0-d (a string reads back as itself), the transposed grid as is
            assert back["text"].shape == () and str(back["text"]) == '{"a": 1}'
            assert back["scalar"].shape == () and float(back["scalar"]) == 2.5
            assert np.array_equal(back["grid"], arrays["grid"])


def test_fraction_keeps_a_seeded_subset(tmp_path, mocap_dir, cmu_small_data):
    out = tmp_path / "half"
    build_dataset(
        BuildOptions(
            bvh_dir=mocap_dir / "cmu-daz", out_dir=out, joints=CONFIGS / "cmu.json", fps=30, fraction=0.5,
            seed=0, progress=False, files=list(CMU_SMALL_CLIPS),
        )
    )
    for split in SPLITS:
        full, half = load_split(cmu_small_data, split), load_split(out, split)
        assert half.num_frames == round(0.5 * full.num_frames)
        full_keys = set(zip(full.clip_ids.tolist(), full.source_frames.tolist()))
        half_keys = list(zip(half.clip_ids.tolist(), half.source_frames.tolist()))
        assert set(half_keys) <= full_keys and half_keys == sorted(half_keys)


def test_exact_duplicate_frames_are_dropped(tmp_path, mocap_dir):
    bvh = tmp_path / "bvh"
    bvh.mkdir()
    source = mocap_dir / "bandai-1" / "data"
    (bvh / "a.bvh").symlink_to(source / BANDAI_SMALL_CLIPS[0])
    (bvh / "b_copy_of_a.bvh").symlink_to(source / BANDAI_SMALL_CLIPS[0])
    (bvh / "c.bvh").symlink_to(source / BANDAI_SMALL_CLIPS[1])
    manifest = build_dataset(BuildOptions(bvh_dir=bvh, out_dir=tmp_path / "out", joints=CONFIGS / "bandai.json", progress=False))
    a, copy, c = manifest["clips"]
    assert copy["file"] == "b_copy_of_a.bvh"
    assert copy["duplicates_dropped"] == copy["resampled_frames"] and copy["kept_frames"] == 0
    assert a["kept_frames"] == a["resampled_frames"] - a["duplicates_dropped"]
    assert manifest["duplicates_dropped"] >= copy["resampled_frames"]


def test_non_integer_rate_is_interpolated(tmp_path, mocap_dir, bandai_small_data):
    out = tmp_path / "fps20"
    build_dataset(
        BuildOptions(
            bvh_dir=mocap_dir / "bandai-1" / "data", out_dir=out, joints=CONFIGS / "bandai.json", fps=20,
            progress=False, files=list(BANDAI_SMALL_CLIPS),
        )
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert "slerp" in manifest["resampling"]
    for split in SPLITS:
        native, resampled = load_split(bandai_small_data, split), load_split(out, split)
        for clip in np.unique(resampled.clip_ids):
            times = resampled.source_frames[resampled.clip_ids == clip]
            source_count = manifest["clips"][clip]["source_frames"]
            assert np.allclose(np.diff(times), 1.5, atol=1e-6)
            assert len(times) == math.floor((source_count - 1) / 1.5) + 1
            # whole source frames are reproduced; half frames lie between their neighbours
            native_rows = {t: i for i, t in zip(np.flatnonzero(native.clip_ids == clip), native.source_frames[native.clip_ids == clip])}
            rows = np.flatnonzero(resampled.clip_ids == clip)
            for row, t in zip(rows, times):
                if t == int(t) and t in native_rows:
                    assert np.allclose(resampled.global_positions[row], native.global_positions[native_rows[t]], atol=1e-6)
                elif math.floor(t) in native_rows and math.ceil(t) in native_rows:
                    lo, hi = native_rows[math.floor(t)], native_rows[math.ceil(t)]
                    q = torch.from_numpy(resampled.local_rotations[row]).double()
                    q_lo = torch.from_numpy(native.local_rotations[lo]).double()
                    q_hi = torch.from_numpy(native.local_rotations[hi]).double()
                    m, m_lo, m_hi = (quaternion_to_matrix(x) for x in (q, q_lo, q_hi))
                    # on the geodesic, halfway: both legs equal half the whole arc
                    whole = geodesic_angle(m_lo, m_hi)
                    assert torch.allclose(geodesic_angle(m_lo, m), whole / 2, atol=1e-5)
                    assert torch.allclose(geodesic_angle(m, m_hi), whole / 2, atol=1e-5)
                    mid_root = (native.root_positions[lo] + native.root_positions[hi]) / 2
                    assert np.allclose(resampled.root_positions[row], mid_root, atol=1e-6)


def test_resample_plan_and_slerp():
    assert resample_plan(10, 120.0000480000192, 30, skip=1)[0] == 4
    step, times = resample_plan(10, 120.0000480000192, 30, skip=1)
    assert times.tolist() == [1, 5, 9]
    step, times = resample_plan(7, 30.0, 20.0)
    assert step is None and times.tolist() == [0, 1.5, 3, 4.5, 6]
    # the files' rounded frame times (0.0333333 s) still mean 30 fps
    assert resample_plan(7, 1 / 0.0333333, 20.0)[1].tolist() == [0, 1.5, 3, 4.5, 6]
    assert nominal_fps(1 / 0.00833333) == 120.0 and nominal_fps(29.97) == 29.97
    q0 = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64)
    q1 = torch.tensor([0.0, math.sin(0.5), 0.0, math.cos(0.5)], dtype=torch.float64)  # 1 rad about Y
    half = quaternion_slerp(q0, q1, torch.tensor(0.5, dtype=torch.float64))
    assert torch.allclose(half, torch.tensor([0.0, math.sin(0.25), 0.0, math.cos(0.25)], dtype=torch.float64))
    # the short way round: -q1 is the same rotation
    assert torch.allclose(quaternion_slerp(q0, -q1, torch.tensor(0.5, dtype=torch.float64)), half)


# ---------------------------------------------------------------------- bad input via the CLI
def _folder_with(tmp_path, mocap_dir, broken_text=None, broken_name="zz_broken.bvh"):
    bvh = tmp_path / "bvh"
    bvh.mkdir()
    for name in BANDAI_SMALL_CLIPS[:3]:
        (bvh / name).symlink_to(mocap_dir / "bandai-1" / "data" / name)
    if broken_text is not None:
        (bvh / broken_name).write_text(broken_text)
    return bvh


def _bandai_text(mocap_dir):
    return (mocap_dir / "bandai-1" / "data" / BANDAI_SMALL_CLIPS[3]).read_text()


def _run_cli(argv, capsys):
    rc = protores_main(argv)
    captured = capsys.readouterr()
    return rc, captured.err


def _no_leftovers(parent):
    return [p.name for p in parent.iterdir() if ".building-" in p.name or ".previous-" in p.name]


def _broken_variants(text):
    """(case, broken text, regex of the expected message) for three kinds of damage."""
    lines = text.split("\n")
    cut = text[: len(text) * 2 // 3]
    truncated = (cut, rf"zz_broken\.bvh:{cut.count(chr(10)) + 1}: frame has \d+ values, the hierarchy declares 132 channels \(truncated file\?\)")
    spine = next(i for i, l in enumerate(lines) if "JOINT Spine" in l)
    channel_line = next(i for i in range(spine, len(lines)) if "CHANNELS" in lines[i])
    wrong = list(lines)
    wrong[channel_line] = wrong[channel_line].replace("CHANNELS 6", "CHANNELS 5")
    channels = ("\n".join(wrong), rf"zz_broken\.bvh:{channel_line + 1}: CHANNELS of 'Spine' says 5 channels but lists 6")
    frame_line = next(i for i, l in enumerate(lines) if l.startswith("Frame Time")) + 10
    bad = list(lines)
    tokens = bad[frame_line].split(" ")
    tokens[7] = "1,5"
    bad[frame_line] = " ".join(tokens)
    non_numeric = ("\n".join(bad), rf"zz_broken\.bvh:{frame_line + 1}: '1,5' is not a finite number")
    return {"truncated": truncated, "channels": channels, "non-numeric": non_numeric}


@pytest.mark.parametrize("case", ["truncated", "channels", "non-numeric"])
def test_bad_bvh_gives_clear_error_and_leaves_out_untouched(tmp_path, mocap_dir, capsys, case):
    broken, pattern = _broken_variants(_bandai_text(mocap_dir))[case]
    bvh = _folder_with(tmp_path, mocap_dir, broken)
    out = tmp_path / "out"
    rc, err = _run_cli(["data", "build", "--bvh", str(bvh), "--out", str(out), "--joints", str(CONFIGS / "bandai.json"), "--quiet"], capsys)
    assert rc == 2
    assert err.startswith("protores data: error: ") and "Traceback" not in err
    assert re.search(pattern, err), err
    assert not out.exists()
    assert _no_leftovers(tmp_path) == []


def test_unknown_joint_in_config_via_cli(tmp_path, mocap_dir, capsys):
    bvh = _folder_with(tmp_path, mocap_dir)
    config = json.loads((CONFIGS / "bandai.json").read_text())
    config["joints"].append("Tail")
    path = tmp_path / "joints.json"
    path.write_text(json.dumps(config))
    out = tmp_path / "out"
    rc, err = _run_cli(["data", "build", "--bvh", str(bvh), "--out", str(out), "--joints", str(path), "--quiet"], capsys)
    assert rc == 2 and "joints.json: unknown joint 'Tail'" in err
    assert not out.exists()


def test_failed_rebuild_keeps_the_previous_dataset(tmp_path, mocap_dir, capsys):
    bvh = _folder_with(tmp_path, mocap_dir)
    out = tmp_path / "out"
    argv = ["data", "build", "--bvh", str(bvh), "--out", str(out), "--joints", str(CONFIGS / "bandai.json"), "--quiet"]
    rc, _ = _run_cli(argv, capsys)
    assert rc == 0
    before = sha256_of_folder(out)
    (bvh / "zz_broken.bvh").write_text(_bandai_text(mocap_dir)[:5000])
    rc, err = _run_cli(argv, capsys)
    assert rc == 2 and "zz_broken.bvh:" in err
    assert sha256_of_folder(out) == before
    assert _no_leftovers(tmp_path) == []
    (bvh / "zz_broken.bvh").unlink()
    rc, _ = _run_cli(argv, capsys)  # a good rebuild replaces it, identically
    assert rc == 0 and sha256_of_folder(out) == before


def test_cli_refuses_bad_options(tmp_path, mocap_dir, capsys):
    bvh = _folder_with(tmp_path, mocap_dir)
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "keep.txt").write_text("mine")
    cases = [
        (["--bvh", str(tmp_path / "missing"), "--out", str(tmp_path / "o")], "no such folder"),
        (["--bvh", str(tmp_path / "notes"), "--out", str(tmp_path / "o")], "no .bvh files"),
        (["--bvh", str(bvh), "--out", str(tmp_path / "o"), "--fraction", "0"], "--fraction must be in (0, 1]"),
        (["--bvh", str(bvh), "--out", str(tmp_path / "o"), "--fps", "-5"], "--fps must be positive"),
        (["--bvh", str(bvh), "--out", str(tmp_path / "notes")], "exists and is not a dataset folder"),
        (["--bvh", str(bvh), "--out", str(tmp_path / "o"), "--joints", str(tmp_path / "nope.json")], "nope.json: cannot read joint config"),
    ]
    for extra, message in cases:
        rc, err = _run_cli(["data", "build", "--quiet"] + extra, capsys)
        assert rc == 2 and message in err, (extra, err)
    assert (tmp_path / "notes" / "keep.txt").read_text() == "mine"
    assert not (tmp_path / "o").exists()


def test_console_script_exit_status_and_info(tmp_path, mocap_dir, bandai_small_data, capsys):
    bvh = _folder_with(tmp_path, mocap_dir, _bandai_text(mocap_dir)[:3000])
    result = subprocess.run(
        [sys.executable, "-m", "protores.cli", "data", "build", "--bvh", str(bvh), "--out", str(tmp_path / "o"),
         "--joints", str(CONFIGS / "bandai.json"), "--quiet"],
        capture_output=True, text=True, env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert result.returncode == 2
    assert "zz_broken.bvh:" in result.stderr and "Traceback" not in result.stderr
    assert protores_main(["data", "info", str(bandai_small_data)]) == 0
    out = capsys.readouterr().out
    assert "6 clips, 21 joints" in out
    assert re.search(r"train +4 clips +\d+ frames", out), out


# ---------------------------------------------------------------------- loader errors
def test_load_split_errors_name_file_and_field(tmp_path, bandai_small_data):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(bandai_small_data, broken)
    with pytest.raises(ProtoresError, match="unknown split 'dev'"):
        load_split(broken, "dev")
    with np.load(broken / "val.npz") as archive:
        arrays = {k: archive[k] for k in archive.files}
    good_root = arrays["root_positions"]
    arrays["root_positions"] = good_root[:, :2]
    np.savez(broken / "val.npz", **arrays)
    with pytest.raises(ProtoresError, match=r"val\.npz: 'root_positions' has shape \(\d+, 2\)"):
        load_split(broken, "val")
    arrays["root_positions"] = good_root
    del arrays["clip_ids"]
    np.savez(broken / "val.npz", **arrays)
    with pytest.raises(ProtoresError, match=r"val\.npz: lacks the array 'clip_ids'"):
        load_split(broken, "val")
    (broken / "test.npz").write_bytes(b"not a zip")
    with pytest.raises(ProtoresError, match=r"test\.npz: cannot read"):
        load_split(broken, "test")
    (broken / "train.npz").unlink()
    with pytest.raises(ProtoresError, match=r"train\.npz: missing"):
        load_split(broken, "train")
    (broken / "skeleton.json").write_text("{")
    with pytest.raises(ProtoresError, match=r"skeleton\.json: line \d+ column \d+: not valid JSON"):
        load_split(broken, "val")
    with pytest.raises(ProtoresError, match="no such dataset folder"):
        load_split(tmp_path / "nothing", "train")


# ---------------------------------------------------------------------- full builds (slow)
@pytest.mark.slow
@pytest.mark.parametrize(
    "sub, config, fps, joints, clips, frames",
    [("cmu-daz", "cmu.json", 30, 19, 142, 36207), ("bandai-1/data", "bandai.json", None, 21, 174, 31913)],
)
def test_full_shared_datasets_build(tmp_path, mocap_dir, sub, config, fps, joints, clips, frames):
    manifest = build_dataset(
        BuildOptions(bvh_dir=mocap_dir / sub, out_dir=tmp_path / "full", joints=CONFIGS / config, fps=fps, seed=0, progress=False)
    )
    assert manifest["num_joints"] == joints and manifest["num_clips"] == clips
    assert sum(manifest["splits"][s]["frames"] for s in SPLITS) == frames
    test = load_split(tmp_path / "full", "test")
    end_sites = json.loads((CONFIGS / config).read_text()).get("end_sites", {})
    parsed = {}
    for row in range(0, test.num_frames, 97):
        clip_id = int(test.clip_ids[row])
        if clip_id not in parsed:
            parsed[clip_id] = plain_bvh(mocap_dir / sub / manifest["clips"][clip_id]["file"])
        nodes, lines = parsed[clip_id]
        kept = [plain_node_of(nodes, n, end_sites) for n in test.skeleton.names]
        expected = plain_world_positions(nodes, lines[int(test.source_frames[row])])[kept]
        assert np.abs(test.global_positions[row] - expected).max() < 1e-4
    assert len(parsed) >= 5


def test_reading_a_dataset_does_not_load_the_builder():
    # The format module is what training and evaluation read; the builder (and its BVH
    # reader) loads only for 'protores data build'. The builder's names live in the builder.
    code = ("import sys, protores_training.dataset as d; "
            "print('protores_training.dataset_builder' in sys.modules, hasattr(d, 'build_dataset'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]
