"""Start ``protores serve`` as a child process and wait until it accepts calls.

``protores serve`` prints one line on stdout once it is ready, ``protores: listening on
HOST:PORT`` (its port, also with ``--port 0``), and nothing else there; its log goes to
stderr. :class:`ServerProcess` starts a command, reads that first line and keeps the
stderr for when something went wrong. Only the command line and that line are relied on,
so it starts any revision of the server, or any server that announces itself as ``NAME:
listening on HOST:PORT``. The tests and the benchmarks start their servers with it.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

__all__ = ["READY_LINE", "ServerProcess", "ServerStartError", "serve_command"]

# The ready line: "protores: listening on 127.0.0.1:50051" (group 1 the name, 2 the
# host, 3 the port).
READY_LINE = re.compile(r"^(\S+): listening on (\S+):(\d+)$")


class ServerStartError(RuntimeError):
    """The server exited, or printed something else, before its ready line."""


def serve_command(*args: str, python: Optional[str] = None) -> List[str]:
    """``python -m protores.cli serve ARGS`` (this interpreter unless ``python`` is given)."""
    return [python or sys.executable, "-m", "protores.cli", "serve", *args]


class ServerProcess:
    """A started server: ``address`` (``HOST:PORT``), ``host``, ``port``, ``process``
    (the :class:`subprocess.Popen`), ``stdout_lines`` (the ready line), ``stderr_text()``,
    ``alive()`` and ``stop()``.

    Args:
        command: the full command line (:func:`serve_command` makes the usual one).
        env: variables set on top of this process's environment, ``None`` to unset one
            (and ``PYTHONUNBUFFERED=1``, so the ready line is not held in a buffer).
        cwd: the working directory.
        startup_timeout: seconds to wait for the ready line.
        stop_timeout: seconds :meth:`stop` waits after SIGTERM before it kills.

    Raises :class:`ServerStartError` ("server did not start: STDERR") if the ready line
    does not come; the child is killed first.
    """

    def __init__(self, command: Sequence[str], env: Optional[Dict[str, Optional[str]]] = None,
                 cwd: Union[str, Path, None] = None, startup_timeout: float = 60.0, stop_timeout: float = 20.0):
        self.command = list(command)
        self.stop_timeout = stop_timeout
        child_env = dict(os.environ, PYTHONUNBUFFERED="1")
        for name, value in (env or {}).items():
            if value is None:
                child_env.pop(name, None)
            else:
                child_env[name] = value
        self.process = subprocess.Popen(self.command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                        env=child_env, cwd=None if cwd is None else str(cwd))
        self._stderr: List[str] = []
        # Drained all along, so a chatty server never blocks on a full pipe.
        self._stderr_thread = threading.Thread(target=self._drain_stderr, daemon=True)
        self._stderr_thread.start()
        self.stdout_lines: List[str] = []
        self.name, self.host, self.port = self._wait_for_ready_line(startup_timeout)

    def _drain_stderr(self) -> None:
        for line in self.process.stderr:
            self._stderr.append(line)

    def _wait_for_ready_line(self, timeout: float):
        box = {}
        reader = threading.Thread(target=lambda: box.update(line=self.process.stdout.readline()), daemon=True)
        reader.start()
        reader.join(timeout)
        line = box.get("line", "")
        match = READY_LINE.match(line.rstrip("\n"))
        if not match:
            self.process.kill()
            self.process.wait(10)
            self._stderr_thread.join(5)
            said = f" (its first line: {line!r})" if line else ""
            raise ServerStartError(f"server did not start{said}: {self.stderr_text()}")
        self.stdout_lines.append(line)
        return match.group(1), match.group(2), int(match.group(3))

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def stderr_text(self) -> str:
        """What the server wrote on stderr so far."""
        time.sleep(0.05)  # let the drain catch up with what was just written
        return "".join(self._stderr)

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout: Optional[float] = None) -> int:
        """SIGTERM (a graceful drain), then a kill after ``timeout`` seconds (default
        ``stop_timeout``); returns the exit status."""
        if self.alive():
            self.process.terminate()
        try:
            return self.process.wait(self.stop_timeout if timeout is None else timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait(10)
