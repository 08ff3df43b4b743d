"""The shipped model on the frozen CMU test eval set (``eval_sets/cmu-test``): it beats the
trivial answer by far.

A test of the shipped model (the runtime's :mod:`protores.solver`), but the eval set is
read by the training package's reader (:mod:`protores_training.eval_sets`), so it lives
here and not in the runtime's tests/unit/test_solver.py: it imports the training package at the
top, and ``tests/runtime_only.py`` leaves it out of runtime-only runs.
"""
from __future__ import annotations

from pathlib import Path

import pytest
import torch

from protores.checkpoint import DEFAULT_CHECKPOINT, read_metadata
from protores.effectors import POSITION, EffectorBatch
from protores_training.eval_sets import load_eval_file

REPO = Path(__file__).resolve().parents[2]
EVAL_SET = REPO / "eval_sets" / "cmu-test"  # the frozen CMU test-split eval set


def mean_pose_at_centroid(mean_relative: torch.Tensor, effectors: EffectorBatch) -> torch.Tensor:
    """The trivial answer: one mean pose ``(J, 3)`` moved so its position-effector joints'
    centroid meets the position targets' centroid. Returns ``(B, J, 3)``."""
    w = effectors.weights * (effectors.types == POSITION)
    target_centroid = (effectors.positions * w.unsqueeze(-1)).sum(1) / w.sum(1, keepdim=True)
    joint_centroid = (mean_relative[effectors.joint_ids] * w.unsqueeze(-1)).sum(1) / w.sum(1, keepdim=True)
    return mean_relative + (target_centroid - joint_centroid).unsqueeze(1)


@pytest.mark.parametrize("names", [["five-point"], [f"random-{n:02d}" for n in range(6, 13)]],
                         ids=["five-point", "random-06-12"])
def test_shipped_model_beats_the_mean_pose_by_far(shipped_solver, names):
    meta = read_metadata(DEFAULT_CHECKPOINT)
    mean_relative = torch.tensor(meta["mean_pose_root_relative"], dtype=torch.float32)
    model_sq, trivial_sq = [], []
    for name in names:
        bench = load_eval_file(EVAL_SET / f"{name}.npz", shipped_solver.skeleton)
        truth = torch.as_tensor(bench.global_positions)
        solved = shipped_solver.solve(bench.effectors).global_positions
        model_sq.append(((solved - truth) ** 2).mean(dim=(1, 2)))
        trivial_sq.append(((mean_pose_at_centroid(mean_relative, bench.effectors) - truth) ** 2).mean(dim=(1, 2)))
    model_mse, trivial_mse = float(torch.cat(model_sq).mean()), float(torch.cat(trivial_sq).mean())
    print(f"{names[0]}..: FK position MSE shipped model {model_mse:.3e} m^2, mean pose at centroid {trivial_mse:.3e} m^2")
    assert model_mse < 0.25 * trivial_mse
