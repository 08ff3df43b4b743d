"""Joint selection with exact folding (``protores_training.joints``), on real files and
random rigs: dropped joints fold into their kept children without moving any kept joint."""
from __future__ import annotations

import json
from typing import List, Tuple

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from protores.errors import ProtoresError
from protores.kinematics import forward_kinematics
from protores_training.bvh import local_rotation_matrices, local_translations, parse_bvh, read_bvh
from protores_training.joints import JointSelection, all_joints_selection, fold_motion, load_selection

from conftest import BANDAI_CLIP, CMU_CLIP, CONFIGS


def full_hierarchy_fk(motion, scale):
    """World rotations and positions of every node (End Sites included), unfolded."""
    rotations = local_rotation_matrices(motion)
    translations = torch.from_numpy(local_translations(motion, scale))
    world_r, world_p = [], []
    for i, parent in enumerate(motion.parents):
        if parent < 0:
            world_r.append(rotations[:, i])
            world_p.append(translations[:, i])
        else:
            world_p.append(world_p[parent] + (world_r[parent] @ translations[:, i, :, None])[..., 0])
            world_r.append(world_r[parent] @ rotations[:, i])
    return torch.stack(world_r, 1), torch.stack(world_p, 1)


def kept_node_indices(motion, selection):
    out = []
    for name in selection.joints:
        if name in selection.end_sites:
            out.append(motion.end_sites_of(motion.joint_index(selection.end_sites[name]))[0])
        else:
            out.append(motion.joint_index(name))
    return out



# ---------------------------------------------------------------------- selection: bad input
def test_unknown_joint_in_selection_config(tmp_path, cmu_motion):
    config = json.loads((CONFIGS / "cmu.json").read_text())
    config["joints"][3] = "neckk"
    path = tmp_path / "sel.json"
    path.write_text(json.dumps(config))
    with pytest.raises(ProtoresError, match=r"sel\.json: unknown joint 'neckk' \(not in .*09_03\.bvh"):
        fold_motion(cmu_motion, load_selection(path))


def test_bad_selection_configs(tmp_path, cmu_motion):
    path = tmp_path / "sel.json"
    path.write_text('{"joints": ["hip",]}')
    with pytest.raises(ProtoresError, match=r"sel\.json: line 1 column \d+: not valid JSON"):
        load_selection(path)
    path.write_text(json.dumps({"joints": ["hip"], "scael": 0.01}))
    with pytest.raises(ProtoresError, match=r"sel\.json: unknown field\(s\) \['scael'\]"):
        load_selection(path)
    path.write_text(json.dumps({"joints": ["hip", "chest", "abdomen"]}))
    with pytest.raises(ProtoresError, match="'chest' is listed before its kept ancestor 'abdomen'"):
        fold_motion(cmu_motion, load_selection(path))
    path.write_text(json.dumps({"joints": ["chest", "hip"]}))
    with pytest.raises(ProtoresError, match="must be an ancestor of all kept joints"):
        fold_motion(cmu_motion, load_selection(path))


# ---------------------------------------------------------------------- folding
def assert_fold_keeps_kept_joints(motion, selection, folded, position_atol):
    """FK of the folded motion equals the full hierarchy's FK on every kept joint."""
    world_r, world_p = full_hierarchy_fk(motion, selection.scale)
    kept = kept_node_indices(motion, selection)
    skeleton = folded.skeleton
    rotations, positions = forward_kinematics(folded.local_rotations, folded.root_positions,
                                              skeleton.offsets, skeleton.parents)
    assert torch.allclose(positions, world_p[:, kept], atol=position_atol)
    assert torch.allclose(rotations, world_r[:, kept], atol=1e-9)


@pytest.mark.parametrize("clip, config", [(CMU_CLIP, "cmu.json"), (BANDAI_CLIP, "bandai.json")])
def test_folding_keeps_world_positions_and_rotations(mocap_dir, clip, config):
    motion = read_bvh(mocap_dir / clip)
    selection = load_selection(CONFIGS / config)
    folded = fold_motion(motion, selection)
    skeleton = folded.skeleton
    assert skeleton.num_joints == len(selection.joints) < sum(not n.is_end_site for n in motion.nodes)
    assert_fold_keeps_kept_joints(motion, selection, folded, position_atol=1e-6)


def test_folding_a_constant_non_identity_joint_is_exact(cmu_motion):
    # Give CMU's (normally zero) right collar a constant twist: still foldable, still exact.
    motion = cmu_motion.with_frames(slice(0, 200))
    motion.values = motion.values.copy()
    collar = motion.joint_index("rCollar")
    motion.values[:, motion.channel_columns()[collar]] = [20.0, -10.0, 35.0]
    selection = load_selection(CONFIGS / "cmu.json")
    folded = fold_motion(motion, selection)
    shoulder = selection.joints.index("rShldr")
    assert not np.allclose(folded.skeleton.offsets[shoulder], fold_motion(cmu_motion, selection).skeleton.offsets[shoulder])
    assert_fold_keeps_kept_joints(motion, selection, folded, position_atol=1e-9)


def test_folding_a_moving_joint_is_refused(cmu_motion):
    motion = cmu_motion.with_frames(slice(0, 50))
    motion.values = motion.values.copy()
    collar = motion.joint_index("lCollar")
    motion.values[:, motion.channel_columns()[collar].start] = np.linspace(0, 10, 50)
    with pytest.raises(ProtoresError, match=r"joint 'lShldr' cannot be kept exactly: .*dropped joint\(s\) \['lCollar'\] varies"):
        fold_motion(motion, load_selection(CONFIGS / "cmu.json"))


def test_dropped_root_becomes_world_transform(bandai_motion):
    selection = load_selection(CONFIGS / "bandai.json")
    folded = fold_motion(bandai_motion, selection)
    world_r, world_p = full_hierarchy_fk(bandai_motion, 0.01)
    hips = bandai_motion.joint_index("Hips")
    assert torch.allclose(folded.root_positions, world_p[:, hips], atol=1e-12)
    assert torch.allclose(folded.local_rotations[:, 0], world_r[:, hips], atol=1e-12)


def test_end_site_joint_has_identity_rotation_and_end_site_offset(cmu_motion):
    selection = load_selection(CONFIGS / "cmu.json")
    folded = fold_motion(cmu_motion, selection)
    toe = selection.joints.index("rToe")
    end_site = cmu_motion.end_sites_of(cmu_motion.joint_index("rFoot"))[0]
    assert np.allclose(folded.skeleton.offsets[toe], cmu_motion.nodes[end_site].offset * 0.01)
    assert torch.equal(folded.local_rotations[:, toe], torch.eye(3, dtype=torch.float64).expand(cmu_motion.num_frames, 3, 3))


def test_keeping_every_joint_changes_nothing(cmu_motion):
    selection = all_joints_selection(cmu_motion, scale=0.01)
    folded = fold_motion(cmu_motion, selection)
    kept = kept_node_indices(cmu_motion, selection)
    assert torch.equal(folded.local_rotations, local_rotation_matrices(cmu_motion, kept))
    assert np.allclose(folded.skeleton.offsets[1:], np.stack([cmu_motion.nodes[i].offset for i in kept[1:]]) * 0.01)


def test_all_joints_default_drops_a_static_root(bandai_motion):
    selection = all_joints_selection(bandai_motion, scale=0.01)
    assert selection.joints[0] == "Hips" and len(selection.joints) == 21
    folded = fold_motion(bandai_motion, selection)
    assert folded.offset_deviation_m < 1e-6


def test_a_kept_joint_with_moving_position_channels_is_refused(bandai_motion):
    # Keeping Bandai's static joint_Root makes Hips a child whose offset moves.
    selection = JointSelection(joints=["joint_Root", "Hips", "Spine"], scale=0.01, source="sel.json")
    with pytest.raises(ProtoresError, match=r"joint 'Hips' cannot be kept exactly: its offset from 'joint_Root' \(position channels\) varies"):
        fold_motion(bandai_motion, selection)


# ---------------------------------------------------------------------- folding, as a property
def _random_rig_bvh(data) -> Tuple[str, List[str]]:
    """A random BVH (text) and a valid kept-joint list for it, drawn by hypothesis.

    Kept joints and the joints with no kept descendant move freely; the dropped joints
    between kept ones are constant (what exact folding needs); the kept root may sit
    below moving dropped joints.
    """
    count = data.draw(st.integers(2, 8), label="joints")
    parents = [-1] + [data.draw(st.integers(0, i - 1), label=f"parent{i}") for i in range(1, count)]
    kept_root = data.draw(st.integers(0, count - 1), label="kept root")

    def below(node, top):
        while node >= 0:
            if node == top:
                return True
            node = parents[node]
        return False

    candidates = [j for j in range(count) if j != kept_root and below(j, kept_root)]
    kept = [kept_root] + [j for j in candidates if data.draw(st.booleans(), label=f"keep{j}")]
    has_kept_below = [any(below(k, j) for k in kept) for j in range(count)]
    moving = [j in kept or not has_kept_below[j] or below(kept_root, j) for j in range(count)]
    orders = [data.draw(st.sampled_from(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]), label=f"order{j}") for j in range(count)]
    floats = st.floats(-170, 170, allow_nan=False)
    offsets = [[data.draw(st.floats(-50, 50, allow_nan=False), label="offset") for _ in range(3)] for _ in range(count)]
    constant = [[data.draw(floats, label="angle") for _ in range(3)] for _ in range(count)]
    frames = 4
    rows = []
    for f in range(frames):
        row = [data.draw(st.floats(-100, 100, allow_nan=False), label="root") for _ in range(3)]
        for j in range(count):
            row += [data.draw(floats, label="angle") for _ in range(3)] if moving[j] else constant[j]
        rows.append(row)
    children = [[c for c in range(count) if parents[c] == j] for j in range(count)]
    lines = ["HIERARCHY"]

    def emit(j, depth):
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} j{j}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(repr(v) for v in offsets[j])}")
        position = "Xposition Yposition Zposition " if j == 0 else ""
        lines.append(f"{pad}  CHANNELS {6 if j == 0 else 3} {position}{' '.join(a + 'rotation' for a in orders[j])}")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET 1 2 3", pad + "  }"])
        lines.append(pad + "}")

    emit(0, 0)
    # the file lists channels depth-first: reorder the per-joint columns to match
    order = []

    def walk(j):
        order.append(j)
        for c in children[j]:
            walk(c)

    walk(0)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.1"]
    for row in rows:
        values = row[:3] + [v for j in order for v in row[3 + 3 * j:6 + 3 * j]]
        lines.append(" ".join(repr(v) for v in values))
    kept_in_file_order = [j for j in order if j in kept]
    return "\n".join(lines) + "\n", [f"j{j}" for j in kept_in_file_order]


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_folding_any_selection_keeps_kept_joints_world_transforms(data):
    text, kept = _random_rig_bvh(data)
    motion = parse_bvh(text, "random.bvh")
    folded = fold_motion(motion, JointSelection(joints=kept, scale=0.01))
    world_r, world_p = full_hierarchy_fk(motion, 0.01)
    nodes = [motion.joint_index(name) for name in kept]
    skeleton = folded.skeleton
    rotations, positions = forward_kinematics(folded.local_rotations, folded.root_positions, skeleton.offsets, skeleton.parents)
    assert torch.allclose(positions, world_p[:, nodes], atol=1e-9)
    assert torch.allclose(rotations, world_r[:, nodes], atol=1e-9)
