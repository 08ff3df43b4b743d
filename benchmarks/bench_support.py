"""What the benchmark scripts share: the machine's description, and server subprocesses
(:class:`ServerProcess`, from :mod:`protores.server_process`).

Imported by the ``bench_*.py`` scripts beside it (run as ``python benchmarks/bench_X.py``,
so this folder is on ``sys.path``).
"""
from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import List

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "server"))  # this checkout's runtime, installed or not

from protores.server_process import ServerProcess, serve_command as protores_serve_command  # noqa: E402

__all__ = ["REPO", "ServerProcess", "checkout", "cpu_model", "load_average", "serve_command"]


def cpu_model() -> str:
    """``lscpu``'s model name (what a figure's machine was), or the best fallback."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown CPU"


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, e.g. ``"1.54 2.74 4.27"``."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def serve_command(*args: str) -> List[str]:
    """``protores serve --port 0 ARGS`` with this interpreter (for :class:`ServerProcess`)."""
    return protores_serve_command("--port", "0", *args)


def checkout(rev: str, directory: Path) -> Path:
    """The files of git revision ``rev`` in ``directory`` (git archive: the repository is not touched)."""
    directory.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(directory)], input=archive, check=True)
    return directory
