"""Assembling the gRPC server around one solver: batcher, servicer, token check, TLS,
limits, and — when their packages are installed — health checking and reflection.

:func:`start_server` runs on the event loop that will serve (the caller's:
:mod:`.lifecycle` runs it on the main thread's one loop) and returns a
:class:`RunningServer`; its ``stop`` drains calls in progress within a grace period.
"""
from __future__ import annotations

import asyncio
import logging
from typing import Optional

import grpc
import grpc.aio

from ..errors import ProtoresError
from ..v1 import protores_pb2 as pb
from ..wire import SERVICE_NAME
from .auth import TokenInterceptor
from .batching import Batcher
from .config import TRANSPORT_OPTIONS, ServiceConfig, check_config, format_address, is_loopback, probe_port, read_pem
from .servicer import PoseServicer, pose_service_handler

__all__ = ["RunningServer", "start_server", "load_solver"]

log = logging.getLogger("protores.service")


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
    """A started server: ``port``, ``address``, ``await stop(grace)``; built by :func:`start_server`."""

    def __init__(self, server, batcher: Batcher, servicer: PoseServicer, health, host: str, port: int):
        self.server, self.batcher, self.servicer, self.health = server, batcher, servicer, health
        self.host, self.port = host, port

    @property
    def address(self) -> str:
        return format_address(self.host, self.port)

    async def stop(self, grace: float = 5.0) -> bool:
        """Health turns NOT_SERVING, new calls are refused, those in progress get ``grace``
        seconds; then the worker stops.

        Returns False if the server had not stopped 5 s after the grace period (a bug:
        grpc cancels what is left at the end of the grace period); the caller should
        then exit without waiting.
        """
        try:
            if self.health is not None:
                await self.health.enter_graceful_shutdown()
            await asyncio.wait_for(self.server.stop(grace), grace + 5.0)
        except Exception:  # timed out
            log.warning("protores serve: calls still in progress 5 s after the grace period")
            return False
        self.batcher.stop()
        return True


def load_solver(config: ServiceConfig):
    """The :class:`~protores.solver.Solver` ``config`` names (the shipped model by default)."""
    log.info("protores serve: loading the model (%s)", config.checkpoint or "shipped default")
    import torch

    from ..solver import Solver

    if config.device == "cuda" and not torch.cuda.is_available():
        raise ProtoresError("--device cuda: no CUDA device is available to torch here")
    return Solver.load(config.checkpoint, device=config.device, threads=config.threads,
                       jit=None if config.jit else False)


def _warm_up(batcher: Batcher, servicer: PoseServicer) -> None:
    """Solve once with and once without refinement, twice each, so the first client pays
    for no lazy initialisation (one iteration imports protores.refine and fills its
    caches) and the batcher has a recent time for the inline policy."""
    for refine in (1, -1, 1, -1):
        job = servicer.make_job(pb.SolveRequest(effectors=[pb.Effector(
            joint_index=0, type=pb.EFFECTOR_TYPE_POSITION, target_position=pb.Vec3(y=1.0))],
            options=pb.SolveOptions(refine_iterations=refine)))
        batcher.solve_now(job)
        if job.error is not None:
            raise ProtoresError(f"the model failed its warm-up solve: {job.error}")


def _grpc_server(config: ServiceConfig, reuse_port: bool):
    interceptors = [TokenInterceptor(config.token)] if config.token else []
    return grpc.aio.server(
        interceptors=interceptors,
        options=[
            ("grpc.max_receive_message_length", int(config.max_request_bytes)),
            ("grpc.max_send_message_length", 16 << 20),
            # A port in use must be an error, not shared, unless the supervisor shares it.
            ("grpc.so_reuseport", 1 if reuse_port else 0),
            *TRANSPORT_OPTIONS,
        ],
        maximum_concurrent_rpcs=config.workers,
    )


def _bind(server, config: ServiceConfig) -> int:
    address = format_address(config.host, config.port)
    try:
        if config.tls_cert:
            credentials = grpc.ssl_server_credentials(
                [(read_pem(config.tls_key, "--tls-key"), read_pem(config.tls_cert, "--tls-cert"))])
            port = server.add_secure_port(address, credentials)
        else:
            port = server.add_insecure_port(address)
    except RuntimeError:
        port = 0
    if port == 0:
        raise ProtoresError(f"cannot listen on {address} (address in use or not available)")
    return port


async def start_server(config: ServiceConfig, solver=None, reuse_port: bool = False) -> RunningServer:
    """Check ``config``, load the model (unless ``solver`` is given), bind, start; on the running loop.

    ``reuse_port`` shares the port with other processes (a worker of ``--processes``,
    whose supervisor has checked that the port was free); otherwise a port in use fails.
    """
    check_config(config)
    if not reuse_port and config.port != 0:
        probe_port(config.host, config.port)
    if solver is None:
        solver = load_solver(config)
    batcher = Batcher(solver, config.max_batch, config.batch_window_ms / 1000.0).start()
    try:
        servicer = PoseServicer(solver, batcher, config.default_refine_iterations, config.max_request_bytes,
                                config.device, max_streams=config.stream_limit(),
                                stream_idle_timeout=config.stream_idle_timeout,
                                max_concurrent_calls=config.workers)
        _warm_up(batcher, servicer)
        server = _grpc_server(config, reuse_port)
        server.add_generic_rpc_handlers((pose_service_handler(servicer),))
        health = await _add_optional_services(server, [SERVICE_NAME])
        port = _bind(server, config)
        await server.start()
    except BaseException:
        batcher.stop()
        raise
    if not is_loopback(config.host) and not config.token and not config.tls_cert:
        log.warning("protores serve: WARNING: listening on %s without --token or TLS: anyone who can reach "
                    "this port can call it, unauthenticated and in plaintext", format_address(config.host, port))
    return RunningServer(server, batcher, servicer, health, config.host, port)
