"""Checkpoint files: round trip, metadata, and clear errors for bad files."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from protores.checkpoint import (CHECKPOINT_FORMAT, load_tensors, DEFAULT_CHECKPOINT, checkpoint_paths, load_checkpoint, read_metadata,
                                 save_checkpoint)
from protores.effectors import POSITION, Effector, EffectorBatch
from protores.errors import ProtoresError
from protores.networks import ProtoRes, resolve_config
from protores.skeleton import Skeleton

TINY = {"width": 32, "layers": 1, "encoder_blocks": 2, "gpd_blocks": 1, "ikd_blocks": 1}


@pytest.fixture(scope="module")
def skeleton():
    """The CMU skeleton (19 joints), from the shipped model's committed metadata: no motion
    capture and no training package needed."""
    return Skeleton.from_dict(read_metadata(DEFAULT_CHECKPOINT)["skeleton"])


@pytest.fixture()
def saved(tmp_path, skeleton):
    torch.manual_seed(0)
    model = ProtoRes(resolve_config(TINY), skeleton).eval()
    save_checkpoint(tmp_path / "ck", model, {"architecture": "protores", "config": model.config,
                                             "steps": 12, "metrics": {"val": {"fk_mse": 0.5}}})
    return tmp_path / "ck", model


def request():
    return EffectorBatch.from_effectors([[Effector(7, POSITION, position=[0.3, 1.2, 0.1]),
                                          Effector(13, POSITION, position=[0.1, 0.1, 0.0]),
                                          Effector(2, POSITION, position=[0.0, 1.3, 0.0])]])


def test_round_trip_gives_identical_outputs(saved, skeleton):
    path, model = saved
    loaded, meta = load_checkpoint(Path(str(path) + ".pt"))
    assert not loaded.training
    assert meta["format"] == CHECKPOINT_FORMAT and meta["architecture"] == "protores"
    assert meta["steps"] == 12 and meta["skeleton"]["names"] == skeleton.names
    assert loaded.skeleton == skeleton
    torch.testing.assert_close(loaded(request()).global_positions, model(request()).global_positions, rtol=0, atol=0)


def test_weights_file_is_a_plain_tensor_state_dict(saved):
    path, model = saved
    weights, meta_path = checkpoint_paths(path)
    state = torch.load(weights, weights_only=True)
    assert set(state) == set(model.state_dict()) and all(torch.is_tensor(v) for v in state.values())
    meta = json.loads(meta_path.read_text())
    assert len(meta["weights_sha256"]) == 64 and meta["project_version"]


def test_missing_files(saved):
    path, _ = saved
    weights, meta = checkpoint_paths(path)
    with pytest.raises(ProtoresError, match="not found"):
        load_checkpoint(path.with_name("nope"))
    weights.unlink()
    with pytest.raises(ProtoresError, match=r"ck\.pt: checkpoint weights file not found"):
        load_checkpoint(path)


def test_truncated_weights(saved):
    path, _ = saved
    weights, meta_path = checkpoint_paths(path)
    weights.write_bytes(weights.read_bytes()[:1000])
    with pytest.raises(ProtoresError, match="sha256 differs"):
        load_checkpoint(path)
    # without the recorded hash the damage is still reported, as unreadable weights
    meta = json.loads(meta_path.read_text())
    del meta["weights_sha256"]
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ProtoresError, match="cannot read checkpoint weights: not a complete file") as refused:
        load_checkpoint(path)
    assert "torch.save(model.state_dict()" in str(refused.value)
    assert "PytorchStreamReader" not in str(refused.value)  # torch's words are not passed on


def test_mismatched_weights(saved, tmp_path, skeleton):
    path, _ = saved
    other = ProtoRes(resolve_config(dict(TINY, width=48)), skeleton)
    save_checkpoint(tmp_path / "other", other, {"architecture": "protores", "config": other.config})
    weights, meta_path = checkpoint_paths(path)
    shutil.copy(tmp_path / "other.pt", weights)
    meta = json.loads(meta_path.read_text())
    del meta["weights_sha256"]
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ProtoresError, match="do not fit the model") as refused:
        load_checkpoint(path)
    # what differs, named by this module: the first layer's shape (width 48, not TINY's)
    assert "other shapes: " in str(refused.value) and "where the model has" in str(refused.value)
    assert "Error(s) in loading state_dict" not in str(refused.value)


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.pop("architecture"), "missing field"),
    (lambda m: m.update(architecture="nonsense"), "unknown architecture 'nonsense'"),
    (lambda m: m.update(format="other/9"), "unsupported checkpoint format"),
    (lambda m: m["config"].update(widht=3), "field 'config'"),
    (lambda m: m["skeleton"].update(parents=[0]), "field 'skeleton'"),
])
def test_bad_metadata(saved, edit, message):
    path, _ = saved
    _, meta_path = checkpoint_paths(path)
    meta = json.loads(meta_path.read_text())
    edit(meta)
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ProtoresError, match=message):
        load_checkpoint(path)


def test_not_json(saved):
    path, _ = saved
    checkpoint_paths(path)[1].write_text("{ not json")
    with pytest.raises(ProtoresError, match="not valid JSON"):
        read_metadata(path)


def test_pickled_code_is_refused(saved, tmp_path):
    """A .pt holding a pickled object (not tensors) must not be executed or accepted."""
    path, _ = saved
    weights, meta_path = checkpoint_paths(path)
    torch.save({"evil": Effector(0, 0, position=[0, 0, 0])}, weights)
    meta = json.loads(meta_path.read_text())
    del meta["weights_sha256"]
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ProtoresError) as refused:
        load_checkpoint(path)
    message = str(refused.value)
    assert message.startswith(f"{weights}: refused: not a plain weights file (it holds pickled Python objects")
    # how to make a plain one, and none of torch's advice to load it with weights_only=False
    assert "torch.save(model.state_dict(), 'FILE.pt')" in message and "save_checkpoint" in message
    assert "weights_only" not in message and "will likely succeed" not in message


def test_a_state_file_of_pickled_objects_is_refused_in_our_words(tmp_path):
    # The resume state of a training run is read the same way, with its own way out.
    state = tmp_path / "resume.pt"
    torch.save({"step": 3, "sampler": Effector(0, 0, position=[0, 0, 0])}, state)
    with pytest.raises(ProtoresError) as refused:
        load_tensors(state, "run again without --resume", what="resume state")
    message = str(refused.value)
    assert message == (f"{state}: refused: not a plain weights file (it holds pickled Python objects, and "
                       "loading those can run code); run again without --resume")
