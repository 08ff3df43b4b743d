"""Solve latency of ProtoRes sizes on this CPU, eager beside traced, in one process.

Times :meth:`protores.solver.Solver.solve` (request check, network, FK, quaternion
conversions; no gRPC) for each preset on the dataset's skeleton, and optionally the
shipped checkpoint, at each batch size, with four solvers on the same model
interleaved call by call (so the machine's other load hits them alike):

* ``eager``: ``Solver(jit=False)``, the plain PyTorch forward;
* ``traced``: the default fast path (``protores.fast_forward``: a frozen,
  ``optimize_for_inference``-d trace of the forward and both conversions, and from the
  batch size calibration picks, the trace with oneDNN linear layers; the line under the
  table says from which);
* ``traced, validated``: the same with a batch the service's validation marked as
  checked, so ``Solver.check`` is skipped (what the server does);
* ``validated, general graph``: the same without the one-pose graph (batch 1 runs on
  the general graph as every other batch size does): what the one-pose graph saves.

A second table times ``matrix_to_quaternion``'s candidate choice (``argmax`` over the
strided diagonal as before, and over a contiguous copy as now) at batch 1 and 64.

    python benchmarks/bench_solve_speed.py --data data/cmu --threads 1
    python benchmarks/bench_solve_speed.py --shipped --presets "" --batch-sizes 1,64
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
import torch

from protores.cpu_threads import set_cpu_threads
from protores.effectors import POSITION, Effector, EffectorBatch
from protores.fast_forward import FastForward
from protores.networks import ProtoRes, count_parameters, resolve_config
from protores.rotations import _shepperd_constants, axis_angle_to_matrix, matrix_to_quaternion
from protores.skeleton import Skeleton
from protores.solver import Solver

from bench_support import cpu_model, load_average

SOLVERS = ("eager", "traced", "traced, validated", "validated, general graph")


def five_point_request(skeleton: Skeleton, batch_size: int) -> EffectorBatch:
    """Positions on chest, both hands and both feet (or the first five joints), ``B`` times."""
    wanted = ["chest", "rHand", "lHand", "rFoot", "lFoot"]
    joints = [skeleton.names.index(n) for n in wanted if n in skeleton.names] or list(range(5))
    rest = np.cumsum(skeleton.offsets, axis=0)  # rough positions, the values do not matter
    request = [Effector(j, POSITION, position=rest[j].tolist()) for j in joints]
    return EffectorBatch.from_effectors([request] * batch_size)


def time_interleaved(calls: dict, repeats: int) -> dict:
    """p50 and p90 milliseconds of each zero-argument call, run in turn ``repeats`` times."""
    for _ in range(20):
        for call in calls.values():
            call()
    times = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            start = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - start)
    return {name: (float(np.median(v)) * 1e3, float(np.percentile(v, 90)) * 1e3) for name, v in times.items()}


def solver_rows(name: str, model: torch.nn.Module, skeleton: Skeleton, batch_sizes, repeats: int):
    eager = Solver(model, {}, model_id=name, jit=False)
    traced = Solver(model, {}, model_id=name, jit=True)
    general = Solver(model, {}, model_id=name, jit=True)
    general.forward = FastForward(model, enabled=True, one_pose_graph=False)
    rows = []
    for b in batch_sizes:
        batch = five_point_request(skeleton, b).with_relative_weights()
        validated = dataclasses.replace(batch, validated=True)
        times = time_interleaved({"eager": lambda: eager.solve(batch), "traced": lambda: traced.solve(batch),
                                  "traced, validated": lambda: traced.solve(validated),
                                  "validated, general graph": lambda: general.solve(validated)}, repeats)
        rows.append((name, count_parameters(model), b, times, traced.forward.describe()))
    return rows


def _strided_argmax_quaternion(matrix: torch.Tensor) -> torch.Tensor:
    """``matrix_to_quaternion`` as it was: argmax over the strided diagonal view."""
    batch_shape = matrix.shape[:-2]
    weights, constant = _shepperd_constants(matrix)
    rows = torch.addmm(constant, matrix.reshape(-1, 9), weights).reshape(-1, 4, 4)
    best = rows.diagonal(dim1=-2, dim2=-1).argmax(dim=-1)
    row = torch.gather(rows, 1, best.view(-1, 1, 1).expand(-1, 1, 4)).squeeze(1)
    scale = torch.copysign(row.norm(dim=-1, keepdim=True).clamp_min(1e-12).reciprocal(), row[:, 3:4])
    return (row * scale).reshape(batch_shape + (4,))


def conversion_rows(num_joints: int, repeats: int):
    rows = []
    for b in (1, 64):
        matrices = axis_angle_to_matrix(torch.randn(b, num_joints, 3, generator=torch.Generator().manual_seed(b)))
        with torch.inference_mode():
            times = time_interleaved({"strided": lambda: _strided_argmax_quaternion(matrices),
                                      "contiguous": lambda: matrix_to_quaternion(matrices)}, repeats * 3)
        rows.append((b, times))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/cmu", help="dataset folder (for its skeleton.json)")
    parser.add_argument("--presets", default="tiny,small,medium,paper")
    parser.add_argument("--configs", default="[]", help="JSON list of extra config dicts to time")
    parser.add_argument("--shipped", action="store_true", help="also time the shipped checkpoint")
    parser.add_argument("--batch-sizes", default="1", help="comma-separated batch sizes (default 1)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    set_cpu_threads(args.threads)
    batch_sizes = [int(v) for v in args.batch_sizes.split(",") if v]
    candidates = [(name, resolve_config(preset=name)) for name in args.presets.split(",") if name]
    candidates += [(json.dumps(c, sort_keys=True), resolve_config(c)) for c in json.loads(args.configs)]
    rows = []
    skeleton = None
    if candidates:
        skeleton = Skeleton.load(f"{args.data}/skeleton.json")
    for name, config in candidates:
        torch.manual_seed(0)
        rows += solver_rows(name, ProtoRes(config, skeleton).eval(), skeleton, batch_sizes, args.repeats)
    if args.shipped:
        shipped = Solver.load()
        skeleton = shipped.skeleton
        rows += solver_rows(f"shipped ({shipped.model_id})", shipped.model, skeleton, batch_sizes, args.repeats)
    if skeleton is None:
        raise SystemExit("nothing to time: give --presets or --shipped")
    print(f"CPU {cpu_model()}; load average {load_average()}; "
          f"torch {torch.__version__}, {args.threads} thread(s)")
    print(f"Solver.solve latency, 5 position effectors per request, {args.repeats} repeats, "
          f"the four solvers interleaved call by call")
    print("| model | parameters | batch | eager p50 ms | traced p50 ms | traced, validated p50 ms | "
          "validated, general graph p50 ms | eager / traced | eager / traced, validated | "
          "general graph / traced, validated | p90 ms (same order) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for name, params, b, times, path in rows:
        if not path.startswith("traced"):
            name += " (trace unavailable: the traced columns ran eagerly)"
        p50 = [times[s][0] for s in SOLVERS]
        p90 = " / ".join(f"{times[s][1]:.2f}" for s in SOLVERS)
        print(f"| {name} | {params:,} | {b} | {p50[0]:.3f} | {p50[1]:.3f} | {p50[2]:.3f} | {p50[3]:.3f} | "
              f"{p50[0] / p50[1]:.2f}x | {p50[0] / p50[2]:.2f}x | {p50[3] / p50[2]:.2f}x | {p90} |")
    for name, path in {row[0]: row[4] for row in rows}.items():  # the last row's state per model
        print(f"{name}: {path}")
    print(f"\nmatrix_to_quaternion, {skeleton.num_joints} joints per pose, argmax over the diagonal")
    print("| batch | strided p50 µs | contiguous p50 µs | strided / contiguous |\n| ---: | ---: | ---: | ---: |")
    for b, times in conversion_rows(skeleton.num_joints, args.repeats):
        s, c = times["strided"][0] * 1e3, times["contiguous"][0] * 1e3
        print(f"| {b} | {s:.1f} | {c:.1f} | {s / c:.2f}x |")


if __name__ == "__main__":
    main()
