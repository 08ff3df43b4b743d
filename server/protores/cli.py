"""The ``protores`` command.

Each subcommand lives in its own module exposing ``configure_parser(parser)`` and
``run(args) -> int``; only the chosen one is imported, so ``protores serve`` never pays
for the training stack and ``protores --help`` is instant.

The runtime's own commands (``serve``, ``solve``, ``render``) are listed here. Other
packages add commands through the entry-point group ``protores.commands``: each entry
names a :class:`Command` (the training package declares ``data``, ``train``, ``evalset``
and ``eval`` this way in ``pyproject.toml``), so the runtime never names their modules.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass
from importlib import metadata
from typing import Dict, List, Optional

from . import __version__
from .errors import ProtoresError

__all__ = ["Command", "COMMANDS", "COMMAND_GROUP", "TRAINING_COMMANDS", "available_commands", "main"]

COMMAND_GROUP = "protores.commands"


@dataclass(frozen=True)
class Command:
    """A subcommand: ``module`` exposes ``configure_parser(parser)`` and ``run(args)``."""

    module: str
    help: str


COMMANDS: Dict[str, Command] = {
    "serve": Command("protores.service.command", "serve a model over gRPC (the shipped model by default)"),
    "solve": Command("protores.solve_cli", "solve a pose for effectors in a JSON file via a server"),
    "render": Command("protores.render", "draw a solved pose and its effectors to a PNG"),
}

# Commands the training package provides; named only to explain their absence.
TRAINING_COMMANDS = ("data", "train", "evalset", "eval")
_TRAINING_MISSING = ("this command comes with the training package, which is not installed or not "
                     "registered: install the repository with  pip install -e '.[train]'  (re-run it "
                     "after updating an older install so the package's commands are registered)")

# Optional packages a command may import lazily -> the extras that provide them.
_OPTIONAL_PACKAGES = {
    "matplotlib": ("render", "train"),
    "tqdm": ("train",),
    "grpc_health": ("service-extras",),
    "grpc_reflection": ("service-extras",),
}


def _group_entry_points(group: str):
    """Entry points of ``group``; Python 3.9's ``entry_points()`` is a dict, 3.10+ selects."""
    found = metadata.entry_points()
    if hasattr(found, "select"):
        return list(found.select(group=group))
    return list(found.get(group, ()))


def _plugin_commands() -> Dict[str, Command]:
    """Commands registered under :data:`COMMAND_GROUP` (first of a duplicated name wins)."""
    commands: Dict[str, Command] = {}
    for entry in _group_entry_points(COMMAND_GROUP):
        if entry.name in COMMANDS or entry.name in commands:
            continue
        try:
            command = entry.load()
        except (ImportError, AttributeError):  # declared by an install whose code is gone
            continue
        # By shape, not isinstance: under ``python -m protores.cli`` this module is
        # ``__main__`` and the plugin's ``Command`` is another copy of the class.
        module, help_ = getattr(command, "module", None), getattr(command, "help", None)
        if isinstance(module, str) and isinstance(help_, str):
            commands[entry.name] = Command(module, help_)
    return commands


def available_commands() -> Dict[str, Command]:
    """Every command this installation has: the training package's in workflow order (data,
    train, evalset, eval), any other plugin's by name, then the runtime's."""
    plugins = _plugin_commands()
    ordered = {name: plugins.pop(name) for name in TRAINING_COMMANDS if name in plugins}
    ordered.update(sorted(plugins.items()))
    ordered.update(COMMANDS)
    return ordered


def _top_level_parser(commands: Dict[str, Command]) -> argparse.ArgumentParser:
    lines = [f"  {name:<8} {command.help}" for name, command in commands.items()]
    missing = [name for name in TRAINING_COMMANDS if name not in commands]
    if missing:
        lines.append(f"  ({', '.join(missing)}: need the training package: pip install -e '.[train]')")
    parser = argparse.ArgumentParser(
        prog="protores",
        description="ProtoRes: learned full-body inverse kinematics.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="commands:\n" + "\n".join(lines) + "\n\nRun 'protores COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"protores {__version__}")
    parser.add_argument("command", nargs="?", choices=list(commands), metavar="COMMAND")
    return parser


def _missing_optional(exc: ImportError) -> Optional[str]:
    """A clear sentence when ``exc`` is a missing optional package, else ``None``."""
    name = (getattr(exc, "name", None) or "").split(".")[0]
    extras = _OPTIONAL_PACKAGES.get(name)
    if extras is None:
        return None
    listed = " or ".join(f"'protores[{extra}]'" for extra in extras)
    return f"this needs the Python package {name!r}, which is not installed (install {listed})"


def main(argv: Optional[List[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # The runtime's own commands need no plugin look-up (serve never touches training).
    commands = COMMANDS if argv and argv[0] in COMMANDS else available_commands()
    if argv and argv[0] in TRAINING_COMMANDS and argv[0] not in commands:
        print(f"protores {argv[0]}: error: {_TRAINING_MISSING}", file=sys.stderr)
        return 2
    top = _top_level_parser(commands)
    if not argv or argv[0] not in commands:
        args, _ = top.parse_known_args(argv)
        top.print_help()
        return 0 if not argv or argv[0] in ("-h", "--help") else 2
    name, rest = argv[0], argv[1:]
    command = commands[name]
    try:
        module = importlib.import_module(command.module)
    except ImportError as exc:
        reason = _missing_optional(exc) or f"this command is unavailable ({exc})"
        print(f"protores {name}: error: {reason}", file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(prog=f"protores {name}", description=command.help)
    module.configure_parser(parser)
    args = parser.parse_args(rest)
    try:
        return int(module.run(args) or 0)
    except ProtoresError as exc:
        print(f"protores {name}: error: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:
        reason = _missing_optional(exc)
        if reason is None:
            raise
        print(f"protores {name}: error: {reason}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"protores {name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
