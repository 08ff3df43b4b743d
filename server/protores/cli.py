"""The ``protores`` command.

Each subcommand lives in its own module exposing ``configure_parser(parser)`` and
``run(args) -> int``; only the chosen one is imported, so ``protores serve`` never pays
for the training stack and ``protores --help`` is instant.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import List, Optional

from . import __version__
from .errors import ProtoresError

# name -> (module, one-line help)
COMMANDS = {
    "data": ("protores_training.data_cli", "build training datasets from BVH motion capture"),
    "train": ("protores_training.train", "train a ProtoRes model (or a baseline)"),
    "bench": ("protores_training.benchmark_files", "make frozen benchmark files from a dataset split"),
    "eval": ("protores_training.evaluate", "score checkpoints and baselines on benchmark files"),
    "serve": ("protores.service.server", "serve a model over gRPC (the shipped model by default)"),
    "solve": ("protores.solve_cli", "solve a pose for effectors in a JSON file via a server"),
    "render": ("protores.render", "draw a solved pose and its effectors to a PNG"),
}


def _top_level_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="protores",
        description="ProtoRes: learned full-body inverse kinematics.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="commands:\n"
        + "\n".join(f"  {name:<8} {help_}" for name, (_, help_) in COMMANDS.items())
        + "\n\nRun 'protores COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"protores {__version__}")
    parser.add_argument("command", nargs="?", choices=list(COMMANDS), metavar="COMMAND")
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    top = _top_level_parser()
    if not argv or argv[0] not in COMMANDS:
        args, _ = top.parse_known_args(argv)
        top.print_help()
        return 0 if not argv or argv[0] in ("-h", "--help") else 2
    name, rest = argv[0], argv[1:]
    module_name, help_ = COMMANDS[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        print(f"protores {name}: error: this command is unavailable ({exc})", file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(prog=f"protores {name}", description=help_)
    module.configure_parser(parser)
    args = parser.parse_args(rest)
    try:
        return int(module.run(args) or 0)
    except ProtoresError as exc:
        print(f"protores {name}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"protores {name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
