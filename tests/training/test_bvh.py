"""BVH reader and writer on real files (joint selection and folding: ``test_joints.py``)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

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
from protores_training.joints import JointSelection, fold_motion, load_selection

from conftest import CMU_CLIP, CONFIGS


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
