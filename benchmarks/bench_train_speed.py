"""Training throughput (samples/s) of ProtoRes presets on this machine, side by side.

Each row runs the real training step of ``protores train`` (sampling with augmentation,
forward, losses, backward, Adam) on the dataset's train split, after a few warm-up
steps, and prints a table. The shipped preset (from the shipped checkpoint's metadata)
and the paper preset are the defaults.

    python benchmarks/bench_train_speed.py --data data/cmu --threads 1
    python benchmarks/bench_train_speed.py --data data/cmu --presets tiny,small --batch-size 256
"""
from __future__ import annotations

import argparse
import json
import time

import torch

from protores.checkpoint import DEFAULT_CHECKPOINT, read_metadata
from protores.cpu_threads import set_cpu_threads
from protores.networks import ProtoRes, count_parameters, resolve_config
from protores_training.dataset import load_split
from protores_training.losses import LossScales
from protores_training.sampling import SamplingConfig
from protores_training.train import _loss, _to_device, training_batch


def shipped_config():
    try:
        return read_metadata(DEFAULT_CHECKPOINT)["config"]
    except Exception:  # no shipped model yet
        return None


def measure(config, split, batch_size: int, steps: int, warmup: int, device: torch.device) -> float:
    """Samples per second of full training steps (data sampling included)."""
    torch.manual_seed(0)
    model = ProtoRes(config, split.skeleton).to(device).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=2e-4)
    sampling, scales = SamplingConfig(), LossScales()
    start = None
    for step in range(warmup + steps):
        if step == warmup:
            if device.type == "cuda":
                torch.cuda.synchronize()
            start = time.perf_counter()
        batch = _to_device(training_batch(split, batch_size, 0, 0, step, sampling), device)
        terms = _loss(model, batch, scales)
        optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        optimizer.step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return steps * batch_size / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/cmu")
    parser.add_argument("--presets", default=None,
                        help="comma-separated preset names (default: the shipped model's config, then paper)")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    args = parser.parse_args()
    set_cpu_threads(args.threads)
    split = load_split(args.data, "train")
    rows = []
    if args.presets:
        candidates = [(p, resolve_config(preset=p)) for p in args.presets.split(",")]
    else:
        shipped = shipped_config()
        candidates = ([("shipped", resolve_config(shipped))] if shipped else []) + [("paper", resolve_config(preset="paper"))]
    device = torch.device(args.device)
    for name, config in candidates:
        rate = measure(config, split, args.batch_size, args.steps, args.warmup, device)
        params = count_parameters(ProtoRes(config, split.skeleton))
        rows.append((name, params, config, rate))
    where = torch.cuda.get_device_name() if device.type == "cuda" else f"CPU, {args.threads} thread(s)"
    print(f"ProtoRes training throughput, batch {args.batch_size}, {args.steps} timed steps after "
          f"{args.warmup} warm-up, {where}, torch {torch.__version__}")
    print("| preset | parameters | width x layers, blocks enc/gpd/ikd | samples/s |\n| --- | ---: | --- | ---: |")
    for name, params, c, rate in rows:
        shape = f"{c['width']} x {c['layers']}, {c['encoder_blocks']}/{c['gpd_blocks']}/{c['ikd_blocks']}"
        print(f"| {name} | {params:,} | {shape} | {rate:,.0f} |")


if __name__ == "__main__":
    main()
