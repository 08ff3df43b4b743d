"""``protores serve --processes N``: N server processes sharing one port (Linux only).

One Python process serves from one core (the GIL), so this runs N ordinary servers,
each with its own model and ``--threads`` torch threads, listening on the same port with
``SO_REUSEPORT``: the kernel spreads incoming connections over them, and a connection —
with every call and stream on it — stays with the worker that accepted it.

The parent (this module's :func:`serve_processes`) loads no model. It

* checks the options once and that the port is free with an ordinary bind, so a port in
  use is still one error line and exit 2 (with ``SO_REUSEPORT`` alone, a second group
  started on the same port would silently share it);
* keeps a *reservation* on the port: a socket bound with ``SO_REUSEPORT`` that never
  listens, so it takes no connections, the port chosen for ``--port 0`` stays this
  group's, and every worker binds that one port;
* starts the workers (``python -m protores.service.processes``, the configuration as
  JSON on stdin, so a token stays out of the process list) and prints the one line
  ``protores: listening on HOST:PORT`` only when all of them are ready;
* forwards SIGINT/SIGTERM to the workers (each drains within ``--grace``), waits for
  them, and exits 0 when all stopped cleanly.

If a worker dies while serving, the parent logs it, stops the others gracefully and exits
1 rather than restarting it: its streams are gone either way, and a crash loop should be
visible to whatever supervises the service (systemd, Kubernetes), which restarts the
whole group. Workers get SIGTERM if the parent dies (``PR_SET_PDEATHSIG``), so none is
left behind.
"""
from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import json
import logging
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import List, Optional

from ..errors import ProtoresError
from .config import ServiceConfig, check_config, format_address, probe_port
from .lifecycle import serve

__all__ = ["serve_processes"]

log = logging.getLogger("protores.service")

READY_PREFIX = "protores: listening on "
ERROR_PREFIX = "protores: error: "
STOP_SIGNALS = {signal.SIGTERM, signal.SIGINT}
# How long workers get beyond --grace to finish stopping before they are killed.
STOP_MARGIN_S = 15.0
PR_SET_PDEATHSIG = 1


def serve_processes(config: ServiceConfig) -> int:
    """Run ``config.processes`` workers on one port until SIGINT/SIGTERM; the exit status."""
    check_config(config)
    received: List[int] = []
    previous = {signum: signal.getsignal(signum) for signum in STOP_SIGNALS}
    with _reserve_port(config.host, config.port) as port:
        for signum in STOP_SIGNALS:  # record only, as in serve(): the main loop acts on it
            signal.signal(signum, lambda signum, frame: received.append(signum))
        address = format_address(config.host, port)
        worker_config = dataclasses.replace(config, port=port, processes=1)
        group = _WorkerGroup(worker_config, config.processes)
        log.info("protores serve: started %d processes on %s (pids %s); each loads the model",
                 config.processes, address, ", ".join(str(worker.pid) for worker in group.workers))
        try:
            status = group.supervise(received, announce=lambda: print(f"{READY_PREFIX}{address}", flush=True))
        finally:
            group.kill_leftovers()
    if group.error is not None:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        raise ProtoresError(group.error)
    # Stopped: late signals must not turn the exit status into death by signal.
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    log.info("protores serve: stopped")
    return status


@contextlib.contextmanager
def _reserve_port(host: str, port: int):
    """Check that ``host:port`` is free, then hold it (``SO_REUSEPORT``, not listening)."""
    address = format_address(host, port)
    busy = ProtoresError(f"cannot listen on {address} (address in use or not available)")
    # An ordinary bind, as a single-process server makes: it fails if anyone listens on
    # the port, another --processes group included. For port 0 it picks the port.
    family, sockaddr = probe_port(host, port)
    reservation = socket.socket(family, socket.SOCK_STREAM)
    try:
        reservation.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        reservation.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        try:
            reservation.bind(sockaddr)
        except OSError:  # taken in the moment between the probe and here
            raise busy from None
        yield sockaddr[1]
    finally:
        reservation.close()


class _Worker:
    """One ``protores serve`` worker process and the lines it reports on stdout."""

    def __init__(self, index: int, config: ServiceConfig, events: "queue.Queue"):
        self.index = index
        self.ready = False
        self.finished = False
        # Started with SIGINT/SIGTERM blocked (the mask is inherited): a stop that comes
        # before the worker's handler is installed waits for it instead of killing it.
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "protores.service.processes"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        spec = {"index": index, "parent": os.getpid(), "config": dataclasses.asdict(config)}
        self.process.stdin.write(json.dumps(spec))
        self.process.stdin.close()
        self.reader = threading.Thread(target=self._read_reports, args=(events,), daemon=True,
                                       name=f"protores-worker-{index}")
        self.reader.start()

    @property
    def pid(self) -> int:
        return self.process.pid

    def _read_reports(self, events: "queue.Queue") -> None:
        for line in self.process.stdout:
            events.put((self, line.rstrip("\n")))

    def signal_stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)


class _WorkerGroup:
    """The workers of one port: started together, announced together, stopped together."""

    def __init__(self, config: ServiceConfig, count: int):
        self.grace = config.grace
        self.events: "queue.Queue" = queue.Queue()
        self.workers: List[_Worker] = []
        self.error: Optional[str] = None  # a worker's start-up error, reported once
        self.failed = False
        self._stop_deadline: Optional[float] = None
        for index in range(1, count + 1):
            self.workers.append(_Worker(index, config, self.events))

    def supervise(self, received: List[int], announce) -> int:
        """Announce once all are ready; stop all on a signal, an error or a death."""
        announced = False
        while not all(worker.finished for worker in self.workers):
            if received and self._stop_deadline is None:
                log.info("protores serve: stopping %d processes (grace %.1f s)", len(self.workers), self.grace)
                self._stop_all()
            self._take_reports()
            self._notice_exits()
            if not announced and self._stop_deadline is None and all(w.ready for w in self.workers):
                announce()
                announced = True
            if self._stop_deadline is not None and time.monotonic() > self._stop_deadline:
                log.error("protores serve: workers still running %.0f s after the grace period; killing them",
                          STOP_MARGIN_S)
                self.failed = True
                break
        return 1 if self.failed else 0

    def _take_reports(self, wait: float = 0.1) -> None:
        """Handle what the workers reported, waiting up to ``wait`` s for the first line."""
        try:
            reports = [self.events.get(timeout=wait)]
        except queue.Empty:
            return
        with contextlib.suppress(queue.Empty):
            while True:
                reports.append(self.events.get_nowait())
        for worker, line in reports:
            self._take_report(worker, line)

    def _take_report(self, worker: _Worker, line: str) -> None:
        if line.startswith(READY_PREFIX):
            worker.ready = True
        elif line.startswith(ERROR_PREFIX) and self.error is None:
            self.error = line[len(ERROR_PREFIX):]
            self._stop_all()

    def _notice_exits(self) -> None:
        for worker in self.workers:
            status = worker.process.poll()
            if status is None or worker.finished:
                continue
            worker.finished = True
            # Its last lines first: an exit after reporting an error is that error.
            worker.reader.join(1.0)
            self._take_reports(wait=0.0)
            if self._stop_deadline is None:
                # Died on its own: its connections and streams are gone; stop the rest.
                when = "while serving" if worker.ready else "while starting"
                log.error("protores serve: worker %d (pid %d) exited %s with status %d; stopping the others",
                          worker.index, worker.pid, when, status)
                self.failed = True
                self._stop_all()
            elif status != 0 and self.error is None:
                log.error("protores serve: worker %d (pid %d) stopped with status %d",
                          worker.index, worker.pid, status)
                self.failed = True

    def _stop_all(self) -> None:
        if self._stop_deadline is None:
            self._stop_deadline = time.monotonic() + self.grace + STOP_MARGIN_S
        for worker in self.workers:
            worker.signal_stop()

    def kill_leftovers(self) -> None:
        """No worker outlives the parent, whatever went wrong above."""
        for worker in self.workers:
            if worker.process.poll() is None:
                worker.process.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                worker.process.wait(10)


# ---------------------------------------------------------------------------- worker side
def _die_with_parent(parent_pid: int) -> bool:
    """Ask for SIGTERM when the parent dies; False if it is already gone."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM))
    return os.getppid() == parent_pid


def _worker_main() -> int:
    spec = json.loads(sys.stdin.read())
    logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                        format=f"[worker {spec['index']} pid {os.getpid()}] %(message)s")
    if not _die_with_parent(spec["parent"]):
        return 0
    config = ServiceConfig(**spec["config"])
    try:
        return serve(config, reuse_port=True,
                     announce=lambda address: print(f"{READY_PREFIX}{address}", flush=True))
    except ProtoresError as exc:
        # To the parent, which reports the first such error once for the whole group.
        print(f"{ERROR_PREFIX}{exc}", flush=True)
        return 2


if __name__ == "__main__":
    sys.exit(_worker_main())
