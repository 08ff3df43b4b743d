"""``protores solve`` (JSON and BVH out) and ``protores render`` against a real server."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from protores.cli import main
from protores.kinematics import forward_kinematics
from protores.rotations import quaternion_to_matrix
from protores.skeleton import Skeleton

from service_support import REPO

EXAMPLE = REPO / "examples" / "effectors.json"


@pytest.fixture(scope="module")
def server(serve):
    return serve()


def _solve(capsys, server, *args):
    code = main(["solve", "--server", server.address, *args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.service
def test_solve_writes_a_consistent_pose_json(server, capsys, tmp_path):
    out = tmp_path / "pose.json"
    code, stdout, err = _solve(capsys, server, "--effectors", str(EXAMPLE), "--out", str(out))
    assert code == 0, err
    assert "6 effectors" in stdout
    pose = json.loads(out.read_text())
    assert pose["format"] == "protores.pose/1"
    skeleton = Skeleton.from_dict(pose["skeleton"])
    local = quaternion_to_matrix(torch.tensor(pose["local_rotations"], dtype=torch.float64))
    _, positions = forward_kinematics(local, torch.tensor(pose["root_position"], dtype=torch.float64),
                                      skeleton.offsets, skeleton.parents)
    np.testing.assert_allclose(positions.numpy(), pose["global_positions"], atol=1e-4)
    assert pose["effectors"] == json.loads(EXAMPLE.read_text())["effectors"]


# Not a service test: reading the BVH back needs the training package's reader.
def test_solve_writes_a_bvh_that_reads_back_to_the_same_pose(server, capsys, tmp_path):
    bvh = pytest.importorskip("protores_training.bvh")
    code, _, err = _solve(capsys, server, "--effectors", str(EXAMPLE), "--out", str(tmp_path / "pose.json"))
    assert code == 0, err
    code, _, err = _solve(capsys, server, "--effectors", str(EXAMPLE), "--out", str(tmp_path / "pose.bvh"))
    assert code == 0, err
    pose = json.loads((tmp_path / "pose.json").read_text())
    motion = bvh.read_bvh(tmp_path / "pose.bvh")
    joints = [i for i, n in enumerate(motion.nodes) if not n.is_end_site]
    names = [motion.nodes[i].name for i in joints]
    assert sorted(names) == sorted(pose["skeleton"]["names"]) and motion.num_frames == 1
    translations = torch.from_numpy(bvh.local_translations(motion, scale=0.01)[0])
    rotations = bvh.local_rotation_matrices(motion)[0]
    _, positions = forward_kinematics(rotations, translations[0], translations.numpy(), motion.parents)
    by_name = {motion.nodes[i].name: positions[i].numpy() for i in joints}
    for name, expected in zip(pose["skeleton"]["names"], pose["global_positions"]):
        np.testing.assert_allclose(by_name[name], expected, atol=1e-4)


@pytest.mark.service
@pytest.mark.parametrize("content, message", [
    ('{"effectors": [}', "line 1 column 16: not valid JSON"),
    ('{"effectors": [{"joint": "lHand", "type": "position", "position": [1, 2]}]}',
     "effectors[0].position: expected 3 numbers"),
    ('{"effectors": [{"joint": "lHand", "type": "teleport"}]}', "effectors[0].type"),
    ('{"effectors": [{"joint": "tail", "type": "position", "position": [1, 2, 3]}]}',
     "effectors[0].joint_name: unknown joint 'tail'"),
    ('{"effectors": [{"joint": "head", "type": "rotation", "rotation": [0, 0, 0, 0]}]}',
     "effectors[0].rotation: zero quaternion"),
    ('{"effectors": []}', "effectors: empty"),
])
def test_bad_effector_files_are_clear_errors(server, capsys, tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    code, _, err = _solve(capsys, server, "--effectors", str(path), "--out", str(tmp_path / "pose.json"))
    assert code == 2
    assert str(path) in err and message in err and "Traceback" not in err
    assert not (tmp_path / "pose.json").exists()


@pytest.mark.service
def test_unreachable_server_is_a_clear_error(capsys, tmp_path):
    code = main(["solve", "--server", "127.0.0.1:1", "--effectors", str(EXAMPLE), "--out",
                 str(tmp_path / "p.json"), "--timeout", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach a pose server at 127.0.0.1:1" in err


@pytest.mark.service
def test_unreachable_server_fails_within_the_short_default_deadline(capsys, tmp_path):
    code = main(["solve", "--server", "127.0.0.1:1", "--effectors", str(EXAMPLE), "--out", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.splitlines() == [f"protores solve: error: {EXAMPLE}: cannot reach a pose server at 127.0.0.1:1 "
                                "within 5 s"]


def test_solve_help_shows_the_defaults_and_the_old_refine_flag_still_parses():
    import argparse

    from protores import solve_cli

    parser = argparse.ArgumentParser()
    solve_cli.configure_parser(parser)
    text = " ".join(parser.format_help().split())
    assert "(default 127.0.0.1:50051)" in text and "(default 5)" in text
    assert "--refine-iterations N" in text and "--refine " not in text
    base = ["--effectors", "e.json", "--out", "p.json"]
    assert parser.parse_args(base).refine_iterations == 0
    assert parser.parse_args(base + ["--refine-iterations", "3"]).refine_iterations == 3


def test_render_draws_a_png(server, capsys, tmp_path):
    pytest.importorskip("matplotlib")
    code, _, err = _solve(capsys, server, "--effectors", str(EXAMPLE), "--out", str(tmp_path / "pose.json"))
    assert code == 0, err
    png = tmp_path / "pose.png"
    assert main(["render", str(tmp_path / "pose.json"), "-o", str(png)]) == 0
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    import matplotlib.image

    image = matplotlib.image.imread(str(png))
    red = (image[..., 0] > 0.8) & (image[..., 1] < 0.3) & (image[..., 2] < 0.3)
    assert red.sum() > 50, "position effector targets are drawn in red"
    dark = image[..., :3].mean(axis=-1) < 0.5
    assert dark.sum() > 500, "bones are drawn"


def test_render_rejects_a_file_that_is_not_a_pose(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    path = tmp_path / "x.json"
    path.write_text('{"format": "something else"}')
    assert main(["render", str(path), "-o", str(tmp_path / "x.png")]) == 2
    assert "not a protores pose" in capsys.readouterr().err


@pytest.mark.service
def test_solve_grounds_a_lone_hand_names_an_unreachable_target_and_free_feet_turns_grounding_off(server, capsys,
                                                                                                    tmp_path):
    def lowest_foot(path):
        pose = json.loads(path.read_text())
        names = pose["skeleton"]["names"]
        return min(pose["global_positions"][names.index(n)][1] for n in ("rFoot", "rToe", "lFoot", "lToe"))

    hand = tmp_path / "hand.json"
    hand.write_text(json.dumps({"effectors": [{"joint": "rHand", "type": "position", "position": [-0.3, 1.2, 0.3]}]}))
    grounded, free = tmp_path / "grounded.json", tmp_path / "free.json"
    code, _, err = _solve(capsys, server, "--effectors", str(hand), "--out", str(grounded), "--refine-iterations", "30")
    assert code == 0, err
    assert 0.0 < lowest_foot(grounded) < 0.05
    code, _, err = _solve(capsys, server, "--effectors", str(hand), "--out", str(free), "--free-feet")
    assert code == 0, err
    assert abs(lowest_foot(free) - lowest_foot(grounded)) > 0.01  # the network alone puts the feet elsewhere
    far = tmp_path / "far.json"
    far.write_text(json.dumps({"effectors": [
        {"joint": "lFoot", "type": "position", "position": [0.10, 0.09, -0.05]},
        {"joint": "rFoot", "type": "position", "position": [-0.10, 0.09, -0.05]},
        {"joint": "rHand", "type": "position", "position": [-0.3, 1.2, 4.0]}]}))
    code, stdout, err = _solve(capsys, server, "--effectors", str(far), "--out", str(tmp_path / "far-pose.json"),
                               "--refine-iterations", "30")
    assert code == 0, err
    assert "effector 2 (rHand) is out of reach" in stdout
