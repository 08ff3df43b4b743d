"""Shared helpers of the service tests: start a real ``protores serve`` process.

The server runs as a subprocess (``python -m protores.cli serve --port 0 ...``) on
loopback; :func:`start_server` reads its one ``protores: listening on HOST:PORT`` line.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import List, Optional, Sequence

from protores.checkpoint import DEFAULT_CHECKPOINT

REPO = Path(__file__).resolve().parents[1]
LISTENING = re.compile(r"^protores: listening on (\S+):(\d+)$")


def shipped_checkpoint() -> Path:
    """The shipped model; the end-to-end tests are about it, so it must exist."""
    assert DEFAULT_CHECKPOINT.exists(), f"the shipped model {DEFAULT_CHECKPOINT} is missing"
    return DEFAULT_CHECKPOINT


class ServerProcess:
    """A running ``protores serve``; ``address``, ``port``, ``stderr_text()``, ``stop()``."""

    def __init__(self, args: List[str], startup_timeout: float = 60.0,
                 launcher: Sequence[str] = ("-m", "protores.cli"), env: Optional[dict] = None):
        """``launcher``: the ``python`` arguments before ``serve`` (see ``runtime_only``);
        ``env``: extra environment variables."""
        env = dict(os.environ, PYTHONUNBUFFERED="1", **(env or {}))
        env.setdefault("OMP_NUM_THREADS", "1")
        env.pop("PROTORES_TOKEN", None)  # tests pass --token themselves
        self.process = subprocess.Popen(
            [sys.executable, *launcher, "serve", *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=str(REPO),
        )
        self._stderr: List[str] = []
        self._stderr_thread = threading.Thread(target=self._drain_stderr, daemon=True)
        self._stderr_thread.start()
        self.stdout_lines: List[str] = []
        self.host, self.port = self._wait_for_listening(startup_timeout)

    def _drain_stderr(self) -> None:
        for line in self.process.stderr:
            self._stderr.append(line)

    def _wait_for_listening(self, timeout: float):
        box = {}

        def read():
            line = self.process.stdout.readline()
            box["line"] = line

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        reader.join(timeout)
        line = box.get("line", "")
        if not line:
            self.process.kill()
            self.process.wait(10)
            raise RuntimeError(f"server did not start: {self.stderr_text()}")
        self.stdout_lines.append(line)
        match = LISTENING.match(line.rstrip("\n"))
        assert match, f"unexpected first stdout line {line!r}"
        return match.group(1), int(match.group(2))

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def stderr_text(self) -> str:
        time.sleep(0.05)
        return "".join(self._stderr)

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout: float = 20.0) -> int:
        if self.alive():
            self.process.terminate()
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait(10)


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
