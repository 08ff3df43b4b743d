"""Training speed, ProtoRes vs the Transformer baseline, on this machine.

Two measurements, both printed as markdown tables:

* **measure** (default): one process builds both models and trains them step by step
  *interleaved* on the very same batches (the trainer's own sampling and loss), so both
  see the same machine load. Reports training samples/s (median over steps; batch
  sampling excluded) and their ratio.

      python benchmarks/bench_train_ratio.py --data data/cmu --steps 30 --batch-size 64

* **logs**: reads two ``log.jsonl`` files of ``protores train`` runs made side by side
  (same data, steps, batch) and reports their samples/s and the wall time each needed to
  first reach the same validation FK error — the best error the *worse* run reached.

      python benchmarks/bench_train_ratio.py --logs RUN_P/log.jsonl RUN_T/log.jsonl

The paper reports ProtoRes training about 10× faster than the Transformer (GPU).
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional

import torch

from protores.cpu_threads import set_cpu_threads


def _read_log(path: Path) -> List[Dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _first_wall_at(records: List[Dict], target: float) -> Optional[float]:
    for r in records:
        if "val" in r and r["val"].get("fk_mse", float("inf")) <= target:
            return float(r["wall_s"])
    return None


def from_logs(protores_log: Path, transformer_log: Path) -> str:
    runs = {"ProtoRes": _read_log(protores_log), "Transformer": _read_log(transformer_log)}
    best = {k: min(r["val"]["fk_mse"] for r in v if "val" in r) for k, v in runs.items()}
    target = max(best.values())  # a level both runs reached
    rows = []
    for name, records in runs.items():
        speeds = [r["samples_per_s"] for r in records if "samples_per_s" in r]
        final = max(int(r["step"]) for r in records if "step" in r)
        rows.append((name, statistics.median(speeds), _first_wall_at(records, target), best[name], final))
    (pn, ps, pt, _, _), (tn, ts, tt, _, _) = rows
    lines = [f"Validation FK MSE target (the worse run's best): {target:.4e} m²", "",
             "| model | samples/s (median of log records) | wall s to target | best val fk_mse | steps |",
             "|---|---|---|---|---|"]
    for name, speed, wall, b, steps in rows:
        lines.append(f"| {name} | {speed:.1f} | {wall if wall is None else f'{wall:.0f}'} | {b:.4e} | {steps} |")
    lines.append("")
    lines.append(f"samples/s ratio ProtoRes / Transformer: {ps / ts:.2f}×")
    if pt and tt:
        lines.append(f"wall-time-to-target ratio Transformer / ProtoRes: {tt / pt:.2f}×")
    return "\n".join(lines) + "\n"


def measure(data: str, preset: str, steps: int, batch_size: int, seed: int) -> str:
    import protores.networks  # noqa: F401  (registers the Transformer)
    from protores.networks import count_parameters
    from protores_training.dataset import load_split
    from protores_training.losses import LossScales
    from protores_training.sampling import SamplingConfig
    from protores_training.train import _loss, build_model, model_config, training_batch

    split = load_split(data, "train")
    sampling, scales = SamplingConfig(), LossScales()
    models = {}
    for name, arch, arch_preset in (("ProtoRes", "protores", preset), ("Transformer", "transformer", "paper")):
        torch.manual_seed(seed)
        model = build_model(arch, model_config(arch, arch_preset), split.skeleton).train()
        models[name] = (model, torch.optim.Adam(model.parameters(), lr=2e-4), arch_preset)
    times: Dict[str, List[float]] = {name: [] for name in models}
    for step in range(1, steps + 1):
        batch = training_batch(split, batch_size, seed, 0, step, sampling)
        # Alternate who goes first so neither always runs on a warmer cache.
        order = list(models) if step % 2 else list(models)[::-1]
        for name in order:
            model, optimizer, _ = models[name]
            start = time.perf_counter()
            terms = _loss(model, batch, scales)
            optimizer.zero_grad(set_to_none=True)
            terms["total"].backward()
            optimizer.step()
            times[name].append(time.perf_counter() - start)
    warm = max(1, steps // 5)  # the first steps pay allocation and one-off costs
    speed = {name: batch_size / statistics.median(t[warm:] or t) for name, t in times.items()}
    lines = [f"{steps} interleaved steps, batch {batch_size}, {torch.get_num_threads()} thread(s), "
             f"data {data}; first {warm} steps not counted", "",
             "| model | preset | parameters | samples/s (median step) | ms / step |", "|---|---|---|---|---|"]
    for name, (model, _, arch_preset) in models.items():
        lines.append(f"| {name} | {arch_preset} | {count_parameters(model) / 1e6:.2f} M | {speed[name]:.1f} | "
                     f"{1000 * batch_size / speed[name]:.1f} |")
    lines.append("")
    lines.append(f"samples/s ratio ProtoRes / Transformer: {speed['ProtoRes'] / speed['Transformer']:.2f}×")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--logs", nargs=2, metavar=("PROTORES_LOG", "TRANSFORMER_LOG"), default=None)
    parser.add_argument("--data", default="data/cmu")
    parser.add_argument("--preset", default="small", help="ProtoRes preset (the Transformer uses the paper's)")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    set_cpu_threads(args.threads)
    if args.logs:
        print(from_logs(Path(args.logs[0]), Path(args.logs[1])), end="")
    else:
        print(measure(args.data, args.preset, args.steps, args.batch_size, args.seed), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
