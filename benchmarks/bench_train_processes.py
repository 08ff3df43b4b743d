"""Training throughput with the machine's cores used three ways, side by side.

Runs the real ``protores train`` for a short while in each layout, in turn, and reads
samples/s from each run's ``log.jsonl`` (its median after the first records):

* **1 process, 1 thread** (``--threads 1``): what the shipped model's runs used;
* **1 process, N threads** (``--threads N``): torch's intra-op threads (and OpenBLAS's);
* **N processes, 1 thread each**: PyTorch DDP over gloo (``python -m
  torch.distributed.run --nproc_per_node N``), the global batch split between them.

Every layout trains the same global batch on the same data, from the same seed.

    python benchmarks/bench_train_processes.py --data data/cmu --batch-sizes 512,1024

The launcher is ``python -m torch.distributed.run`` with this interpreter (the Debian
package's ``/usr/bin/torchrun`` is the system Python, outside a virtual environment) and,
on torch 1.x, ``--redirects 1 --tee 1`` (torch 1.13's launcher on Python 3.11 fails on
its default of 0).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

from bench_support import cpu_model, load_average

TORCH_1 = int(torch.__version__.split(".")[0]) < 2


def launcher(processes: int) -> list:
    if processes == 1:
        return [sys.executable, "-m", "protores.cli"]
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(processes)]
    if TORCH_1:
        command += ["--redirects", "1", "--tee", "1"]
    return command + ["-m", "protores.cli"]


def samples_per_second(data: str, batch_size: int, processes: int, threads: int, steps: int) -> float:
    """Median samples/s of a ``steps``-step run (its first two records, the warm-up, dropped)."""
    with tempfile.TemporaryDirectory(prefix="protores-train-bench-") as out:
        command = launcher(processes) + [
            "train", "--data", data, "--preset", "small", "--out", out, "--steps", str(steps),
            "--batch-size", str(batch_size), "--threads", str(threads), "--val-every", str(steps),
            "--val-size", "256", "--log-every", "25", "--seed", "0", "--no-progress"]
        env = dict(os.environ, OMP_NUM_THREADS=str(threads), OPENBLAS_NUM_THREADS=str(threads))
        proc = subprocess.run(command, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"training failed ({' '.join(command)}):\n{proc.stderr[-2000:]}")
        records = [json.loads(line) for line in (Path(out) / "log.jsonl").read_text().splitlines()]
        rates = [r["samples_per_s"] for r in records if "samples_per_s" in r][2:]
        return statistics.median(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/cmu")
    parser.add_argument("--batch-sizes", default="512", help="global batch sizes, comma-separated (default 512)")
    parser.add_argument("--cores", type=int, default=os.cpu_count() or 2, help="N (default: this machine's CPUs)")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=2, help="times each layout runs, interleaved (default 2)")
    args = parser.parse_args()
    n = args.cores
    layouts = [("1 process, 1 thread", 1, 1), (f"1 process, {n} threads", 1, n), (f"{n} processes, 1 thread each", n, 1)]
    results = {}
    for batch_size in [int(b) for b in args.batch_sizes.split(",")]:
        for _ in range(args.rounds):
            for name, processes, threads in layouts:
                rate = samples_per_second(args.data, batch_size, processes, threads, args.steps)
                results.setdefault((batch_size, name), []).append(rate)
    print(f"CPU {cpu_model()} ({os.cpu_count()} logical); load average {load_average()} at the end; "
          f"torch {torch.__version__}")
    print(f"protores train, preset small, {args.steps} steps per run, layouts interleaved, {args.rounds} rounds")
    print("| global batch | layout | samples/s (each round) | median | / 1 process, 1 thread |\n"
          "| ---: | --- | --- | ---: | ---: |")
    for batch_size in sorted({b for b, _ in results}):
        base = statistics.median(results[(batch_size, layouts[0][0])])
        for name, _, _ in layouts:
            rates = results[(batch_size, name)]
            median = statistics.median(rates)
            print(f"| {batch_size} | {name} | {' / '.join(f'{r:,.0f}' for r in rates)} | {median:,.0f} | "
                  f"{median / base:.2f}x |")


if __name__ == "__main__":
    main()
