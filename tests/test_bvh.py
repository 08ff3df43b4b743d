"""BVH reader and writer, and joint selection with exact folding, on real files."""
from __future__ import annotations

import json
import math
from typing import List, Tuple

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from protores.errors import ProtoresError
from protores.kinematics import forward_kinematics
from protores.rotations import axis_rotation, euler_to_matrix
from protores_training.bvh import (
    BvhError,
    format_bvh,
    local_rotation_matrices,
    local_translations,
    motion_from_pose,
    parse_bvh,
    read_bvh,
    write_bvh,
)
from protores_training.joints import JointSelection, all_joints_selection, fold_motion, load_selection

from conftest import CONFIGS

CMU_CLIP = "cmu-daz/09/09_03.bvh"
BANDAI_CLIP = "bandai-1/data/dataset-1_dash_giant_001.bvh"


@pytest.fixture(scope="module")
def cmu_motion(mocap_dir):
    return read_bvh(mocap_dir / CMU_CLIP)


@pytest.fixture(scope="module")
def bandai_motion(mocap_dir):
    return read_bvh(mocap_dir / BANDAI_CLIP)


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


# ---------------------------------------------------------------------- reading
def test_reads_cmu_hierarchy_and_motion(cmu_motion, mocap_dir):
    nodes = cmu_motion.nodes
    assert len(nodes) == 57  # the mocap README: 57 nodes counting End Sites
    assert nodes[0].name == "hip" and nodes[0].parent == -1
    assert nodes[0].channels == ["Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"]
    assert all(n.channels == ["Zrotation", "Xrotation", "Yrotation"] for n in nodes[1:] if not n.is_end_site)
    header_frames = int(
        next(l for l in (mocap_dir / CMU_CLIP).read_text().splitlines() if l.startswith("Frames:")).split()[1]
    )
    assert cmu_motion.values.shape == (header_frames, 6 + 3 * sum(1 for n in nodes[1:] if not n.is_end_site))
    assert cmu_motion.fps == pytest.approx(120.0, rel=1e-5)
    chest = nodes[cmu_motion.joint_index("chest")]
    assert np.allclose(chest.offset, [0, 11.7043, -0.48768])
    # the last value of the file is the last value of the array
    last_token = (mocap_dir / CMU_CLIP).read_text().split()[-1]
    assert cmu_motion.values[-1, -1] == float(last_token)


@pytest.mark.parametrize("clip", ["01/01_01.bvh", "09/09_03.bvh", "14/14_04.bvh"])
def test_cmu_frame_zero_is_a_root_reset_artifact(mocap_dir, clip):
    # Why configs/cmu.json skips frame 0: only there is the root rotation exactly zero.
    motion = read_bvh(mocap_dir / "cmu-daz" / clip)
    zero_root = np.all(motion.values[:, 3:6] == 0.0, axis=1)
    assert zero_root[0] and not zero_root[1:].any()


def test_cmu_root_jumps_out_of_frame_zero(mocap_dir):
    from protores.rotations import geodesic_angle

    motion = read_bvh(mocap_dir / "cmu-daz" / "01/01_01.bvh").with_frames(slice(0, 120))
    root = local_rotation_matrices(motion, [0])[:, 0]
    steps = geodesic_angle(root[:-1], root[1:])
    assert steps[0] > 3 * steps[1:].max()


def test_reads_bandai_six_channels_everywhere(bandai_motion):
    joints = [n for n in bandai_motion.nodes if not n.is_end_site]
    assert len(joints) == 22 and joints[0].name == "joint_Root" and joints[1].name == "Hips"
    assert all(len(n.channels) == 6 for n in joints)
    translations = local_translations(bandai_motion, 0.01)
    hips = bandai_motion.joint_index("Hips")
    # position channels replace the OFFSET: Hips' OFFSET z is -452 cm, its channels differ
    assert bandai_motion.nodes[hips].offset[2] == pytest.approx(-452.225)
    hips_columns = bandai_motion.channel_columns()[hips]
    assert np.allclose(translations[:, hips], bandai_motion.values[:, hips_columns][:, :3] * 0.01)
    assert not np.allclose(translations[:, hips, 2], -4.52225)
    spine = bandai_motion.joint_index("Spine")
    assert np.allclose(translations[:, spine], bandai_motion.nodes[spine].offset * 0.01, atol=1e-6)


def test_line_endings_and_whitespace_do_not_matter(mocap_dir):
    raw = (mocap_dir / CMU_CLIP).read_bytes()
    assert b"\r\n" in raw  # the shared files use CRLF (mixed with LF in the header)
    reference = parse_bvh(raw, "crlf")
    lf = raw.replace(b"\r\n", b"\n")
    cr = lf.replace(b"\n", b"\r")
    odd = lf.replace(b" ", b" \t  ").replace(b"\n", b"  \n\n")
    bom = b"\xef\xbb\xbf" + raw
    for variant in (lf, cr, odd, bom):
        motion = parse_bvh(variant, "variant")
        assert [n.name for n in motion.nodes] == [n.name for n in reference.nodes]
        assert np.array_equal(motion.values, reference.values)


SYNTHETIC = """HIERARCHY
ROOT root
{
  OFFSET 1 2 3
  CHANNELS 6 Yrotation Xposition Zrotation Yposition Xrotation Zposition
  JOINT mid
  {
    OFFSET 0 10 0
    CHANNELS 4 Xrotation Yposition Yrotation Zrotation
    JOINT tip
    {
      OFFSET 0 5 1
      CHANNELS 2 Zrotation Xrotation
      End Site
      {
        OFFSET 0 2 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.05
10 1 20 2 30 3 40 7 50 60 70 80
-5 -1 15 -2 25 -3 35 -7 45 55 65 75
"""


def test_any_channel_order_and_partial_position_channels():
    motion = parse_bvh(SYNTHETIC, "synthetic.bvh")
    assert motion.fps == pytest.approx(20.0)
    rotations = local_rotation_matrices(motion)
    translations = local_translations(motion)
    deg = lambda v: torch.tensor(math.radians(v), dtype=torch.float64)  # noqa: E731
    for f, row in enumerate(motion.values):
        # root: rotation channels Y, Z, X in that order; positions X, Y, Z
        expected_root = axis_rotation("Y", deg(row[0])) @ axis_rotation("Z", deg(row[2])) @ axis_rotation("X", deg(row[4]))
        assert torch.allclose(rotations[f, 0], expected_root, atol=1e-12)
        assert np.allclose(translations[f, 0], [row[1], row[3], row[5]])
        # mid: rotations X, Y, Z (a 3-axis order), position channel on Y only
        assert torch.allclose(rotations[f, 1], euler_to_matrix(torch.tensor(row[[6, 8, 9]]), "XYZ", degrees=True), atol=1e-12)
        assert np.allclose(translations[f, 1], [0, row[7], 0])
        # tip: two rotation channels
        assert torch.allclose(rotations[f, 2], axis_rotation("Z", deg(row[10])) @ axis_rotation("X", deg(row[11])), atol=1e-12)
        assert np.allclose(translations[f, 2], [0, 5, 1])
        assert torch.equal(rotations[f, 3], torch.eye(3, dtype=torch.float64))  # End Site


# ---------------------------------------------------------------------- bad input
def _cmu_text(mocap_dir) -> str:
    return (mocap_dir / CMU_CLIP).read_bytes().decode("latin-1")


def _line_of(text: str, needle: str, occurrence: int = 0) -> int:
    lines = [i + 1 for i, l in enumerate(text.split("\n")) if needle in l]
    return lines[occurrence]


def test_truncated_motion_names_file_and_line(tmp_path, mocap_dir):
    text = _cmu_text(mocap_dir)
    cut = text[: len(text) // 2]
    cut = cut[: cut.rfind("\n") + 1]  # whole lines only: fewer frames than the header says
    path = tmp_path / "short.bvh"
    path.write_text(cut)
    with pytest.raises(BvhError, match=r"short\.bvh:\d+: file ends after \d+ frames but its header says Frames: \d+"):
        read_bvh(path)
    mid_line = text[: len(text) // 2 + 7]  # ends inside a frame line
    path.write_text(mid_line)
    last_line = mid_line.count("\n") + 1
    with pytest.raises(BvhError, match=rf"short\.bvh:{last_line}: frame has \d+ values.*132 channels \(truncated file\?\)"):
        read_bvh(path)


def test_truncated_hierarchy(tmp_path, mocap_dir):
    text = _cmu_text(mocap_dir)
    path = tmp_path / "head.bvh"
    path.write_text(text[: text.index("JOINT rShin")])
    with pytest.raises(BvhError, match=r"head\.bvh:\d+: file ends .*truncated"):
        read_bvh(path)


def test_wrong_channel_count_in_hierarchy(tmp_path, mocap_dir):
    text = _cmu_text(mocap_dir)
    line = _line_of(text, "CHANNELS 3", 2)
    lines = text.split("\n")
    lines[line - 1] = lines[line - 1].replace("CHANNELS 3", "CHANNELS 4")
    path = tmp_path / "channels.bvh"
    path.write_text("\n".join(lines))
    with pytest.raises(BvhError, match=rf"channels\.bvh:{line}: CHANNELS of 'neck' says 4 channels but lists 3"):
        read_bvh(path)


def test_wrong_value_count_in_a_frame(tmp_path, mocap_dir):
    lines = _cmu_text(mocap_dir).split("\n")
    frame_line = _line_of("\n".join(lines), "Frame Time") + 5
    lines[frame_line - 1] = lines[frame_line - 1].rstrip("\r") + " 1.5\r"
    path = tmp_path / "values.bvh"
    path.write_text("\n".join(lines))
    with pytest.raises(BvhError, match=rf"values\.bvh:{frame_line}: frame has 133 values, the hierarchy declares 132"):
        read_bvh(path)


@pytest.mark.parametrize("bad", ["abc", "1.0.0", "nan", "inf"])
def test_non_numeric_value(tmp_path, mocap_dir, bad):
    lines = _cmu_text(mocap_dir).split("\n")
    frame_line = _line_of("\n".join(lines), "Frame Time") + 9
    tokens = lines[frame_line - 1].split(" ")
    tokens[17] = bad
    lines[frame_line - 1] = " ".join(tokens)
    path = tmp_path / "nonnumeric.bvh"
    path.write_text("\n".join(lines))
    with pytest.raises(BvhError, match=rf"nonnumeric\.bvh:{frame_line}: '{bad}' is not a finite number"):
        read_bvh(path)


def test_non_numeric_offset_and_unknown_channel():
    with pytest.raises(BvhError, match=r"x\.bvh:4: OFFSET of 'root': 'one' is not a number"):
        parse_bvh(SYNTHETIC.replace("OFFSET 1 2 3", "OFFSET one 2 3"), "x.bvh")
    with pytest.raises(BvhError, match=r"x\.bvh:9: .*unknown channel 'Wrotation'"):
        parse_bvh(SYNTHETIC.replace("CHANNELS 4 Xrotation Yposition", "CHANNELS 4 Wrotation Yposition"), "x.bvh")


def test_missing_file_and_empty_file(tmp_path):
    with pytest.raises(BvhError, match="nope.bvh: cannot read"):
        read_bvh(tmp_path / "nope.bvh")
    empty = tmp_path / "empty.bvh"
    empty.write_text("")
    with pytest.raises(BvhError, match="empty.bvh:1: empty file"):
        read_bvh(empty)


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


# ---------------------------------------------------------------------- writing
def test_write_then_read_reproduces_the_file_motion(tmp_path, bandai_motion):
    path = tmp_path / "copy.bvh"
    write_bvh(path, bandai_motion)
    again = read_bvh(path)
    assert [(n.name, n.parent, n.channels, n.is_end_site) for n in again.nodes] == [
        (n.name, n.parent, n.channels, n.is_end_site) for n in bandai_motion.nodes
    ]
    assert np.allclose(again.values, bandai_motion.values, rtol=1e-8, atol=1e-9)
    assert again.frame_time == pytest.approx(bandai_motion.frame_time)


@pytest.mark.parametrize("order", ["ZXY", "XYZ"])
def test_write_pose_then_read_reproduces_the_motion(tmp_path, cmu_motion, order):
    selection = load_selection(CONFIGS / "cmu.json")
    folded = fold_motion(cmu_motion.with_frames(slice(1, None, 8)), selection)
    skeleton = folded.skeleton
    motion = motion_from_pose(
        skeleton.names, skeleton.parents, skeleton.offsets, folded.local_rotations, folded.root_positions,
        frame_time=1 / 15, order=order,
    )
    path = tmp_path / "solved.bvh"
    write_bvh(path, motion)
    text = path.read_text()
    assert text.startswith("HIERARCHY\nROOT hip\n") and f"CHANNELS 3 {' '.join(a + 'rotation' for a in order)}" in text
    again = read_bvh(path)
    back = fold_motion(again, JointSelection(joints=skeleton.names, scale=0.01))
    assert back.skeleton.names == skeleton.names and back.skeleton.parents == skeleton.parents
    assert np.allclose(back.skeleton.offsets, skeleton.offsets, atol=1e-9)
    _, expected = forward_kinematics(folded.local_rotations, folded.root_positions, skeleton.offsets, skeleton.parents)
    _, got = forward_kinematics(back.local_rotations, back.root_positions, back.skeleton.offsets, back.skeleton.parents)
    assert torch.allclose(got, expected, atol=1e-6)
    assert torch.allclose(back.local_rotations, folded.local_rotations, atol=1e-7)


def test_writer_orders_channels_depth_first():
    # A breadth-first joint list: the file must still list each joint's channels in the
    # order its JOINT appears, so reading back gives the same rotations.
    names, parents = ["root", "a", "b", "a2", "b2"], [-1, 0, 0, 1, 2]
    offsets = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [1, 0, 0], [-1, 0, 0]], dtype=np.float64)
    angles = torch.tensor([[[0, 0, 0], [10, 0, 0], [0, 20, 0], [0, 0, 30], [40, 0, 0]]], dtype=torch.float64)
    rotations = euler_to_matrix(angles, "ZXY", degrees=True)
    motion = motion_from_pose(names, parents, offsets, rotations, torch.zeros(1, 3, dtype=torch.float64), 0.1, scale=1.0)
    again = parse_bvh(format_bvh(motion), "bfs.bvh")
    assert [n.name for n in again.nodes if not n.is_end_site] == ["root", "a", "a2", "b", "b2"]
    got = local_rotation_matrices(again, [again.joint_index(n) for n in names])
    assert torch.allclose(got, rotations, atol=1e-9)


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
