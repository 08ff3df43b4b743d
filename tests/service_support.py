"""Shared helpers of the service tests: start a real ``protores serve`` process.

The server runs as a subprocess (``python -m protores.cli serve --port 0 ...``) on
loopback, started by :mod:`protores.server_process`, which waits for its one
``protores: listening on HOST:PORT`` line.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import List, Optional, Sequence

from protores import server_process
from protores.checkpoint import DEFAULT_CHECKPOINT

REPO = Path(__file__).resolve().parents[1]


def shipped_checkpoint() -> Path:
    """The shipped model; the end-to-end tests are about it, so it must exist."""
    assert DEFAULT_CHECKPOINT.exists(), f"the shipped model {DEFAULT_CHECKPOINT} is missing"
    return DEFAULT_CHECKPOINT


class ServerProcess(server_process.ServerProcess):
    """``protores serve ARGS`` as the service tests run it (see
    :class:`protores.server_process.ServerProcess`): one torch thread unless ``env`` says
    otherwise, no token from the environment (tests pass ``--token`` themselves), the
    repository as working directory."""

    def __init__(self, args: List[str], startup_timeout: float = 60.0,
                 launcher: Sequence[str] = ("-m", "protores.cli"), env: Optional[dict] = None):
        """``launcher``: the ``python`` arguments before ``serve`` (see ``runtime_only``);
        ``env``: extra environment variables."""
        env = dict({"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"), "PROTORES_TOKEN": None}, **(env or {}))
        super().__init__([sys.executable, *launcher, "serve", *args], env=env, cwd=REPO,
                         startup_timeout=startup_timeout)


def self_signed_certificate(directory: Path):
    """``(cert.pem, key.pem)`` for localhost/127.0.0.1 via the ``openssl`` CLI, or None."""
    openssl = shutil.which("openssl")
    if openssl is None:
        return None
    cert, key = directory / "cert.pem", directory / "key.pem"
    subprocess.run(
        [openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
         "-keyout", str(key), "-out", str(cert), "-subj", "/CN=localhost",
         "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1"],
        check=True, capture_output=True,
    )
    return cert, key
