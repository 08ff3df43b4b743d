"""BVH import speed on the shared datasets: parsing alone, and the whole dataset build.

For each dataset it times (wall and process CPU seconds):

* parse: reading every file and parsing it into a channel array (``read_bvh``);
* build: ``build_dataset`` end to end, exactly what ``protores data build`` runs
  (parse, resample, fold, FK, split, dedupe, write), into a temporary folder.

    python benchmarks/bench_import.py --threads 1
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import torch

from protores.cpu_threads import set_cpu_threads
from protores_training.bvh import read_bvh
from protores_training.dataset_builder import BuildOptions, build_dataset

REPO = Path(__file__).resolve().parents[1]
MOCAP = REPO.parent / "shared" / "mocap"
CONFIGS = REPO / "training" / "protores_training" / "configs"
DATASETS = {
    "cmu-daz @ 30 fps": (MOCAP / "cmu-daz", CONFIGS / "cmu.json", 30.0),
    "bandai-1 (30 fps)": (MOCAP / "bandai-1" / "data", CONFIGS / "bandai.json", None),
}


def timed(fn):
    start, start_cpu = time.perf_counter(), time.process_time()
    result = fn()
    return result, time.perf_counter() - start, time.process_time() - start_cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    parser.add_argument("--only", choices=list(DATASETS), default=None)
    args = parser.parse_args()
    set_cpu_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s); load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"| {'dataset':<18} | {'step':<5} | {'files':>5} | {'MB':>6} | {'source frames':>13} | {'output frames':>13} | {'wall s':>6} | {'CPU s':>6} |")
    print(f"| {'-' * 18} | {'-' * 5} | {'-' * 5} | {'-' * 6} | {'-' * 13} | {'-' * 13} | {'-' * 6} | {'-' * 6} |")
    for name, (folder, config, fps) in DATASETS.items():
        if args.only and name != args.only:
            continue
        files = sorted(folder.rglob("*.bvh"))
        megabytes = sum(f.stat().st_size for f in files) / 1e6
        motions, wall, cpu = timed(lambda: [read_bvh(f).num_frames for f in files])
        source_frames = sum(motions)
        print(f"| {name:<18} | parse | {len(files):>5} | {megabytes:>6.1f} | {source_frames:>13,} | {'-':>13} | {wall:>6.1f} | {cpu:>6.1f} |")
        with tempfile.TemporaryDirectory() as tmp:
            options = BuildOptions(bvh_dir=folder, out_dir=Path(tmp) / "out", joints=config, fps=fps, progress=False)
            manifest, wall, cpu = timed(lambda: build_dataset(options))
        frames = sum(s["frames"] for s in manifest["splits"].values())
        print(f"| {name:<18} | build | {len(files):>5} | {megabytes:>6.1f} | {source_frames:>13,} | {frames:>13,} | {wall:>6.1f} | {cpu:>6.1f} |")


if __name__ == "__main__":
    main()
