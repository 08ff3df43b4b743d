"""``protores data``: build pose datasets from BVH motion capture, and describe them.

    protores data build --bvh DIR --out DIR [--fps F] [--fraction P] [--joints CONFIG]
                        [--seed S] [--scale S] [--threads T]
    protores data info DIR
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from protores.errors import ProtoresError
from protores.jsonfile import read_json

from .dataset import SPLITS, load_split
from .dataset_builder import BuildOptions, build_dataset


def configure_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="data_command", metavar="SUBCOMMAND")
    sub.required = True
    build = sub.add_parser(
        "build",
        help="import a folder of BVH files into a dataset folder",
        description="Import every .bvh under --bvh (recursively, sorted), keep the joints of"
        " --joints (folding the others exactly), resample to --fps, split by clip 80/10/10"
        " with --seed, drop exact duplicate frames, keep a random --fraction of frames, and"
        " write skeleton.json, manifest.json and train/val/test.npz into --out.",
    )
    build.add_argument("--bvh", required=True, type=Path, help="folder of .bvh files (searched recursively)")
    build.add_argument("--out", required=True, type=Path, help="dataset folder to write (replaced on success)")
    build.add_argument("--fps", type=float, default=None, help="target frame rate (default: keep the source rate)")
    build.add_argument("--fraction", type=float, default=1.0, help="share of each split's frames to keep (default 1)")
    build.add_argument("--joints", type=Path, default=None, help="joint selection config (default: keep every joint)")
    build.add_argument("--seed", type=int, default=0, help="seed of the clip split and frame choice (default 0)")
    build.add_argument("--scale", type=float, default=None, help="file units to metres (default: the config's scale, else 1)")
    build.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    build.add_argument("--quiet", action="store_true", help="no progress bar")
    info = sub.add_parser("info", help="print a dataset folder's joints and frame counts",
                          description="Print a dataset folder's clip, joint and frame counts per split and its"
                          " joint names (from its manifest.json), checking every split file on the way.")
    info.add_argument("data_dir", type=Path, help="dataset folder made by 'protores data build'")


def run(args: argparse.Namespace) -> int:
    if args.data_command == "build":
        return _run_build(args)
    return _run_info(args)


def _run_build(args: argparse.Namespace) -> int:
    from protores.cpu_threads import set_cpu_threads

    if args.threads < 1:
        raise ProtoresError(f"--threads must be at least 1, got {args.threads}")
    set_cpu_threads(args.threads)
    options = BuildOptions(
        bvh_dir=args.bvh,
        out_dir=args.out,
        joints=args.joints,
        fps=args.fps,
        fraction=args.fraction,
        seed=args.seed,
        scale=args.scale,
        progress=not args.quiet,
    )
    # Recorded without --out, --threads and --quiet, which do not change the contents, so
    # the same inputs and seed give a byte-identical manifest wherever it is written.
    recorded = ["protores", "data", "build", "--bvh", str(args.bvh)]
    for flag, value in (("--fps", args.fps), ("--joints", args.joints), ("--scale", args.scale)):
        if value is not None:
            recorded += [flag, f"{value:g}" if isinstance(value, float) else str(value)]
    if args.fraction != 1.0:
        recorded += ["--fraction", f"{args.fraction:g}"]
    recorded += ["--seed", str(args.seed)]
    start = time.perf_counter()
    manifest = build_dataset(options, command=shlex.join(recorded))
    seconds = time.perf_counter() - start
    print(_summary(args.out, manifest))
    print(f"built in {seconds:.1f} s")
    return 0


def _summary(data_dir: Path, manifest: dict) -> str:
    lines = [
        f"{data_dir}: {manifest['num_clips']} clips, {manifest['num_joints']} joints,"
        f" {manifest['source_frames_total']} source frames, {manifest['duplicates_dropped']} exact duplicates dropped",
        f"  resampling: {manifest['resampling']}",
    ]
    for split in SPLITS:
        stats = manifest["splits"][split]
        lines.append(f"  {split:<5} {stats['clips']:>4} clips {stats['frames']:>8} frames")
    lines.append("  joints: " + " ".join(manifest["joint_names"]))
    turned = [c for c in manifest["clips"] if c.get("canonicalised_parent_turn_deg")]
    if turned:
        angles = sorted({f"{joint} {angle:g} deg" for c in turned for joint, angle in c["canonicalised_parent_turn_deg"].items()})
        lines.append(
            f"  {len(turned)} clip(s) put on the common skeleton by turning a parent's frame ({', '.join(angles)}):"
            f" {' '.join(c['file'] for c in turned)}"
        )
    duplicated = [c for c in manifest["clips"] if c["duplicates_dropped"]]
    if duplicated:
        lines.append("  duplicates dropped per clip: " + " ".join(f"{c['file']}={c['duplicates_dropped']}" for c in duplicated))
    return "\n".join(lines)


def _run_info(args: argparse.Namespace) -> int:
    # load_split validates every split file, so info also checks the folder.
    for split in SPLITS:
        load_split(args.data_dir, split)
    manifest = read_json(args.data_dir / "manifest.json",
                         missing_hint="is this a folder made by 'protores data build'?")
    print(_summary(args.data_dir, manifest))
    return 0


if __name__ == "__main__":  # pragma: no cover
    from protores.cli import main

    sys.exit(main(["data"] + sys.argv[1:]))
