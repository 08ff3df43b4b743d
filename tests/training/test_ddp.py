"""Two CPU processes under torchrun (gloo DDP) end a short run with identical weights."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import torch

from protores.networks import ProtoRes, resolve_config
from protores_training.train import step_seed

TORCH_1 = int(torch.__version__.split(".")[0]) < 2


def test_two_process_ddp_run_keeps_ranks_identical(tmp_path, cmu_small_data):
    out = tmp_path / "ddp"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    launcher = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    if TORCH_1:
        # torch 1.13's launcher on Python >= 3.11 (Debian 12) fails on its default
        # '--redirects 0 --tee 0' ('NoneType' object has no attribute 'get': Python 3.11
        # no longer lists IntFlag's zero member); any non-zero value avoids that code path.
        launcher += ["--redirects", "1", "--tee", "1"]
    command = launcher + [
        "-m", "protores.cli", "train", "--data", str(cmu_small_data), "--out", str(out),
        "--preset", "tiny", "--steps", "4", "--batch-size", "16", "--val-every", "4", "--val-size", "32",
        "--threads", "1", "--no-progress"]
    proc = subprocess.run(command, env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    final = [r for r in log if "rank_weight_sha256" in r]
    assert len(final) == 1
    digests = final[0]["rank_weight_sha256"]
    assert len(digests) == 2 and digests[0] == digests[1] and final[0]["ranks_identical"] is True
    meta = json.loads((out / "last.json").read_text())
    assert meta["world_size"] == 2 and meta["steps"] == 4
    # the weights really moved away from the shared initialisation
    trained = torch.load(out / "last.pt", weights_only=True)
    torch.manual_seed(step_seed(0, -1, -1))
    from protores.checkpoint import load_checkpoint

    model, _ = load_checkpoint(out / "last")
    torch.manual_seed(step_seed(0, -1, -1))
    initial = ProtoRes(resolve_config(preset="tiny"), model.skeleton).state_dict()
    assert max(float((trained[k] - initial[k]).abs().max()) for k in initial) > 1e-5
