"""protores.skeleton: validation, mirror-pair detection, JSON round trip."""
from __future__ import annotations

import json

import numpy as np
import pytest

from protores.skeleton import Skeleton, SkeletonError, detect_mirror_pairs, joint_side


def small_skeleton() -> Skeleton:
    names = ["Hips", "Spine", "LeftArm", "RightArm", "LeftLeg", "RightLeg"]
    parents = [-1, 0, 1, 1, 0, 0]
    offsets = [[0, 1, 0], [0, 0.2, 0], [0.3, 0.1, 0], [-0.3, 0.1, 0], [0.1, -0.5, 0], [-0.1, -0.5, 0]]
    return Skeleton(names, parents, offsets, detect_mirror_pairs(names))


@pytest.mark.parametrize(
    "names, expected",
    [
        (["Hips", "LeftHand", "RightHand"], [(1, 2)]),
        (["hip", "lShldr", "rShldr", "lToe", "rToe"], [(1, 2), (3, 4)]),
        (["Hips", "Hand_L", "Hand_R", "Foot_L", "Foot_R"], [(1, 2), (3, 4)]),
        (["root", "hand.l", "hand.r"], [(1, 2)]),
        (["root", "l_hand", "r_hand"], [(1, 2)]),
        (["root", "left_knee", "right_knee"], [(1, 2)]),
        (["root", "Hand_L_end", "Hand_R_end"], [(1, 2)]),
        # order in the list does not matter: the left twin is always first in a pair
        (["root", "RightFoot", "LeftFoot"], [(2, 1)]),
    ],
)
def test_detect_mirror_pairs_naming_styles(names, expected):
    assert sorted(detect_mirror_pairs(names)) == sorted(expected)


def test_detect_mirror_pairs_needs_an_existing_twin():
    # 'Leftovers' and 'lower' have no twin; 'lip' is not an l-prefix (no capital after it)
    assert detect_mirror_pairs(["Leftovers", "lower", "lip", "rip", "Head"]) == []


def test_detect_mirror_pairs_on_the_shared_rigs(cmu_skeleton, bandai_skeleton):
    cmu_pairs = {(cmu_skeleton.names[a], cmu_skeleton.names[b]) for a, b in cmu_skeleton.mirror_pairs}
    assert cmu_pairs == {
        ("lShldr", "rShldr"), ("lForeArm", "rForeArm"), ("lHand", "rHand"), ("lThigh", "rThigh"),
        ("lShin", "rShin"), ("lFoot", "rFoot"), ("lToe", "rToe"),
    }
    bandai = bandai_skeleton
    assert len(bandai.mirror_pairs) == 8
    assert all(bandai.names[a].endswith("_L") and bandai.names[b].endswith("_R") for a, b in bandai.mirror_pairs)


@pytest.mark.parametrize("name, side", [
    ("lHand", "left"), ("rShldr", "right"), ("root", None), ("rib", None),
    ("Hand_L", "left"), ("Foot_R", "right"), ("hand.l", "left"), ("Hand_R_end", "right"),
    ("LeftUpLeg", "left"), ("RightHand", "right"), ("L_Hand", "left"), ("Head", None),
])
def test_joint_side_reads_the_names_mirror_pairing_reads(name, side):
    assert joint_side(name) == side


def test_mirror_index_is_an_involution():
    skeleton = small_skeleton()
    perm = skeleton.mirror_index
    assert perm.tolist() == [0, 1, 3, 2, 5, 4]
    assert np.array_equal(perm[perm], np.arange(skeleton.num_joints))


def test_json_round_trip(tmp_path):
    skeleton = small_skeleton()
    path = tmp_path / "skeleton.json"
    skeleton.save(path)
    data = json.loads(path.read_text())
    assert data["units"] == "metres" and data["names"][2] == "LeftArm"
    loaded = Skeleton.load(path)
    assert loaded == skeleton
    assert loaded.offsets.dtype == np.float64
    assert np.array_equal(loaded.offsets, skeleton.offsets)


def test_json_round_trip_is_exact_for_real_offsets(tmp_path, cmu_skeleton):
    path = tmp_path / "cmu.json"
    cmu_skeleton.save(path)
    assert np.array_equal(Skeleton.load(path).offsets, cmu_skeleton.offsets)


def test_load_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SkeletonError, match="bad.json"):
        Skeleton.load(bad)
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"names": ["a"], "parents": [-1]}))
    with pytest.raises(SkeletonError, match="partial.json.*offsets"):
        Skeleton.load(partial)


@pytest.mark.parametrize(
    "names, parents, offsets, pairs, message",
    [
        ([], [], np.zeros((0, 3)), [], "no joints"),
        (["a", "a"], [-1, 0], np.zeros((2, 3)), [], "duplicate"),
        (["a", "b"], [-1], np.zeros((2, 3)), [], "parents"),
        (["a", "b"], [0, -1], np.zeros((2, 3)), [], "root"),
        (["a", "b", "c"], [-1, 2, 0], np.zeros((3, 3)), [], "parents must come first"),
        (["a", "b"], [-1, 0], [[0, 0, 0], [np.nan, 0, 0]], [], "NaN"),
        (["a", "b", "c"], [-1, 0, 0], np.zeros((3, 3)), [(1, 1)], "mirror pair"),
        (["a", "b", "c"], [-1, 0, 0], np.zeros((3, 3)), [(1, 5)], "mirror pair"),
    ],
)
def test_validation_rejects_inconsistent_skeletons(names, parents, offsets, pairs, message):
    with pytest.raises(SkeletonError, match=message):
        Skeleton(names, parents, offsets, pairs)


def test_derived_properties():
    skeleton = small_skeleton()
    assert skeleton.index("RightArm") == 3
    with pytest.raises(KeyError, match="Tail"):
        skeleton.index("Tail")
    assert skeleton.children(1) == [2, 3]
    lengths = skeleton.bone_lengths()
    assert lengths[0] == 0.0
    assert lengths[2] == pytest.approx(np.hypot(0.3, 0.1))


def test_mirrored_skeleton_swaps_twins_and_negates_x():
    skeleton = small_skeleton()
    skeleton.offsets[2] = [0.31, 0.1, 0.02]  # make the rig slightly asymmetric
    mirrored = skeleton.mirrored()
    assert np.allclose(mirrored.offsets[3], [-0.31, 0.1, 0.02])
    assert np.allclose(mirrored.offsets[2], [0.3, 0.1, 0.0])
    assert mirrored.mirrored() == skeleton


def test_cmu_rig_limbs_are_left_right_symmetric(cmu_skeleton):
    gap = np.abs(cmu_skeleton.mirrored().offsets - cmu_skeleton.offsets).max(axis=1)
    head = cmu_skeleton.index("head")
    # the source rig's head sits 2.4 mm left of the neck's plane; everything else mirrors
    assert gap[head] == pytest.approx(2 * 0.0024384)
    assert np.delete(gap, head).max() < 1e-12


def test_skeleton_error_is_a_user_facing_error():
    from protores.errors import ProtoresError

    with pytest.raises(ProtoresError, match="duplicate joint names"):
        Skeleton(["hip", "leg", "leg"], [-1, 0, 0], np.zeros((3, 3)))
    assert issubclass(SkeletonError, ValueError)  # code that caught it as a ValueError still does
