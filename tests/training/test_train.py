"""`protores train`: real short runs on real CMU clips (files, metadata, seeds, resume, errors).

A test of the training package (through the ``protores train`` command it registers): it
imports the package at the top, so runtime-only runs (``tests/runtime_only.py``) leave it out.
"""
from __future__ import annotations

import json

import pytest
import torch

import protores_training.train  # noqa: F401  (the command under test; see the docstring)
from protores.checkpoint import file_sha256, load_checkpoint
from protores.cli import main

TINY = ["--preset", "tiny", "--batch-size", "16", "--threads", "1", "--no-progress", "--val-size", "32"]


@pytest.fixture(scope="module")
def train(cmu_small_data):
    """``train(out, *extra)``: ``protores train`` on the tests' CMU dataset, tiny and short."""
    def run(out, *extra):
        return main(["train", "--data", str(cmu_small_data), "--out", str(out), *TINY, *extra])
    return run


def weights(run_dir, name="checkpoint"):
    return torch.load(run_dir / f"{name}.pt", weights_only=True)


def records(run_dir):
    return [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]


def test_short_run_writes_checkpoints_and_log(tmp_path, train, cmu_small_data):
    out = tmp_path / "run"
    assert train(out, "--steps", "6", "--val-every", "3", "--log-every", "2") == 0
    for name in ("checkpoint.pt", "checkpoint.json", "last.pt", "last.json", "resume.pt", "log.jsonl", "run.json"):
        assert (out / name).is_file(), name
    log = records(out)
    train_records = [r for r in log if "total" in r]
    val_records = [r for r in log if "val" in r]
    assert [r["step"] for r in train_records] == [2, 4, 6] and [r["step"] for r in val_records] == [3, 6]
    assert all(r["samples_per_s"] > 0 and r["total"] > 0 for r in train_records)
    assert all(3 <= r["effectors"] <= 16 for r in train_records)
    assert {"fk_mse", "root_mse", "local_geodesic", "loss"} <= set(val_records[0]["val"])
    model, meta = load_checkpoint(out / "checkpoint")
    assert meta["architecture"] == "protores" and meta["steps"] in (3, 6) and meta["batch_size"] == 16
    assert meta["training_command"].startswith("protores train --data ") and "--steps 6" in meta["training_command"]
    assert meta["data_manifest_sha256"] == file_sha256(cmu_small_data / "manifest.json")
    assert meta["metrics"]["val"]["fk_mse"] == min(r["val"]["fk_mse"] for r in val_records)
    assert len(meta["mean_pose_root_relative"]) == model.skeleton.num_joints
    _, last = load_checkpoint(out / "last")
    assert last["steps"] == 6


def test_same_seed_same_weights_other_seed_differs(tmp_path, train):
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        assert train(tmp_path / name, "--steps", "3", "--val-every", "3", "--seed", seed) == 0
    a, b, c = (weights(tmp_path / n, "last") for n in "abc")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], c[k]) for k in a)


def test_resume_continues_exactly(tmp_path, train):
    assert train(tmp_path / "straight", "--steps", "4", "--val-every", "2") == 0
    assert train(tmp_path / "split", "--steps", "2", "--val-every", "2") == 0
    assert train(tmp_path / "split", "--steps", "4", "--val-every", "2", "--resume") == 0
    straight, split = weights(tmp_path / "straight", "last"), weights(tmp_path / "split", "last")
    assert all(torch.equal(straight[k], split[k]) for k in straight)
    steps = [r["step"] for r in records(tmp_path / "split") if "val" in r]
    assert steps == [2, 4]
    _, meta = load_checkpoint(tmp_path / "split" / "last")
    assert len(meta["training_commands"]) == 2 and meta["training_commands"][1].endswith("--resume")
    assert meta["training_command"] == meta["training_commands"][1]


def test_user_errors_exit_cleanly(tmp_path, capsys, train):
    out = tmp_path / "run"
    assert train(out, "--steps", "1") == 0
    assert train(out, "--steps", "2") == 2
    assert "already holds a run; pass --resume" in capsys.readouterr().err
    assert train(tmp_path / "fresh", "--steps", "2", "--resume") == 2
    assert "nothing to resume" in capsys.readouterr().err
    assert train(out, "--steps", "2", "--resume", "--config", '{"width": 99}') == 2
    assert "must match to resume" in capsys.readouterr().err
    assert main(["train", "--data", str(tmp_path / "missing"), "--out", str(tmp_path / "x")]) == 2
    assert "no such dataset folder" in capsys.readouterr().err
    assert train(tmp_path / "y", "--steps", "0") == 2
    assert "--steps must be >= 1" in capsys.readouterr().err
    assert train(tmp_path / "z", "--arch", "nonsense") == 2
    assert "unknown architecture 'nonsense'" in capsys.readouterr().err
    assert train(tmp_path / "w", "--config", "{bad") == 2
    assert "--config: not valid JSON" in capsys.readouterr().err


@pytest.mark.slow
def test_training_learns(tmp_path, cmu_small_data):
    """200 steps on ten clips cut the validation FK error well below its starting value."""
    out = tmp_path / "run"
    assert main(["train", "--data", str(cmu_small_data), "--out", str(out), "--preset", "tiny",
                 "--batch-size", "64", "--threads", "1", "--no-progress", "--steps", "200",
                 "--val-every", "10", "--lr", "1e-3"]) == 0
    val = [r["val"]["fk_mse"] for r in records(out) if "val" in r]
    assert val[-1] < 0.5 * val[0], val


def test_wall_clock_budget_stops_and_saves(tmp_path, train):
    out = tmp_path / "run"
    assert train(out, "--steps", "1000", "--max-wall-minutes", "0.0001") == 0
    log = records(out)
    assert log[-1] == {"step": 1, "stopped": "--max-wall-minutes 0.0001 reached"}
    _, meta = load_checkpoint(out / "last")
    assert meta["steps"] == 1 and "--max-wall-minutes 0.0001" in meta["training_command"]


def test_init_from_starts_at_those_weights_and_fewer_effectors_are_sampled(tmp_path, train):
    base = tmp_path / "base"
    assert train(base, "--steps", "2", "--val-every", "2") == 0
    tuned = tmp_path / "tuned"
    # a vanishing learning rate: the weights stay where --init-from put them
    assert train(tuned, "--steps", "4", "--val-every", "2", "--log-every", "1", "--lr", "1e-30", "--seed", "9",
                 "--init-from", str(base / "checkpoint.pt"), "--min-effectors", "1", "--min-positions", "1") == 0
    start, after = weights(base), weights(tuned)
    assert all(torch.allclose(start[k], after[k]) for k in start)
    fresh = tmp_path / "fresh"  # the same seed without --init-from: other weights
    assert train(fresh, "--steps", "1", "--val-every", "1", "--lr", "1e-30", "--seed", "9") == 0
    assert not all(torch.allclose(start[k], weights(fresh)[k]) for k in start)
    counts = [r["effectors"] for r in records(tuned) if "total" in r]
    assert min(counts) >= 1 and max(counts) <= 16
    sampling = json.loads((tuned / "run.json").read_text())["sampling"]
    assert (sampling["min_effectors"], sampling["min_positions"]) == (1, 1)
    meta = json.loads((tuned / "checkpoint.json").read_text())
    assert "--init-from" in meta["training_command"] and "--min-effectors 1 --min-positions 1" in meta["training_command"]


def test_init_from_refuses_another_config_and_bad_counts_are_clear(tmp_path, train, capsys):
    base = tmp_path / "base"
    assert train(base, "--steps", "1", "--val-every", "1") == 0
    assert train(tmp_path / "other", "--steps", "1", "--val-every", "1", "--config", '{"width": 24}',
                 "--init-from", str(base / "checkpoint.pt")) != 0
    assert "--init-from" in capsys.readouterr().err
    assert train(tmp_path / "bad", "--steps", "1", "--min-effectors", "2", "--min-positions", "3") != 0
    assert "--min-positions" in capsys.readouterr().err


def test_cosine_schedule_warms_up_then_decays_to_its_floor():
    from protores_training.schedule import LearningRateSchedule

    schedule = LearningRateSchedule(kind="cosine", peak=1e-3, total_steps=100, warmup_steps=10, final_ratio=0.1)
    assert schedule.at(1) == pytest.approx(1e-4) and schedule.at(10) == pytest.approx(1e-3)
    rates = [schedule.at(step) for step in range(10, 101)]
    assert all(a > b for a, b in zip(rates, rates[1:]))  # strictly falling after the warm-up
    assert schedule.at(100) == pytest.approx(1e-4) and schedule.at(55) == pytest.approx(0.55e-3)
    assert schedule.at(1000) == schedule.at(100)  # past the plan: the last rate
    constant = LearningRateSchedule(kind="constant", peak=2e-4, total_steps=50)
    assert {constant.at(s) for s in (1, 25, 50)} == {2e-4}
    assert LearningRateSchedule.from_dict(schedule.to_dict()) == schedule


def test_cosine_run_resumes_exactly_with_its_recorded_schedule_and_draws_its_curve(tmp_path, train):
    cosine = ["--schedule", "cosine", "--warmup-steps", "2", "--lr", "1e-3", "--log-every", "1"]
    assert train(tmp_path / "straight", "--steps", "6", "--val-every", "3", *cosine) == 0
    # Interrupted after its first step (a wall-clock stop), then resumed without
    # --schedule or --lr: the recorded plan goes on, bit for bit.
    assert train(tmp_path / "planned", "--steps", "6", "--val-every", "3", "--max-wall-minutes", "1e-9", *cosine) == 0
    assert train(tmp_path / "planned", "--steps", "6", "--val-every", "3", "--resume", "--log-every", "1") == 0
    straight, planned = weights(tmp_path / "straight", "last"), weights(tmp_path / "planned", "last")
    assert all(torch.equal(straight[k], planned[k]) for k in straight)
    rates = {r["step"]: r["lr"] for r in records(tmp_path / "straight") if "lr" in r}
    assert rates[1] == pytest.approx(5e-4) and rates[2] == pytest.approx(1e-3)
    assert rates[6] == pytest.approx(2e-5) and rates[3] > rates[4] > rates[5] > rates[6]
    assert {r["step"]: r["lr"] for r in records(tmp_path / "planned") if "lr" in r} == rates
    meta = json.loads((tmp_path / "planned" / "last.json").read_text())
    assert meta["lr_schedule"] == {"kind": "cosine", "peak": 1e-3, "total_steps": 6, "warmup_steps": 2,
                                   "final_ratio": 0.02}
    assert "--schedule cosine --warmup-steps 2" in meta["training_commands"][0]
    png = (tmp_path / "straight" / "validation.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_schedule_errors_are_clear(tmp_path, train, capsys):
    assert train(tmp_path / "a", "--steps", "4", "--schedule", "cosine", "--warmup-steps", "4") == 2
    assert "--warmup-steps must be 0..--steps - 1 (3), got 4" in capsys.readouterr().err
    assert train(tmp_path / "b", "--steps", "4", "--schedule", "cosine", "--final-lr-ratio", "2") == 2
    assert "--final-lr-ratio must be in [0, 1], got 2.0" in capsys.readouterr().err
