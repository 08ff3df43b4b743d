"""One server process's life: start, announce, serve until SIGINT/SIGTERM, drain, exit.

Everything runs on one asyncio loop on the main thread (the batcher's worker thread
aside); the stop signals are handlers on that loop (``loop.add_signal_handler``).
When ready it calls ``announce(address)`` (``protores serve`` prints exactly one line,
``protores: listening on HOST:PORT``). A signal stops it gracefully: health turns
NOT_SERVING, new calls are refused, calls in progress get ``--grace`` seconds, exit 0.
A signal during start-up (the model loading) is a clean exit 0 too.
"""
from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import os
import signal
import sys

from .config import ServiceConfig
from .server import start_server

__all__ = ["serve", "STOP_SIGNALS"]

log = logging.getLogger("protores.service")

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def serve(config: ServiceConfig, announce, reuse_port: bool = False) -> int:
    """Serve until SIGINT/SIGTERM; ``announce(address)`` once ready. Returns the exit status."""
    clean = asyncio.run(_serve(config, announce, reuse_port))
    log.info("protores serve: stopped")
    if not clean:
        # A server that did not stop in time must not hold the exit up.
        logging.shutdown()
        sys.stdout.flush()
        os._exit(0)
    return 0


async def _serve(config: ServiceConfig, announce, reuse_port: bool) -> bool:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    # Installed before the model loads: a signal meanwhile is held (the loop's wakeup
    # fd) until the loop runs again, then stops the server cleanly.
    for signum in STOP_SIGNALS:
        try:
            loop.add_signal_handler(signum, stop.set)
        except NotImplementedError:  # Windows' event loops: a plain handler hands it to the loop
            signal.signal(signum, lambda *_: loop.call_soon_threadsafe(stop.set))
    try:
        if hasattr(signal, "pthread_sigmask"):
            # A --processes supervisor starts its workers with these blocked, so that a
            # stop arriving before this point is held for the handler rather than killing them.
            signal.pthread_sigmask(signal.SIG_UNBLOCK, set(STOP_SIGNALS))
        running = await start_server(config, reuse_port=reuse_port)
        # What is alive after start-up (torch, the model, the warm-up) lives as long as the
        # process: out of the collector's sight, so that a full collection scans only
        # what serving allocates (it scanned the ~100k start-up objects: a 50 ms pause).
        gc.collect()
        gc.freeze()
        if stop.is_set():
            log.info("protores serve: stop requested during start-up; stopping")
            return await running.stop(0.0)
        info = running.servicer.info
        log.info("protores serve: model %s, %d joints, max batch %d, refine default %d%s%s",
                 info.model_id, info.num_joints, config.max_batch, config.default_refine_iterations,
                 ", TLS" if config.tls_cert else "", ", token required" if config.token else "")
        announce(running.address)
        await stop.wait()
        log.info("protores serve: stopping (grace %.1f s)", config.grace)
        return await running.stop(config.grace)
    finally:
        # Stopping or stopped: late signals must not turn exit 0 into death by signal
        # while the interpreter shuts down (it restores default handlers, but keeps "ignore").
        for signum in STOP_SIGNALS:
            with contextlib.suppress(NotImplementedError):
                loop.remove_signal_handler(signum)
            signal.signal(signum, signal.SIG_IGN)
