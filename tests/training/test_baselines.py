"""The learned baselines: the ModelOutput contract, invariances, checkpoints, training."""
import json

import pytest
import torch

from protores.checkpoint import load_checkpoint, save_checkpoint
from protores.cli import main as protores_main
from protores.effectors import POSITION, ROTATION, EffectorBatch
from protores.kinematics import forward_kinematics
from protores.networks import ARCHITECTURES, ModelOutput
from protores.skeleton import Skeleton

import protores.networks as baselines
from protores_training.eval_set_maker import make_eval_set
from protores_training.eval_sets import load_eval_set

ARCHS = ["transformer", "masked_fcr"]


@pytest.fixture(scope="module")
def skeleton(cmu_small_data):
    return Skeleton.load(cmu_small_data / "skeleton.json")


@pytest.fixture(scope="module")
def requests(cmu_small_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("baseline-bench")
    make_eval_set(cmu_small_data, out, max_poses=8)
    _, _, files = load_eval_set(out)
    return {f.name: f.effectors for f in files}


def _model(arch, skeleton, seed=0):
    torch.manual_seed(seed)
    cls = ARCHITECTURES[arch]
    return cls(cls.resolve_config(None, "tiny"), skeleton).eval()


def test_registered():
    assert ARCHITECTURES["transformer"] is baselines.EffectorTransformer
    assert ARCHITECTURES["masked_fcr"] is baselines.MaskedFCR


def test_paper_transformer_configuration(skeleton):
    model = baselines.EffectorTransformer(baselines.EffectorTransformer.resolve_config(None, "paper"), skeleton)
    t = model.transformer
    assert model.config["d_model"] == 128 and t.encoder.layers[0].self_attn.num_heads == 8
    assert len(t.encoder.layers) == 2 and len(t.decoder.layers) == 2
    assert t.encoder.layers[0].linear1.out_features == 1024
    assert model.joint_queries.num_embeddings == skeleton.num_joints


@pytest.mark.parametrize("arch", ARCHS)
def test_output_contract(arch, skeleton, requests):
    model = _model(arch, skeleton)
    batch = requests["random-09"]
    with torch.no_grad():
        out = model(batch)
    b, j = batch.batch_size, skeleton.num_joints
    assert isinstance(out, ModelOutput)
    assert out.gpd_positions.shape == (b, j, 3) and out.local_rotations.shape == (b, j, 3, 3)
    assert out.root_positions.shape == (b, 3) and out.global_rotations.shape == (b, j, 3, 3)
    assert torch.allclose(out.root_positions, out.gpd_positions[:, 0])
    rot, pos = forward_kinematics(out.local_rotations, out.root_positions, skeleton.offsets, skeleton.parents)
    assert torch.allclose(pos, out.global_positions, atol=1e-5) and torch.allclose(rot, out.global_rotations, atol=1e-5)
    eye = torch.eye(3).expand(b, j, 3, 3)
    assert torch.allclose(out.local_rotations @ out.local_rotations.transpose(-1, -2), eye, atol=1e-5)


@pytest.mark.parametrize("arch", ARCHS)
def test_translation_padding_and_order_invariance(arch, skeleton, requests):
    model = _model(arch, skeleton)
    batch = requests["random-08"]
    with torch.no_grad():
        base = model(batch)
        shift = torch.tensor([0.7, -0.2, 1.5])
        is_pos = (batch.types == POSITION).unsqueeze(-1).float()
        moved = EffectorBatch(batch.joint_ids, batch.types, batch.data + torch.cat((shift.expand_as(batch.data[..., :3]) * is_pos, torch.zeros_like(batch.data[..., 3:])), -1),
                              batch.tolerances, batch.weights)
        out = model(moved)
        assert torch.allclose(out.root_positions, base.root_positions + shift, atol=1e-4)
        assert torch.allclose(out.local_rotations, base.local_rotations, atol=1e-4)
        padded = EffectorBatch.concatenate([batch, EffectorBatch(
            torch.zeros(1, 12, dtype=torch.long), torch.full((1, 12), ROTATION), torch.randn(1, 12, 6),
            torch.zeros(1, 12), torch.zeros(1, 12))])
        padded_out = model(padded)
        assert torch.allclose(padded_out.global_positions[:-1], base.global_positions, atol=1e-4)
        perm = torch.randperm(batch.num_effectors, generator=torch.Generator().manual_seed(1))
        shuffled = EffectorBatch(*(getattr(batch, n)[:, perm] for n in ("joint_ids", "types", "data", "tolerances", "weights")))
        assert torch.allclose(model(shuffled).global_positions, base.global_positions, atol=1e-4)
        # and the effectors matter: a different request gives a different pose
        assert not torch.allclose(model(requests["five-point"]).global_positions, base.global_positions, atol=1e-3)


@pytest.mark.parametrize("arch", ARCHS)
def test_checkpoint_round_trip(arch, skeleton, requests, tmp_path):
    model = _model(arch, skeleton, seed=5)
    save_checkpoint(tmp_path / "m", model, {"architecture": arch, "config": model.config})
    loaded, meta = load_checkpoint(tmp_path / "m.pt")
    assert type(loaded) is type(model) and meta["architecture"] == arch
    with torch.no_grad():
        assert torch.equal(loaded(requests["six-point"]).global_positions, model(requests["six-point"]).global_positions)


@pytest.mark.parametrize("arch", ARCHS)
def test_trains_with_the_shared_trainer(arch, cmu_small_data, tmp_path):
    out = tmp_path / arch
    rc = protores_main(["train", "--data", str(cmu_small_data), "--arch", arch, "--preset", "tiny", "--out", str(out),
                        "--steps", "40", "--batch-size", "32", "--threads", "1", "--lr", "1e-3", "--val-every", "40",
                        "--val-size", "64", "--log-every", "5", "--no-progress"])
    assert rc == 0
    records = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    losses = [r["total"] for r in records if "total" in r]
    assert len(losses) >= 6 and sum(losses[-3:]) < sum(losses[:3])  # it learns
    meta = json.loads((out / "checkpoint.json").read_text())
    assert meta["architecture"] == arch and meta["steps"] == 40 and meta["batch_size"] == 32
