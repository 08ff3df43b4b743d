"""The ``protores serve`` command: its flags (:mod:`.config`) and what it runs.

One process (:mod:`.lifecycle`), or with ``--processes N`` (N > 1, Linux) N of them on
one port under a supervisor (:mod:`.processes`).
"""
from __future__ import annotations

import argparse
import logging
import sys

from .config import config_from_args, configure_parser

__all__ = ["configure_parser", "run"]

READY_LINE = "protores: listening on {address}"


def run(args: argparse.Namespace) -> int:
    """Run ``protores serve`` with parsed ``args``; the exit status."""
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    config = config_from_args(args)
    if config.processes > 1:
        from .processes import serve_processes

        return serve_processes(config)
    from .lifecycle import serve

    return serve(config, announce=lambda address: print(READY_LINE.format(address=address), flush=True))
