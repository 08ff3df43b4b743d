"""Forward-kinematics speed: batches of poses on the CMU skeleton (19 joints).

Prints a table of the median wall time per FK call over repeated runs. The skeleton is
read from ../shared/mocap (one CMU clip folded with configs/cmu.json), the poses are
real frames of that clip tiled to the batch size, so no dataset build is needed.

    python benchmarks/bench_fk.py --threads 1
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import torch

from protores.cpu_threads import set_cpu_threads
from protores.kinematics import forward_kinematics
from protores_training.bvh import read_bvh
from protores_training.joints import fold_motion, load_selection

REPO = Path(__file__).resolve().parents[1]
CLIP = REPO.parent / "shared" / "mocap" / "cmu-daz" / "09" / "09_03.bvh"
CONFIG = REPO / "training" / "protores_training" / "configs" / "cmu.json"


def time_call(fn, repeats: int, sync=lambda: None):
    """Median (wall seconds, process CPU seconds) of ``fn()`` over ``repeats`` runs,
    after three warm-up calls. CPU time is shown because this machine's cores are
    shared: it is what the call itself costs when other processes take turns."""
    for _ in range(3):
        fn()
    sync()
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        sync()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 256, 4096, 16384])
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    args = parser.parse_args()
    set_cpu_threads(args.threads)

    folded = fold_motion(read_bvh(CLIP), load_selection(CONFIG))
    skeleton = folded.skeleton
    device = torch.device(args.device)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    print(f"FK on the CMU skeleton ({skeleton.num_joints} joints), device {device}, torch {torch.__version__},"
          f" {args.threads} CPU thread(s), median of {args.repeats} runs;"
          f" load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"| {'poses':>6} | {'dtype':>7} | {'wall ms':>8} | {'CPU ms':>7} | {'poses/s (wall)':>14} |")
    print(f"| {'-' * 6} | {'-' * 7} | {'-' * 8} | {'-' * 7} | {'-' * 14} |")
    for dtype in (torch.float32, torch.float64):
        for batch in args.batches:
            index = torch.arange(batch) % folded.local_rotations.shape[0]
            rotations = folded.local_rotations[index].to(device=device, dtype=dtype)
            root = folded.root_positions[index].to(device=device, dtype=dtype)
            offsets = torch.as_tensor(skeleton.offsets, device=device, dtype=dtype)
            with torch.inference_mode():
                wall, cpu = time_call(lambda: forward_kinematics(rotations, root, offsets, skeleton.parents), args.repeats, sync)
            print(f"| {batch:>6} | {str(dtype).replace('torch.', ''):>7} | {wall * 1e3:>8.3f} | {cpu * 1e3:>7.3f} | {batch / wall:>14,.0f} |")


if __name__ == "__main__":
    main()
