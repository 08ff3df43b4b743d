"""Refinement: added latency per solve and accuracy against the iteration count.

Two tables, from one run, on the frozen CMU eval set (``eval_sets/cmu-test``)
and a checkpoint (the shipped model by default):

1. **Latency** at batch 1 — :meth:`protores.solver.Solver.solve` (request check, network,
   refinement, FK, quaternions; no gRPC) with ``refine_iterations`` = 0 (plain) and each
   count asked for, timed *interleaved* request by request so the plain and refined
   numbers share the machine's load. "added" is the difference of medians.
2. **Accuracy** over the files' poses (batched solves): strict positional effector error
   (p50 / p95 / max, millimetres), rotation and look-at effector error (p95, degrees),
   all-joint FK error (mean squared, m²) relative to the plain network's.

    python benchmarks/bench_refine.py --threads 1
    python benchmarks/bench_refine.py --checkpoint runs/cmu/checkpoint.pt --iterations 1,2,3,4

Conventions: right-handed, Y up, metres; angles reported in degrees.
"""
from __future__ import annotations

import argparse
import os
import platform
import random
import time
from typing import Dict, List

import numpy as np
import torch

from protores.cpu_threads import set_cpu_threads
from protores.effectors import LOOK_AT, POSITION, ROTATION, EffectorBatch
from protores.refine import RECOMMENDED_REFINE_ITERATIONS, effector_errors
from protores.rotations import quaternion_to_matrix
from protores.solver import Solver


def _rows(batch: EffectorBatch, start: int, stop: int) -> EffectorBatch:
    return EffectorBatch(*(getattr(batch, name)[start:stop]
                           for name in ("joint_ids", "types", "data", "tolerances", "weights")))


def time_interleaved(solver: Solver, batch: EffectorBatch, counts: List[int], repeats: int,
                     seed: int = 0) -> Dict[int, np.ndarray]:
    """``(repeats, 2)`` milliseconds per solve at batch 1 — wall clock and this thread's CPU
    time — for each refinement count, interleaved request by request."""
    order = random.Random(seed)
    times: Dict[int, List[tuple]] = {n: [] for n in counts}
    num_poses = batch.batch_size
    for i in range(20):  # warm-up (allocator, lazy imports)
        for n in counts:
            solver.solve(_rows(batch, i % num_poses, i % num_poses + 1), refine_iterations=n)
    for i in range(repeats):
        request = _rows(batch, i % num_poses, i % num_poses + 1)
        shuffled = list(counts)
        order.shuffle(shuffled)
        for n in shuffled:
            start, cpu = time.perf_counter(), time.thread_time()
            solver.solve(request, refine_iterations=n)
            times[n].append(((time.perf_counter() - start) * 1000.0, (time.thread_time() - cpu) * 1000.0))
    return {n: np.asarray(v) for n, v in times.items()}


def accuracy(solver: Solver, file, counts: List[int], max_poses: int, chunk: int = 250) -> Dict[int, Dict]:
    """Effector and FK errors of the solver with each refinement count on one file."""
    num_poses = min(max_poses, file.effectors.batch_size)
    truth = torch.from_numpy(file.global_positions[:num_poses]).double()
    out = {}
    for n in counts:
        errors, fk = [], []
        for start in range(0, num_poses, chunk):
            stop = min(num_poses, start + chunk)
            batch = _rows(file.effectors, start, stop)
            result = solver.solve(batch, refine_iterations=n)
            rotations = quaternion_to_matrix(result.global_rotations.double())
            errors.append(effector_errors(rotations, result.global_positions.double(), batch))
            fk.append(((result.global_positions.double() - truth[start:stop]) ** 2).mean(dim=(1, 2)))
        error = torch.cat(errors)
        effectors = _rows(file.effectors, 0, num_poses)
        real = effectors.weights > 0
        strict = real & (effectors.types == POSITION) & (effectors.tolerances == 0)
        angular = real & ((effectors.types == ROTATION) | (effectors.types == LOOK_AT))
        position_mm = error[strict].numpy() * 1000.0
        angle_deg = np.degrees(error[angular].numpy())
        out[n] = {
            "position_p50": float(np.percentile(position_mm, 50)) if position_mm.size else float("nan"),
            "position_p95": float(np.percentile(position_mm, 95)) if position_mm.size else float("nan"),
            "position_max": float(position_mm.max()) if position_mm.size else float("nan"),
            "angle_p95": float(np.percentile(angle_deg, 95)) if angle_deg.size else float("nan"),
            "fk_mse": float(torch.cat(fk).mean()),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None, help="checkpoint (default: the shipped model)")
    parser.add_argument("--eval-set", default="eval_sets/cmu-test", help="eval-set folder (default eval_sets/cmu-test)")
    parser.add_argument("--files", default="five-point,random-06,random-12,look-at")
    parser.add_argument("--iterations", default="2,4,6,8", help="refinement counts to compare with 0")
    parser.add_argument("--repeats", type=int, default=300, help="timed requests per count")
    parser.add_argument("--poses", type=int, default=500, help="poses per file for the accuracy table")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--skip-accuracy", action="store_true")
    args = parser.parse_args()
    set_cpu_threads(args.threads)

    from protores_training.eval_sets import load_eval_set

    solver = Solver.load(args.checkpoint)
    _, skeleton, files = load_eval_set(args.eval_set)
    if skeleton.names != solver.skeleton.names or skeleton.parents != solver.skeleton.parents:
        raise SystemExit(f"{args.eval_set}: its skeleton is not the checkpoint's")
    torch.manual_seed(0)
    wanted = [name for name in args.files.split(",") if name]
    files = [f for f in files if f.name in wanted]
    counts = [0] + [int(v) for v in args.iterations.split(",") if v]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"model {solver.model_id}; torch {torch.__version__}; {args.threads} thread(s); "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average {load:.2f} at start; "
          f"recommended refine iterations {RECOMMENDED_REFINE_ITERATIONS}")

    print(f"\nLatency per solve, batch 1, {args.repeats} requests per count, interleaved: median ms "
          f"(added over plain). 'cpu' is this thread's CPU time, which other work on the machine "
          f"inflates far less than the wall clock.")
    header = "| file | effectors | clock | plain | " + " | ".join(f"refine {n}" for n in counts[1:]) + " |"
    print(header)
    print("| --- | ---: | --- | ---: | " + " | ".join("---:" for _ in counts[1:]) + " |")
    for file in files:
        times = time_interleaved(solver, file.effectors, counts, args.repeats)
        for column, clock in ((0, "wall"), (1, "cpu")):
            plain = float(np.median(times[0][:, column]))
            cells = [f"{np.median(times[n][:, column]):.2f} (+{np.median(times[n][:, column]) - plain:.2f})"
                     for n in counts[1:]]
            print(f"| {file.name} | {file.effectors.num_effectors} | {clock} | {plain:.2f} | " + " | ".join(cells) + " |")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(load average {load:.2f} at the end of the latency runs)")

    if args.skip_accuracy:
        return
    print(f"\nAccuracy against refinement iterations ({args.poses} poses per file; strict positional "
          f"effectors in mm, rotation/look-at effectors in degrees; FK error relative to plain)")
    print("| file | iterations | position p50 mm | position p95 mm | position max mm | angle p95 deg | FK mse ×1e-3 m² | FK vs plain |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for file in files:
        table = accuracy(solver, file, counts, args.poses)
        plain_fk = table[0]["fk_mse"]
        for n in counts:
            row = table[n]
            print(f"| {file.name} | {n} | {row['position_p50']:.2f} | {row['position_p95']:.2f} | "
                  f"{row['position_max']:.2f} | {row['angle_p95']:.2f} | {row['fk_mse'] * 1e3:.3f} | "
                  f"{row['fk_mse'] / plain_fk:.3f} |")


if __name__ == "__main__":
    main()
