"""``protores serve``'s configuration: defaults, :class:`ServiceConfig`, the flags, and
the checks that turn a bad flag into one clear error before anything loads.

Also the two address helpers every part of the service shares: :func:`format_address`
and :func:`probe_port` (the "can we listen there" check made before the model loads).
"""
from __future__ import annotations

import argparse
import ipaddress
import math
import os
import socket
import ssl
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..errors import ProtoresError
from .validation import MAX_REFINE_ITERATIONS

__all__ = ["ServiceConfig", "configure_parser", "config_from_args", "check_config", "format_address",
           "probe_port", "read_pem", "is_loopback", "DEFAULT_HOST", "DEFAULT_PORT",
           "SERVE_DEFAULT_REFINE_ITERATIONS", "TRANSPORT_OPTIONS"]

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
TRANSPORT_OPTIONS = [("grpc.http2.bdp_probe", 0), ("grpc.http2.lookahead_bytes", STREAM_LOOKAHEAD_BYTES)]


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
    """Add ``protores serve``'s flags to ``parser`` (docs/service.md has them as a table)."""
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


def config_from_args(args: argparse.Namespace) -> ServiceConfig:
    """The :class:`ServiceConfig` of parsed flags (unchecked: see :func:`check_config`)."""
    return ServiceConfig(**{name: getattr(args, name) for name in ServiceConfig.__dataclass_fields__})


def check_config(config: ServiceConfig) -> None:
    """Raise :class:`ProtoresError` naming the first bad flag of ``config``."""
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
        check_tls_pair(config.tls_cert, config.tls_key)


def check_tls_pair(cert: str, key: str) -> None:
    """Names the real problem with a certificate/key pair (grpc only fails to bind)."""
    read_pem(cert, "--tls-cert")
    read_pem(key, "--tls-key")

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


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (no warning about serving without auth)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def read_pem(path: str, flag: str) -> bytes:
    """The bytes of the PEM file at ``path``, or an error naming ``flag``."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ProtoresError(f"{flag} {path}: cannot read ({exc.strerror})") from None
    if b"-----BEGIN" not in data:
        raise ProtoresError(f"{flag} {path}: not a PEM file")
    return data


def format_address(host: str, port: int) -> str:
    """``HOST:PORT``, with an IPv6 host in brackets."""
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def probe_port(host: str, port: int):
    """Bind ``host:port`` as the server will and let it go: returns ``(family, sockaddr)``
    (the port the OS chose for 0), or raises the one clear "cannot listen" error.

    Done before the model loads, so a port in use costs no loading and prints no
    gRPC core error line. (SO_REUSEADDR: connections left in TIME_WAIT do not make a
    port busy; grpc sets it too.)
    """
    busy = ProtoresError(f"cannot listen on {format_address(host, port)} (address in use or not available)")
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
