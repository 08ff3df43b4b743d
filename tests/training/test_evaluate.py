"""`protores eval` end to end: real checkpoints, real eval sets, its three outputs."""
import json

import pytest
import torch

from protores.checkpoint import save_checkpoint
from protores.cli import main as protores_main
from protores.networks import ARCHITECTURES, ProtoRes, resolve_config
from protores.skeleton import Skeleton

import protores.networks  # noqa: F401  (registers the baselines)
from protores_training.eval_set_maker import make_eval_set


@pytest.fixture(scope="module")
def setup(cmu_small_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    bench = root / "bench"
    make_eval_set(cmu_small_data, bench, max_poses=12)
    skeleton = Skeleton.load(cmu_small_data / "skeleton.json")
    torch.manual_seed(0)
    protores = ProtoRes(resolve_config(None, "tiny"), skeleton)
    save_checkpoint(root / "protores", protores, {"architecture": "protores", "config": protores.config,
                                                  "steps": 0, "batch_size": 0})
    cls = ARCHITECTURES["transformer"]
    transformer = cls(cls.resolve_config(None, "tiny"), skeleton)
    save_checkpoint(root / "transformer", transformer, {"architecture": "transformer", "config": transformer.config,
                                                        "steps": 0, "batch_size": 0})
    return root, bench


def test_eval_writes_table_json_and_png(setup, cmu_small_data, capsys):
    root, bench = setup
    out = root / "out"
    rc = protores_main(["eval", "--checkpoint", str(root / "protores.pt"), str(root / "transformer.pt"),
                        "--eval-sets", str(bench), "--dataset-name", "CMU", "--classic-ik", "--data", str(cmu_small_data),
                        "--refine-iterations", "3", "--timing-solves", "2", "--out", str(out), "--no-progress"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "### Random 6–12 effectors (pooled)" in printed and "| ProtoRes |" in printed
    assert "| Classic IK (CCD) |" in printed and "ProtoRes + refine 3" in printed
    assert (out / "results.md").read_text() in printed
    results = json.loads((out / "results.json").read_text())
    methods = results["datasets"]["CMU"]["methods"]
    assert set(methods) == {"ProtoRes", "ProtoRes + refine 3", "Transformer", "Classic IK (CCD)"}
    assert set(methods["ProtoRes"]["groups"]) == {"random", "five-point", "six-point", "look-at"}
    assert set(methods["Classic IK (CCD)"]["groups"]) == {"five-point", "six-point"}
    random = methods["ProtoRes"]["groups"]["random"]
    assert random["num_poses"] == 7 * 12  # the seven random files pooled
    for label, m in methods.items():
        assert m["ms_per_solve_batch1"] > 0, label
        for group in m["groups"].values():
            assert 0 <= group["fk_mse"] < 10 and 0 <= group["local_geodesic"] <= 3.1416
    # Classic IK reaches its reachable targets; refinement moves effectors closer.
    assert methods["Classic IK (CCD)"]["groups"]["five-point"]["position_effector_mm_p95"] < 1.0
    assert (methods["ProtoRes + refine 3"]["groups"]["five-point"]["position_effector_mm_mean"]
            < methods["ProtoRes"]["groups"]["five-point"]["position_effector_mm_mean"])
    assert methods["ProtoRes"]["parameters"] == sum(p.numel() for p in ProtoRes(resolve_config(None, "tiny"), Skeleton.load(cmu_small_data / "skeleton.json")).parameters())
    assert (out / "results.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_eval_user_errors(setup, tmp_path, capsys, bandai_small_data):
    root, bench = setup
    assert protores_main(["eval", "--eval-sets", str(bench)]) == 2
    assert "nothing to score" in capsys.readouterr().err
    assert protores_main(["eval", "--eval-sets", str(tmp_path / "missing"), "--classic-ik", "--data", "x"]) == 2
    assert "no such eval-set folder" in capsys.readouterr().err
    assert protores_main(["eval", "--checkpoint", str(tmp_path / "none.pt"), "--eval-sets", str(bench)]) == 2
    assert "not found" in capsys.readouterr().err
    # A checkpoint of another skeleton has nothing to be scored on.
    skeleton = Skeleton.load(bandai_small_data / "skeleton.json")
    other = ProtoRes(resolve_config(None, "tiny"), skeleton)
    save_checkpoint(tmp_path / "bandai", other, {"architecture": "protores", "config": other.config})
    assert protores_main(["eval", "--checkpoint", str(tmp_path / "bandai.pt"), "--eval-sets", str(bench)]) == 2
    assert "no eval-set folder has the skeleton" in capsys.readouterr().err
    # Classic IK needs the dataset the eval set was made from.
    assert protores_main(["eval", "--eval-sets", str(bench), "--classic-ik", "--data", str(bandai_small_data)]) == 2
    assert "manifest sha256 matches none" in capsys.readouterr().err
