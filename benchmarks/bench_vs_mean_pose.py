"""A checkpoint against the trivial answer on the frozen CMU test eval set.

The trivial answer is the training set's mean pose (mean root-relative joint positions,
stored in the checkpoint metadata as ``mean_pose_root_relative``) translated so that the
centroid of its position-effector joints meets the centroid of the position targets.
Prints FK position MSE (m², mean over poses, joints and coordinates) per file group.

    python benchmarks/bench_vs_mean_pose.py                      # the shipped model
    python benchmarks/bench_vs_mean_pose.py --checkpoint runs/shipped/checkpoint
"""
from __future__ import annotations

import argparse

import torch

from protores.checkpoint import read_metadata
from protores.effectors import POSITION, EffectorBatch
from protores.solver import Solver
from protores_training.eval_sets import load_eval_file

GROUPS = [("random 6-12", [f"random-{n:02d}" for n in range(6, 13)]), ("five-point", ["five-point"]),
          ("six-point", ["six-point"]), ("look-at", ["look-at"])]


def mean_pose_at_centroid(mean_relative: torch.Tensor, effectors: EffectorBatch) -> torch.Tensor:
    """``(B, J, 3)``: the mean pose moved onto the position targets' centroid."""
    w = effectors.weights * (effectors.types == POSITION)
    target_centroid = (effectors.positions * w.unsqueeze(-1)).sum(1) / w.sum(1, keepdim=True)
    joint_centroid = (mean_relative[effectors.joint_ids] * w.unsqueeze(-1)).sum(1) / w.sum(1, keepdim=True)
    return mean_relative + (target_centroid - joint_centroid).unsqueeze(1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None, help="checkpoint path (default: the shipped model)")
    parser.add_argument("--eval-set", default="eval_sets/cmu-test", help="eval-set folder (default eval_sets/cmu-test)")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    solver = Solver.load(args.checkpoint, threads=args.threads)
    mean_relative = torch.tensor(solver.metadata["mean_pose_root_relative"], dtype=torch.float32)
    print(f"FK position MSE (m^2) on {args.eval_set}, model {solver.model_id} "
          f"(steps {solver.metadata.get('steps')}), no refinement")
    print("| files | poses | model | mean pose at centroid | ratio |\n| --- | ---: | ---: | ---: | ---: |")
    for label, names in GROUPS:
        model_sq, trivial_sq = [], []
        for name in names:
            bench = load_eval_file(f"{args.eval_set}/{name}.npz", solver.skeleton)
            truth = torch.as_tensor(bench.global_positions)
            solved = solver.solve(bench.effectors).global_positions
            model_sq.append(((solved - truth) ** 2).mean(dim=(1, 2)))
            trivial_sq.append(((mean_pose_at_centroid(mean_relative, bench.effectors) - truth) ** 2).mean(dim=(1, 2)))
        m, t = torch.cat(model_sq), torch.cat(trivial_sq)
        print(f"| {label} | {m.numel()} | {float(m.mean()):.3e} | {float(t.mean()):.3e} | {float(m.mean() / t.mean()):.2f} |")


if __name__ == "__main__":
    main()
