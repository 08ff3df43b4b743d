"""Solve latency of ProtoRes sizes on this CPU: batch 1, a few effectors, in-process.

Times :meth:`protores.solver.Solver.solve` (request check, network, FK, quaternion
conversion; no gRPC) for each preset on the dataset's skeleton, and optionally the
shipped checkpoint, and prints a table of median and 90th-percentile milliseconds.

    python benchmarks/bench_solve_speed.py --data data/cmu --threads 1
    python benchmarks/bench_solve_speed.py --data data/cmu --presets tiny,small --shipped
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from protores.effectors import POSITION, Effector, EffectorBatch
from protores.model import ProtoRes, count_parameters, resolve_config
from protores.skeleton import Skeleton
from protores.solver import Solver


def five_point_request(skeleton: Skeleton) -> EffectorBatch:
    """Positions on chest, both hands and both feet (or the first five joints)."""
    wanted = ["chest", "rHand", "lHand", "rFoot", "lFoot"]
    joints = [skeleton.names.index(n) for n in wanted if n in skeleton.names] or list(range(5))
    rest = np.cumsum(skeleton.offsets, axis=0)  # rough positions, the values do not matter
    return EffectorBatch.from_effectors([[Effector(j, POSITION, position=rest[j].tolist()) for j in joints]])


def time_solver(solver: Solver, batch: EffectorBatch, repeats: int) -> tuple:
    for _ in range(20):
        solver.solve(batch)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        solver.solve(batch)
        times.append(time.perf_counter() - start)
    times = np.array(times) * 1000.0
    return float(np.median(times)), float(np.percentile(times, 90))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/cmu", help="dataset folder (for its skeleton.json)")
    parser.add_argument("--presets", default="tiny,small,medium,paper")
    parser.add_argument("--configs", default="[]", help="JSON list of extra config dicts to time")
    parser.add_argument("--shipped", action="store_true", help="also time the shipped checkpoint")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    skeleton = Skeleton.load(f"{args.data}/skeleton.json")
    batch = five_point_request(skeleton)
    rows = []
    candidates = [(name, resolve_config(preset=name)) for name in args.presets.split(",") if name]
    candidates += [(json.dumps(c, sort_keys=True), resolve_config(c)) for c in json.loads(args.configs)]
    for name, config in candidates:
        torch.manual_seed(0)
        model = ProtoRes(config, skeleton).eval()
        solver = Solver(model, {}, model_id=name)
        rows.append((name, count_parameters(model)) + time_solver(solver, batch, args.repeats))
    if args.shipped:
        solver = Solver.load()
        rows.append((f"shipped ({solver.model_id})", count_parameters(solver.model))
                    + time_solver(solver, batch, args.repeats))
    print(f"Solver.solve latency, batch 1, {batch.num_effectors} position effectors, "
          f"{args.threads} thread(s), {args.repeats} repeats, torch {torch.__version__}")
    print(f"| model | parameters | p50 ms | p90 ms |\n| --- | ---: | ---: | ---: |")
    for name, params, p50, p90 in rows:
        print(f"| {name} | {params:,} | {p50:.2f} | {p90:.2f} |")


if __name__ == "__main__":
    main()
