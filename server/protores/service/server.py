"""``protores serve``: the gRPC server around one :class:`~protores.solver.Solver`.

Assembles the gRPC server (grpc.aio, on one event-loop thread), the batching worker,
the servicer, the optional token check, TLS, message-size limits, and — when their
packages are installed — the standard health service and server reflection. When ready it prints exactly one line to stdout,
``protores: listening on HOST:PORT``. SIGINT/SIGTERM stop it gracefully: health turns
NOT_SERVING, new calls are refused, calls in progress get ``--grace`` seconds, exit 0.
With ``--processes N`` (N > 1, Linux) :mod:`.processes` runs N such servers on one port.
"""
from __future__ import annotations

import argparse
import asyncio
import ipaddress
import logging
import math
import os
import signal
import socket
import ssl
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import grpc
import grpc.aio

from ..errors import ProtoresError
from ..v1 import protores_pb2 as pb
from ..wire import SERVICE_NAME
from .batching import Batcher
from .servicer import PoseServicer, TokenInterceptor, pose_service_handler
from .validation import MAX_REFINE_ITERATIONS

__all__ = ["configure_parser", "run", "ServiceConfig", "RunningServer", "start_server",
           "DEFAULT_HOST", "DEFAULT_PORT", "SERVE_DEFAULT_REFINE_ITERATIONS"]

log = logging.getLogger("protores.service")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 50051
DEFAULT_MAX_BATCH = 64
# What a request's refine_iterations = 0 means unless `serve --default-refine-iterations N`
# says otherwise: off, because the network's answer is what the latency targets are for;
# clients ask per request (protores.refine.RECOMMENDED_REFINE_ITERATIONS for exact effectors).
SERVE_DEFAULT_REFINE_ITERATIONS = 0
DEFAULT_MAX_REQUEST_BYTES = 1 << 20  # 64 effectors take about 4 KiB
DEFAULT_WORKERS = 128  # most calls in progress at once: unary calls waiting on the batcher + open streams
# Streams may take at most this share of the workers by default, so unary calls and
# health checks always find room (see --max-streams).
DEFAULT_STREAM_SHARE = 0.75
DEFAULT_STREAM_IDLE_TIMEOUT = 60.0  # seconds without a request before a stream is closed


# What the transport may buffer per stream, measured (benchmarks/bench_overload.py):
# * BDP probing off: with it on, the transport grows a stream's receive window to
#   megabytes when a client sends faster than the server reads, so 16 non-reading
#   senders grew RSS by 1-2 MB/s without a plateau (+31 MB in 20 s; now +6 MB).
# * 1 KiB of read-ahead per stream (default 64 KiB, a few hundred small requests): at
#   64 streams x 60 Hz the answered request's age fell from p50 0.7-0.9 s to 0.35 s
#   (256 B: 0.25 s) with unary round trips unchanged; most requests fit in 1 KiB, so a
#   larger one waits for one window update at most.
STREAM_LOOKAHEAD_BYTES = 1024
_TRANSPORT_OPTIONS = [("grpc.http2.bdp_probe", 0), ("grpc.http2.lookahead_bytes", STREAM_LOOKAHEAD_BYTES)]


@dataclass
class ServiceConfig:
    """Everything ``protores serve`` takes (see :func:`configure_parser`)."""

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    checkpoint: Optional[str] = None
    device: str = "cpu"
    threads: Optional[int] = None
    max_batch: int = DEFAULT_MAX_BATCH
    batch_window_ms: float = 1.0
    default_refine_iterations: int = SERVE_DEFAULT_REFINE_ITERATIONS
    token: Optional[str] = None
    tls_cert: Optional[str] = None
    tls_key: Optional[str] = None
    max_request_bytes: int = DEFAULT_MAX_REQUEST_BYTES
    workers: int = DEFAULT_WORKERS
    max_streams: Optional[int] = None  # None = DEFAULT_STREAM_SHARE of workers
    stream_idle_timeout: float = DEFAULT_STREAM_IDLE_TIMEOUT
    grace: float = 5.0
    processes: int = 1
    jit: bool = True

    def stream_limit(self) -> int:
        """``--max-streams``, or its default: three quarters of ``--workers``."""
        if self.max_streams is not None:
            return int(self.max_streams)
        return max(1, int(self.workers * DEFAULT_STREAM_SHARE))


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default=DEFAULT_HOST,
                        help=f"address to bind (default {DEFAULT_HOST}; use 0.0.0.0 to serve other machines)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help=f"TCP port (default {DEFAULT_PORT}; 0 = let the OS choose, printed on start)")
    parser.add_argument("--checkpoint", default=None,
                        help="checkpoint FILE.pt (with FILE.json beside it); default: the shipped model")
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="where the model runs")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--max-batch", type=int, default=DEFAULT_MAX_BATCH,
                        help=f"most requests solved in one forward pass (default {DEFAULT_MAX_BATCH}; 1 = batching off)")
    parser.add_argument("--batch-window-ms", type=float, default=1.0,
                        help="how long to wait for more requests once concurrency is seen (default 1)")
    parser.add_argument("--default-refine-iterations", type=int, default=SERVE_DEFAULT_REFINE_ITERATIONS,
                        metavar="N",
                        help="refinement iterations, at most, for requests that leave refine_iterations at 0 "
                             "(a request's -1 is off, N > 0 is up to N; "
                             f"default {SERVE_DEFAULT_REFINE_ITERATIONS} = off)")
    parser.add_argument("--refine-iterations", dest="default_refine_iterations", type=int,
                        default=argparse.SUPPRESS, help=argparse.SUPPRESS)  # the old name
    parser.add_argument("--token", default=os.environ.get("PROTORES_TOKEN"),
                        help="require metadata 'authorization: Bearer TOKEN' on every call but health "
                             "(default: $PROTORES_TOKEN, which keeps the token out of the process list)")
    parser.add_argument("--tls-cert", default=None, help="PEM certificate chain (enables TLS; needs --tls-key)")
    parser.add_argument("--tls-key", default=None, help="PEM private key for --tls-cert")
    parser.add_argument("--max-request-bytes", type=int, default=DEFAULT_MAX_REQUEST_BYTES,
                        help=f"largest accepted request message (default {DEFAULT_MAX_REQUEST_BYTES})")
    parser.add_argument("--workers", type=int, default=DEFAULT_WORKERS,
                        help=f"most calls and streams in progress at once; beyond it calls get RESOURCE_EXHAUSTED "
                             f"(default {DEFAULT_WORKERS})")
    parser.add_argument("--max-streams", type=int, default=None,
                        help="most SolveStreams open at once, below --workers so unary calls and health "
                             "checks always find room; more are refused with RESOURCE_EXHAUSTED "
                             f"(default: {DEFAULT_STREAM_SHARE * 100:.0f}%% of --workers, "
                             f"{int(DEFAULT_WORKERS * DEFAULT_STREAM_SHARE)} for {DEFAULT_WORKERS})")
    parser.add_argument("--stream-idle-timeout", type=float, default=DEFAULT_STREAM_IDLE_TIMEOUT,
                        help="seconds a SolveStream may send nothing before it is closed with "
                             f"DEADLINE_EXCEEDED (default {DEFAULT_STREAM_IDLE_TIMEOUT:g}; 0 = never)")
    parser.add_argument("--grace", type=float, default=5.0,
                        help="seconds calls in progress get to finish on SIGINT/SIGTERM (default 5)")
    parser.add_argument("--no-jit", dest="jit", action="store_false",
                        help="solve with the eager PyTorch code instead of the traced graph "
                             "(also: PROTORES_NO_JIT=1 in the environment)")
    parser.add_argument("--processes", type=int, default=1,
                        help="server processes sharing the port (SO_REUSEPORT, Linux only), each with its "
                             "own model and --threads torch threads; a connection, and so a stream, stays "
                             "with the process that accepted it (default 1)")


def _config_from_args(args: argparse.Namespace) -> ServiceConfig:
    return ServiceConfig(**{name: getattr(args, name) for name in ServiceConfig.__dataclass_fields__})


def _check_config(config: ServiceConfig) -> None:
    if not 0 <= config.port <= 65535:
        raise ProtoresError(f"--port must be 0..65535, got {config.port}")
    if config.max_batch < 1:
        raise ProtoresError(f"--max-batch must be >= 1, got {config.max_batch}")
    if config.batch_window_ms < 0:
        raise ProtoresError(f"--batch-window-ms must be >= 0, got {config.batch_window_ms}")
    if config.default_refine_iterations < 0:
        raise ProtoresError(f"--default-refine-iterations must be >= 0, got {config.default_refine_iterations}")
    if config.default_refine_iterations > MAX_REFINE_ITERATIONS:
        raise ProtoresError(f"--default-refine-iterations {config.default_refine_iterations}: "
                            f"the limit is {MAX_REFINE_ITERATIONS}")
    if config.processes < 1:
        raise ProtoresError(f"--processes must be >= 1, got {config.processes}")
    if config.processes > 1 and not sys.platform.startswith("linux"):
        # Elsewhere SO_REUSEPORT does not spread connections over the listeners.
        raise ProtoresError(f"--processes {config.processes} needs Linux (SO_REUSEPORT load balancing); "
                            f"this is {sys.platform}: run one process per port instead")
    if config.workers < 2:
        raise ProtoresError(f"--workers must be >= 2, got {config.workers}")
    if config.max_streams is not None and not 1 <= config.max_streams < config.workers:
        raise ProtoresError(f"--max-streams must be 1..{config.workers - 1} (below --workers {config.workers}, "
                            f"so unary calls and health checks keep a thread), got {config.max_streams}")
    if not (math.isfinite(config.stream_idle_timeout) and config.stream_idle_timeout >= 0):
        raise ProtoresError(f"--stream-idle-timeout must be >= 0 seconds (0 = never), got {config.stream_idle_timeout}")
    if config.max_request_bytes < 1024:
        raise ProtoresError(f"--max-request-bytes must be >= 1024, got {config.max_request_bytes}")
    if config.token is not None and not config.token:
        # Silently serving without authentication would be the wrong way to fail.
        raise ProtoresError("the token is empty (--token '' or PROTORES_TOKEN set to ''): an empty token "
                            "would turn authentication off; give a token or unset PROTORES_TOKEN")
    if config.token is not None and any(c.isspace() for c in config.token):
        raise ProtoresError("--token (or PROTORES_TOKEN) must contain no whitespace")
    if (config.tls_cert is None) != (config.tls_key is None):
        raise ProtoresError("--tls-cert and --tls-key go together")
    if config.tls_cert is not None:
        _check_tls_pair(config.tls_cert, config.tls_key)


def _check_tls_pair(cert: str, key: str) -> None:
    """Names the real problem with a certificate/key pair (grpc only fails to bind)."""
    _read_pem(cert, "--tls-cert")
    _read_pem(key, "--tls-key")

    def no_password():
        raise ProtoresError(f"--tls-key {key}: the key is encrypted; give an unencrypted PEM key")

    try:
        ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER).load_cert_chain(cert, key, password=no_password)
    except ssl.SSLError as exc:
        reason = exc.reason or str(exc)
        if "KEY_VALUES_MISMATCH" in str(reason).upper():
            raise ProtoresError(f"--tls-key {key} does not belong to --tls-cert {cert} "
                                "(key values mismatch: swapped files or another certificate's key?)") from None
        raise ProtoresError(f"--tls-cert {cert} / --tls-key {key}: not a usable certificate and key "
                            f"({reason})") from None


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _read_pem(path: str, flag: str) -> bytes:
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ProtoresError(f"{flag} {path}: cannot read ({exc.strerror})") from None
    if b"-----BEGIN" not in data:
        raise ProtoresError(f"{flag} {path}: not a PEM file")
    return data


def _format_address(host: str, port: int) -> str:
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def probe_port(host: str, port: int):
    """Bind ``host:port`` as the server will and let it go: returns ``(family, sockaddr)``
    (the port the OS chose for 0), or raises the one clear "cannot listen" error.

    Done before the model loads, so a port in use costs no loading and prints no
    gRPC core error line. (SO_REUSEADDR: connections left in TIME_WAIT do not make a
    port busy; grpc sets it too.)
    """
    busy = ProtoresError(f"cannot listen on {_format_address(host, port)} (address in use or not available)")
    try:
        family, _, _, _, sockaddr = socket.getaddrinfo(
            host.strip("[]"), port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)[0]
    except socket.gaierror:
        raise busy from None
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(sockaddr)
        except OSError:
            raise busy from None
        return family, (sockaddr[0], probe.getsockname()[1], *sockaddr[2:])


async def _add_optional_services(server, servicer_names) -> Optional[object]:
    """Health and reflection when installed (their asyncio servicers); returns the health servicer (or None)."""
    health = None
    missing = []
    try:
        from grpc_health.v1 import health as health_module
        from grpc_health.v1 import health_pb2, health_pb2_grpc

        health = health_module.aio.HealthServicer()
        health_pb2_grpc.add_HealthServicer_to_server(health, server)
        for name in ("", SERVICE_NAME):
            await health.set(name, health_pb2.HealthCheckResponse.SERVING)
        servicer_names.append(health_pb2.DESCRIPTOR.services_by_name["Health"].full_name)
    except ImportError:
        missing.append("health checking (grpcio-health-checking)")
    try:
        from grpc_reflection.v1alpha import reflection

        servicer_names.append(reflection.SERVICE_NAME)
        reflection.enable_server_reflection(servicer_names, server)  # picks the asyncio servicer
    except ImportError:
        missing.append("reflection (grpcio-reflection)")
    if missing:
        log.warning("protores serve: starting without %s: not installed", " and ".join(missing))
    return health


class RunningServer:
    """A started server: ``port``, ``address``, ``stop(grace)``; built by :func:`start_server`.

    The gRPC server lives on its own event-loop thread (``loop``); ``stop`` may be called
    from any other thread.
    """

    def __init__(self, server, loop: asyncio.AbstractEventLoop, loop_thread: threading.Thread,
                 batcher: Batcher, servicer: PoseServicer, health, host: str, port: int):
        self.server, self.loop, self._loop_thread = server, loop, loop_thread
        self.batcher, self.servicer, self.health = batcher, servicer, health
        self.host, self.port = host, port

    @property
    def address(self) -> str:
        return _format_address(self.host, self.port)

    async def _shutdown(self, grace: float) -> None:
        if self.health is not None:
            await self.health.enter_graceful_shutdown()
        await self.server.stop(grace)

    def stop(self, grace: float = 5.0) -> bool:
        """Refuse new calls, give those in progress ``grace`` seconds, stop the worker.

        Returns False if the server had not stopped 5 s after the grace period (a bug:
        grpc cancels what is left at the end of the grace period); the caller should
        then exit without waiting.
        """
        done = asyncio.run_coroutine_threadsafe(self._shutdown(grace), self.loop)
        try:
            done.result(grace + 5.0)
        except Exception:  # timed out, or the loop is gone
            log.warning("protores serve: calls still in progress 5 s after the grace period")
            return False
        self.batcher.stop()
        self.loop.call_soon_threadsafe(self.loop.stop)
        self._loop_thread.join(5.0)
        if self._loop_thread.is_alive():
            return False
        self.loop.close()
        return True


def _start_loop() -> (asyncio.AbstractEventLoop, threading.Thread):
    """A new event loop running on its own (daemon) thread."""
    loop = asyncio.new_event_loop()
    ready = threading.Event()

    def run_loop():
        asyncio.set_event_loop(loop)
        loop.call_soon(ready.set)
        loop.run_forever()

    thread = threading.Thread(target=run_loop, name="protores-grpc", daemon=True)
    thread.start()
    ready.wait()
    return loop, thread


async def _build_server(config: ServiceConfig, servicer: PoseServicer, reuse_port: bool):
    """On the loop: the grpc.aio server, bound and started; returns ``(server, health, port)``."""
    interceptors = [TokenInterceptor(config.token)] if config.token else []
    server = grpc.aio.server(
        interceptors=interceptors,
        options=[
            ("grpc.max_receive_message_length", int(config.max_request_bytes)),
            ("grpc.max_send_message_length", 16 << 20),
            # A port in use must be an error, not shared, unless the supervisor shares it.
            ("grpc.so_reuseport", 1 if reuse_port else 0),
            *_TRANSPORT_OPTIONS,
        ],
        maximum_concurrent_rpcs=config.workers,
    )
    server.add_generic_rpc_handlers((pose_service_handler(servicer),))
    health = await _add_optional_services(server, [SERVICE_NAME])
    address = _format_address(config.host, config.port)
    try:
        if config.tls_cert:
            credentials = grpc.ssl_server_credentials(
                [(_read_pem(config.tls_key, "--tls-key"), _read_pem(config.tls_cert, "--tls-cert"))])
            port = server.add_secure_port(address, credentials)
        else:
            port = server.add_insecure_port(address)
    except RuntimeError:
        port = 0
    if port == 0:
        raise ProtoresError(f"cannot listen on {address} (address in use or not available)")
    await server.start()
    return server, health, port


def start_server(config: ServiceConfig, solver=None, reuse_port: bool = False) -> RunningServer:
    """Load the model (unless ``solver`` is given), bind, start; return the handle.

    ``reuse_port`` shares the port with other processes (a worker of ``--processes``,
    whose supervisor has checked that the port was free); otherwise a port in use fails.
    """
    _check_config(config)
    if not reuse_port and config.port != 0:
        probe_port(config.host, config.port)
    if solver is None:
        log.info("protores serve: loading the model (%s)", config.checkpoint or "shipped default")
        import torch

        from ..solver import Solver

        if config.device == "cuda" and not torch.cuda.is_available():
            raise ProtoresError("--device cuda: no CUDA device is available to torch here")
        solver = Solver.load(config.checkpoint, device=config.device, threads=config.threads,
                             jit=None if config.jit else False)
    batcher = Batcher(solver, config.max_batch, config.batch_window_ms / 1000.0).start()
    servicer = PoseServicer(solver, batcher, config.default_refine_iterations, config.max_request_bytes,
                            config.device, max_streams=config.stream_limit(),
                            stream_idle_timeout=config.stream_idle_timeout,
                            max_concurrent_calls=config.workers)
    # Warm up once so the first client does not pay for lazy initialisation (refinement
    # included: one iteration imports protores.refine and fills its caches).
    warm = servicer.make_job(pb.SolveRequest(effectors=[pb.Effector(
        joint_index=0, type=pb.EFFECTOR_TYPE_POSITION, target_position=pb.Vec3(y=1.0))],
        options=pb.SolveOptions(refine_iterations=1)))
    batcher.solve_now(warm)
    if warm.error is not None:
        batcher.stop()
        raise ProtoresError(f"the model failed its warm-up solve: {warm.error}")

    loop, loop_thread = _start_loop()
    try:
        server, health, port = asyncio.run_coroutine_threadsafe(
            _build_server(config, servicer, reuse_port), loop).result()
    except BaseException:
        batcher.stop()
        loop.call_soon_threadsafe(loop.stop)
        loop_thread.join(5.0)
        raise
    if not _is_loopback(config.host) and not config.token and not config.tls_cert:
        log.warning("protores serve: WARNING: listening on %s without --token or TLS: anyone who can reach "
                    "this port can call it, unauthenticated and in plaintext", _format_address(config.host, port))
    return RunningServer(server, loop, loop_thread, batcher, servicer, health, config.host, port)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    config = _config_from_args(args)
    if config.processes > 1:
        from .processes import serve_processes

        return serve_processes(config)
    return serve(config, announce=lambda address: print(f"protores: listening on {address}", flush=True))


def serve(config: ServiceConfig, announce, reuse_port: bool = False) -> int:
    """Serve until SIGINT/SIGTERM; ``announce(address)`` once ready. Returns the exit status."""
    # The handler only records the signal: it runs on the main thread between bytecodes,
    # so taking any lock there (Event.set) can deadlock against the main thread's wait.
    # Installed before the model loads, so a stop during start-up is a clean exit 0 too.
    received = []

    def request_stop(signum, frame):
        received.append(signum)

    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)
    if hasattr(signal, "pthread_sigmask"):
        # A --processes supervisor starts its workers with these blocked, so that a stop
        # arriving before this point is held for the handler rather than killing them.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM, signal.SIGINT})
    running = start_server(config, reuse_port=reuse_port)
    if received:
        log.info("protores serve: stop requested during start-up; stopping")
        running.stop(0.0)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        log.info("protores serve: stopped")
        return 0
    log.info("protores serve: model %s, %d joints, max batch %d, refine default %d%s%s",
             running.servicer._info.model_id, running.servicer._info.num_joints, config.max_batch,
             config.default_refine_iterations, ", TLS" if config.tls_cert else "",
             ", token required" if config.token else "")
    announce(running.address)
    while not received:
        time.sleep(0.1)  # a signal interrupts the sleep and runs the handler
    log.info("protores serve: stopping (grace %.1f s)", config.grace)
    clean = running.stop(config.grace)
    # Stopped cleanly: late signals must not turn exit 0 into death by signal while the
    # interpreter shuts down (it restores default handlers, but keeps "ignore").
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    log.info("protores serve: stopped")
    if not clean:
        # A server that did not stop in time must not hold the exit up.
        logging.shutdown()
        sys.stdout.flush()
        os._exit(0)
    return 0
