"""What the benchmark scripts share: the machine's description and server subprocesses.

Imported by the ``bench_*.py`` scripts beside it (run as ``python benchmarks/bench_X.py``,
so this folder is on ``sys.path``).
"""
from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Optional

REPO = Path(__file__).resolve().parents[1]
# "protores: listening on HOST:PORT" (or any other server's "NAME: listening on ...").
LISTENING = re.compile(r"^\S+: listening on (\S+)$")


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
    """``protores serve --port 0 ARGS`` with this interpreter."""
    return [sys.executable, "-m", "protores.cli", "serve", "--port", "0", *args]


class ServerProcess:
    """A server subprocess whose first stdout line is ``NAME: listening on HOST:PORT``;
    ``address`` is ``HOST:PORT``. Its stderr is discarded (benchmarks print tables)."""

    def __init__(self, command: List[str], env: Optional[Dict[str, str]] = None, cwd: Path = REPO,
                 stop_timeout: float = 30.0):
        self.stop_timeout = stop_timeout
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                        env=dict(os.environ, PYTHONUNBUFFERED="1", **(env or {})), cwd=str(cwd))
        line = self.process.stdout.readline().strip()
        match = LISTENING.match(line)
        if not match:
            self.process.kill()
            raise SystemExit(f"{' '.join(command[2:])} did not start (first line {line!r})")
        self.address = match.group(1)

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(self.stop_timeout)


def checkout(rev: str, directory: Path) -> Path:
    """The files of git revision ``rev`` in ``directory`` (git archive: the repository is not touched)."""
    directory.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(directory)], input=archive, check=True)
    return directory
