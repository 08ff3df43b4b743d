"""``protores evalset make``: write a frozen eval set (:mod:`.eval_set_maker`: the
paper's files; ``--scenarios editing``: :mod:`.scenario_maker`) and say what was written.

The editing-scenario maker is imported only when asked for.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from protores.errors import ProtoresError

from .eval_set_maker import DEFAULT_MAX_POSES, make_eval_set
from .eval_sets import INDEX_FILE, read_eval_json

__all__ = ["configure_parser", "run"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True
    make = sub.add_parser("make", help="write a frozen eval set (the accuracy test files 'protores eval' scores) from a dataset split",
                          description="Write a frozen eval set — accuracy test files (random, five-point, six-point,"
                          " look-at requests on poses of one dataset split, with their ground truth) and"
                          " eval_set.json — into --out; 'protores eval' scores solvers on them. With --scenarios editing:"
                          " the editing-scenario files instead (docs/evaluation.md).")
    make.add_argument("--data", required=True, help="dataset folder made by 'protores data build'")
    make.add_argument("--split", default="test", choices=("train", "val", "test"), help="split to draw poses from (default test)")
    make.add_argument("--out", required=True, help="output folder for the eval set")
    make.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    make.add_argument("--max-poses", type=int, default=None,
                      help=f"poses per file, a seeded subset when the split is larger (default {DEFAULT_MAX_POSES}; "
                           "with --scenarios: poses per sparse and unreachable file, default 200)")
    make.add_argument("--scenarios", choices=("editing",), default=None,
                      help="write the editing-scenario files instead (sparse, drag, unreachable, look-around; "
                           "protores_training.scenario_maker)")


def run(args: argparse.Namespace) -> int:
    if args.action == "make":
        if args.scenarios:
            from .scenario_maker import DEFAULT_SCENARIO_POSES, make_editing_eval_set


            max_poses = DEFAULT_SCENARIO_POSES if args.max_poses is None else args.max_poses
            written = make_editing_eval_set(args.data, args.out, split=args.split, seed=args.seed, max_poses=max_poses)
            index = read_eval_json(Path(args.out) / INDEX_FILE)
            print(f"wrote the {args.scenarios} scenarios ({len(written)} files from {index['num_poses']} poses) to {args.out}")
            for entry, path in zip(index["files"], written):
                print(f"  {path.name}  {entry['num_requests']} requests  {path.stat().st_size / 1024:.0f} KiB")
            return 0
        max_poses = DEFAULT_MAX_POSES if args.max_poses is None else args.max_poses
        written = make_eval_set(args.data, args.out, split=args.split, seed=args.seed, max_poses=max_poses)
        index = read_eval_json(Path(args.out) / INDEX_FILE)
        print(f"wrote an eval set of {len(written)} files ({index['num_poses']} poses each) to {args.out}")
        for path in written:
            print(f"  {path.name}  {path.stat().st_size / 1024:.0f} KiB")
        return 0
    raise ProtoresError(f"unknown action {args.action!r}")
