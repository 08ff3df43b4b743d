"""``protores.v1.PoseService``: info, skeleton, unary solve, latest-wins streams; the token check.

The servicer keeps no state between calls apart from open streams, so any number of
replicas can sit behind a gRPC load balancer.
"""
from __future__ import annotations

import asyncio
import hmac
import logging
import threading
import time
from typing import AsyncIterator, Optional

import grpc
import grpc.aio

from .. import __version__
from ..errors import ProtoresError
from ..refine.settings import RECOMMENDED_REFINE_ITERATIONS
from ..v1 import protores_pb2 as pb
from ..v1 import protores_pb2_grpc as pb_grpc
from ..wire import PROTOCOL_MAJOR, PROTOCOL_VERSION, SERVICE_NAME, fill_response, skeleton_to_message
from .batching import Batcher, NonFiniteSolution, SolveJob
from .validation import RequestError, ValidRequest, validate_request

__all__ = ["PoseServicer", "StreamSession", "TokenInterceptor", "Undecodable", "pose_service_handler"]

log = logging.getLogger("protores.service")

# The largest refinement budget a lone unary call is solved with on the event loop itself
# (the recommended one: at most a few tens of milliseconds).
INLINE_REFINE_ITERATIONS = RECOMMENDED_REFINE_ITERATIONS


class Undecodable:
    """Stands in for a request whose bytes are not a valid message (see below)."""

    def __init__(self, type_name: str, error: Exception):
        self.message = f"request: not a valid {type_name} ({type(error).__name__})"


def _lenient_parser(message_class):
    """A request deserializer that never raises.

    gRPC answers a deserializer's exception with INTERNAL; garbage from a client is the
    client's error, so it becomes an :class:`Undecodable` the handler turns into
    INVALID_ARGUMENT.
    """
    type_name = message_class.DESCRIPTOR.full_name

    def parse(data: bytes):
        try:
            return message_class.FromString(data)
        except Exception as exc:  # DecodeError, or anything the parser raises
            return Undecodable(type_name, exc)

    return parse


def pose_service_handler(servicer: "PoseServicer") -> grpc.GenericRpcHandler:
    """The ``protores.v1.PoseService`` method table, with lenient request parsing."""
    methods = {
        "GetInfo": grpc.unary_unary_rpc_method_handler(
            servicer.GetInfo, _lenient_parser(pb.GetInfoRequest), pb.ServerInfo.SerializeToString),
        "GetSkeleton": grpc.unary_unary_rpc_method_handler(
            servicer.GetSkeleton, _lenient_parser(pb.GetSkeletonRequest), pb.Skeleton.SerializeToString),
        "Solve": grpc.unary_unary_rpc_method_handler(
            servicer.Solve, _lenient_parser(pb.SolveRequest), pb.SolveResponse.SerializeToString),
        # Raw bytes: a stream parses only the request it is about to solve (latest wins
        # before parsing, so a flood costs a copy per message, not a parse and a check).
        "SolveStream": grpc.stream_stream_rpc_method_handler(
            servicer.SolveStream, None, pb.SolveResponse.SerializeToString),
    }
    return grpc.method_handlers_generic_handler(SERVICE_NAME, methods)


class PoseServicer(pb_grpc.PoseServiceServicer):
    """Answers ``protores.v1.PoseService`` calls with one :class:`Batcher`.

    Args:
        solver: a :class:`protores.solver.Solver`.
        batcher: the started batcher wrapping ``solver``.
        default_refine_iterations: what a request's ``refine_iterations = 0`` means.
        max_request_bytes: the receive limit, announced in ``GetInfo``.
        device: announced in ``GetInfo``.
        max_streams: most ``SolveStream`` s open at once (0 = no limit of its own); more
            are refused with ``RESOURCE_EXHAUSTED``, so streams cannot take the server
            capacity (``--workers``) that unary calls and health checks need.
        stream_idle_timeout: seconds a stream may send nothing before it is closed with
            ``DEADLINE_EXCEEDED`` (0 = never).
        max_concurrent_calls: the server's limit on calls in progress (``--workers``), for ``GetInfo``.
    """

    def __init__(self, solver, batcher: Batcher, default_refine_iterations: int = 0,
                 max_request_bytes: int = 0, device: str = "cpu", max_streams: int = 0,
                 stream_idle_timeout: float = 0.0, max_concurrent_calls: int = 0):
        self.solver = solver
        self.batcher = batcher
        self.default_refine_iterations = int(default_refine_iterations)
        self.max_streams = int(max_streams)
        self.stream_idle_timeout = float(stream_idle_timeout)
        self.open_streams = 0  # SolveStreams in progress (loop only, like the next)
        self._unary_arriving = 0  # Solve calls between arrival and their choice of path (loop only)
        self.parse_stream_request = _lenient_parser(pb.SolveRequest)
        skeleton = solver.skeleton
        self.joint_index = {name: i for i, name in enumerate(skeleton.names)}
        self.max_effectors = int(solver.max_effectors)
        self._skeleton_message = skeleton_to_message(skeleton)
        self._info = pb.ServerInfo(
            protocol_version=PROTOCOL_VERSION,
            protocol_major=PROTOCOL_MAJOR,
            server_version=__version__,
            model_id=str(solver.model_id),
            architecture=str(getattr(solver, "metadata", {}).get("architecture", "")),
            num_joints=skeleton.num_joints,
            joint_names=list(skeleton.names),
            max_effectors=self.max_effectors,
            default_refine_iterations=self.default_refine_iterations,
            max_batch=batcher.max_batch,
            max_request_bytes=int(max_request_bytes),
            device=str(device),
            max_streams=self.max_streams,
            stream_idle_timeout_seconds=self.stream_idle_timeout,
            max_concurrent_calls=int(max_concurrent_calls),
        )

    # ------------------------------------------------------------ helpers
    def make_job(self, request) -> SolveJob:
        """Validate ``request``; raises :class:`RequestError` naming the bad field."""
        return self.fill_job(SolveJob(None, 0), request)

    def fill_job(self, job: SolveJob, request) -> SolveJob:
        """Validate ``request`` into ``job``'s request fields; raises :class:`RequestError`."""
        if isinstance(request, Undecodable):
            raise RequestError(request.message)
        valid: ValidRequest = validate_request(request, self.joint_index, self.max_effectors)
        refine = valid.refine_iterations
        job.batch = valid.batch
        job.refine_iterations = self.default_refine_iterations if refine == 0 else max(refine, 0)
        job.sequence = valid.sequence
        job.return_global = valid.return_global
        job.free_feet = valid.free_feet
        job.current_pose = valid.current_pose
        return job

    def make_response(self, job: SolveJob) -> "pb.SolveResponse":
        pose = job.result
        response = pb.SolveResponse(
            sequence=job.sequence,
            skipped=job.skipped,
            model_id=self._info.model_id,
            solve_seconds=pose.solve_seconds,
            batch_size=pose.batch_size,
            refine_iterations=pose.refine_iterations,
            unmet_effectors=pose.unmet_effectors,
        )
        if job.return_global:
            return fill_response(response, pose.root_position, pose.local_rotations,
                                 pose.global_positions, pose.global_rotations)
        return fill_response(response, pose.root_position, pose.local_rotations)

    @staticmethod
    async def _abort_for(error: BaseException, context) -> None:
        if isinstance(error, (RequestError, ProtoresError)):
            await context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(error))
        if isinstance(error, NonFiniteSolution):
            await context.abort(grpc.StatusCode.INTERNAL, str(error))
        await context.abort(grpc.StatusCode.INTERNAL, f"solve failed: {type(error).__name__}")

    # ------------------------------------------------------------ RPCs (on the event loop)
    async def GetInfo(self, request, context):
        return self._info

    async def GetSkeleton(self, request, context):
        return self._skeleton_message

    async def Solve(self, request, context):
        try:
            job = self.make_job(request)
        except RequestError as exc:
            await context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(exc))
        # A lone solve runs right here on the event loop: two thread hand-offs would cost
        # more (measured: refined round trips 2.14x the plain ones that way, against 1.84x
        # inline), and nobody else is waiting. Calls that arrived together (they all get
        # past the sleep(0) before any goes on), any while the batcher is busy, and
        # budgets beyond the recommended one (up to 1000 iterations would hold the loop,
        # health checks included, for a second) go to the batcher's thread, so they share
        # a pass and the loop keeps serving the rest.
        self._unary_arriving += 1
        try:
            await asyncio.sleep(0)
            alone = self._unary_arriving == 1
        finally:
            self._unary_arriving -= 1
        if not (alone and job.refine_iterations <= INLINE_REFINE_ITERATIONS
                and self.batcher.try_solve_alone(job)):
            await _finished(job, self.batcher)
        if job.error is not None:
            await self._abort_for(job.error, context)
        return self.make_response(job)

    async def SolveStream(self, request_iterator, context):
        if not self._open_stream():
            await context.abort(grpc.StatusCode.RESOURCE_EXHAUSTED,
                                f"too many open streams (limit {self.max_streams}, --max-streams)")
        try:
            session = StreamSession(self, asyncio.get_running_loop(), self.stream_idle_timeout)
            async for response in session.responses(request_iterator, context):
                yield response
        finally:  # however the RPC ended: finished, aborted, cancelled by the client
            self._close_stream()

    def _open_stream(self) -> bool:
        if self.max_streams and self.open_streams >= self.max_streams:
            return False
        self.open_streams += 1
        return True

    def _close_stream(self) -> None:
        self.open_streams -= 1


def _finished(job: SolveJob, batcher: Batcher) -> "asyncio.Future":
    """Submit ``job`` to the batcher; a future on the running loop that resolves when it is done."""
    loop = asyncio.get_running_loop()
    future = loop.create_future()
    job.on_done = lambda _job: _call_soon(loop, _resolve, future)
    batcher.submit(job)
    return future


def _resolve(future: "asyncio.Future") -> None:
    if not future.done():  # the awaiting call may have been cancelled meanwhile
        future.set_result(None)


def _call_soon(loop: asyncio.AbstractEventLoop, callback, *args) -> None:
    """From the batcher's thread onto the loop; a loop already closed (server stopped) drops it."""
    try:
        loop.call_soon_threadsafe(callback, *args)
    except RuntimeError:
        pass


_END = object()


class StreamSession:
    """One ``SolveStream``: at most one job queued or in flight, one raw request pending.

    A reader task takes messages off the wire as fast as they come and keeps only the
    newest, as raw bytes; each one it replaces counts as skipped, and the skipped count
    travels with the next request that is solved. The stream's job in the batcher is a
    ticket: it takes the newest request, and parses and validates it, only when the
    batcher gathers it into a pass (:attr:`SolveJob.prepare`). So under overload the
    reader's cost per message is a copy, it keeps up with the transport, and the answer
    goes to the newest request at the moment of solving, not to one that queued behind
    its predecessors.

    Reader and writer are coroutines on the server's one event loop; only ``_prepare``
    runs on the batcher's thread, so the few fields both touch sit behind a lock. (With
    a thread per stream and another per reader, 64 streams spent most of the server's
    CPU switching threads: see docs/performance.md#overload.)

    An invalid request that is the newest when its turn comes ends the stream with
    ``INVALID_ARGUMENT``; one superseded before its turn is skipped unchecked, like any
    stale request. A new ticket is submitted only once the previous answer has been
    taken, so nothing piles up when a client sends faster than it reads.

    A stream that receives nothing for ``idle_timeout`` seconds (0 = never) while none
    of its requests is being solved ends with ``DEADLINE_EXCEEDED``, so silent streams
    cannot hold server capacity forever.
    """

    def __init__(self, servicer: PoseServicer, loop: asyncio.AbstractEventLoop, idle_timeout: float = 0.0):
        self._servicer = servicer
        self._loop = loop
        self._idle_timeout = float(idle_timeout)
        self._lock = threading.Lock()
        self._pending: Optional[bytes] = None  # the newest raw request not yet taken
        self._in_flight = False  # a ticket is queued, being solved, or its answer not yet taken
        self._skipped = 0
        self._last_received = time.monotonic()
        self._reader_done = False
        self._failed = False
        self._outbox: "asyncio.Queue" = asyncio.Queue()  # finished jobs; at most one + _END

    # ---------------------------------------------------------- reader side
    async def _read(self, request_iterator) -> None:
        try:
            async for raw in request_iterator:
                self._offer(raw)
                if self._failed:  # the stream is ending; read no further
                    break
        except asyncio.CancelledError:
            raise
        except Exception:  # the client went away (cancelled, deadline): just end
            pass
        with self._lock:
            self._reader_done = True
            idle = not self._in_flight
        if idle:
            self._outbox.put_nowait(_END)

    def _offer(self, raw: bytes) -> None:
        with self._lock:
            self._last_received = time.monotonic()
            if self._pending is not None:
                self._skipped += 1
            self._pending = raw
            if self._in_flight:
                return
            self._in_flight = True
        self._submit_ticket()

    def _submit_ticket(self) -> None:
        self._servicer.batcher.submit(SolveJob(None, 0, prepare=self._prepare, on_done=self._on_done))

    def _on_done(self, job: SolveJob) -> None:  # the batcher's thread
        _call_soon(self._loop, self._outbox.put_nowait, job)

    def _prepare(self, job: SolveJob) -> None:
        """On the batcher's thread, as the pass forms: the newest request goes into ``job``."""
        with self._lock:
            raw, self._pending = self._pending, None
            job.skipped, self._skipped = self._skipped, 0
        request = self._servicer.parse_stream_request(raw)
        try:
            self._servicer.fill_job(job, request)
        except RequestError as exc:
            self._failed = True
            raise RequestError(f"request sequence {getattr(request, 'sequence', '?')}: {exc}") from None

    def _take_next(self) -> bool:
        """After an answer was taken: queue a ticket if a request waits. False when the stream is over."""
        with self._lock:
            if self._pending is None:
                self._in_flight = False
                return not self._reader_done
        self._submit_ticket()
        return True

    def _idle_wait(self) -> Optional[float]:
        """Seconds left before the stream counts as idle (None = never; <= 0 = idle now)."""
        if self._idle_timeout <= 0:
            return None
        with self._lock:
            if self._in_flight:
                return self._idle_timeout  # its answer is coming; look again then
            return self._last_received + self._idle_timeout - time.monotonic()

    # ---------------------------------------------------------- writer side
    async def _next_item(self, context):
        """The next finished job or _END; aborts the RPC once the stream is idle."""
        while True:
            wait = self._idle_wait()
            if wait is None:
                return await self._outbox.get()
            if wait <= 0:
                await context.abort(grpc.StatusCode.DEADLINE_EXCEEDED,
                                    f"stream idle: no request for {self._idle_timeout:g} s "
                                    "(--stream-idle-timeout); open a new stream to go on")
            if not self._outbox.empty():
                return self._outbox.get_nowait()
            try:
                return await asyncio.wait_for(self._outbox.get(), wait)
            except asyncio.TimeoutError:
                continue

    async def responses(self, request_iterator, context) -> AsyncIterator["pb.SolveResponse"]:
        reader = self._loop.create_task(self._read(request_iterator))
        try:
            while True:
                item = await self._next_item(context)
                if item is _END:
                    return
                job: SolveJob = item
                if job.error is not None:
                    await self._servicer._abort_for(job.error, context)
                more = self._take_next()
                yield self._servicer.make_response(job)
                if not more:
                    return
        finally:
            reader.cancel()


class TokenInterceptor(grpc.aio.ServerInterceptor):
    """Requires metadata ``authorization: Bearer TOKEN``; else ``UNAUTHENTICATED``.

    The health service stays open so load balancers can probe without the token.
    """

    def __init__(self, token: str):
        self._expected = token.encode()

    def _allowed(self, metadata) -> bool:
        for key, value in metadata or ():
            if key == "authorization":
                given = value.encode() if isinstance(value, str) else value
                # RFC 7235: the scheme is case-insensitive ("bearer" too); the token is not.
                scheme, _, credentials = given.strip().partition(b" ")
                return scheme.lower() == b"bearer" and hmac.compare_digest(credentials.strip(), self._expected)
        return False

    async def intercept_service(self, continuation, handler_call_details):
        handler = await continuation(handler_call_details)
        if handler is None or handler_call_details.method.startswith("/grpc.health.v1.Health/"):
            return handler
        if self._allowed(handler_call_details.invocation_metadata):
            return handler

        async def deny(request, context):
            await context.abort(grpc.StatusCode.UNAUTHENTICATED, "missing or wrong token "
                                "(send metadata 'authorization: Bearer TOKEN')")

        kwargs = {"request_deserializer": handler.request_deserializer,
                  "response_serializer": handler.response_serializer}
        if handler.request_streaming and handler.response_streaming:
            return grpc.stream_stream_rpc_method_handler(deny, **kwargs)
        if handler.request_streaming:
            return grpc.stream_unary_rpc_method_handler(deny, **kwargs)
        if handler.response_streaming:
            return grpc.unary_stream_rpc_method_handler(deny, **kwargs)
        return grpc.unary_unary_rpc_method_handler(deny, **kwargs)
