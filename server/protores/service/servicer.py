"""``protores.v1.PoseService``: info, skeleton, unary solve, latest-wins streams; the token check.

The servicer keeps no state between calls apart from open streams, so any number of
replicas can sit behind a gRPC load balancer.
"""
from __future__ import annotations

import hmac
import logging
import queue
import threading
from typing import Iterator, Optional

import grpc

from .. import __version__
from ..errors import ProtoresError
from ..v1 import protores_pb2 as pb
from ..v1 import protores_pb2_grpc as pb_grpc
from ..wire import PROTOCOL_MAJOR, PROTOCOL_VERSION, SERVICE_NAME, fill_response, skeleton_to_message
from .batching import Batcher, NonFiniteSolution, SolveJob
from .validation import RequestError, ValidRequest, validate_request

__all__ = ["PoseServicer", "StreamSession", "TokenInterceptor", "Undecodable", "pose_service_handler"]

log = logging.getLogger("protores.service")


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
        "SolveStream": grpc.stream_stream_rpc_method_handler(
            servicer.SolveStream, _lenient_parser(pb.SolveRequest), pb.SolveResponse.SerializeToString),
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
    """

    def __init__(self, solver, batcher: Batcher, default_refine_iterations: int = 0,
                 max_request_bytes: int = 0, device: str = "cpu"):
        self.solver = solver
        self.batcher = batcher
        self.default_refine_iterations = int(default_refine_iterations)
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
        )

    # ------------------------------------------------------------ helpers
    def make_job(self, request) -> SolveJob:
        """Validate ``request``; raises :class:`RequestError` naming the bad field."""
        if isinstance(request, Undecodable):
            raise RequestError(request.message)
        valid: ValidRequest = validate_request(request, self.joint_index, self.max_effectors)
        refine = valid.refine_iterations
        iterations = self.default_refine_iterations if refine == 0 else max(refine, 0)
        return SolveJob(valid.batch, iterations, sequence=valid.sequence,
                        return_global=valid.return_global)

    def make_response(self, job: SolveJob) -> "pb.SolveResponse":
        pose = job.result
        response = pb.SolveResponse(
            sequence=job.sequence,
            skipped=job.skipped,
            model_id=self._info.model_id,
            solve_seconds=pose.solve_seconds,
            batch_size=pose.batch_size,
            refine_iterations=pose.refine_iterations,
        )
        if job.return_global:
            return fill_response(response, pose.root_position, pose.local_rotations,
                                 pose.global_positions, pose.global_rotations)
        return fill_response(response, pose.root_position, pose.local_rotations)

    @staticmethod
    def _abort_for(error: BaseException, context) -> None:
        if isinstance(error, (RequestError, ProtoresError)):
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(error))
        if isinstance(error, NonFiniteSolution):
            context.abort(grpc.StatusCode.INTERNAL, str(error))
        context.abort(grpc.StatusCode.INTERNAL, f"solve failed: {type(error).__name__}")

    # ------------------------------------------------------------ RPCs
    def GetInfo(self, request, context):
        return self._info

    def GetSkeleton(self, request, context):
        return self._skeleton_message

    def Solve(self, request, context):
        try:
            job = self.make_job(request)
        except RequestError as exc:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(exc))
        self.batcher.solve_now(job)
        if job.error is not None:
            self._abort_for(job.error, context)
        return self.make_response(job)

    def SolveStream(self, request_iterator, context):
        session = StreamSession(self, request_iterator)
        context.add_callback(session.cancel)
        return session.responses(context)


_END = object()


class StreamSession:
    """One ``SolveStream``: at most one job in flight and one pending; latest wins.

    A reader thread takes requests off the wire as fast as they come. While a job is in
    flight (being solved, or solved but not yet taken by the response generator), a new
    request replaces the pending one and the replaced request counts as skipped; the
    skipped count travels with the next request that is solved. The next pending job is
    submitted only once the previous answer has been taken, so nothing piles up when a
    client sends faster than it reads.
    """

    def __init__(self, servicer: PoseServicer, request_iterator):
        self._servicer = servicer
        self._requests = request_iterator
        self._lock = threading.Lock()
        self._pending: Optional[SolveJob] = None
        self._in_flight = False
        self._skipped = 0
        self._reader_done = False
        self._error: Optional[str] = None
        self._outbox: "queue.Queue" = queue.Queue()  # finished jobs; at most one + _END
        self._reader = threading.Thread(target=self._read, name="protores-stream-reader", daemon=True)

    # ---------------------------------------------------------- reader side
    def _read(self) -> None:
        try:
            for request in self._requests:
                try:
                    job = self._servicer.make_job(request)
                except RequestError as exc:
                    sequence = getattr(request, "sequence", "?")
                    self._fail(f"request sequence {sequence}: {exc}")
                    return
                self._offer(job)
        except Exception:  # the client went away (cancelled, deadline): just end
            pass
        with self._lock:
            self._reader_done = True
            idle = not self._in_flight and self._pending is None
        if idle:
            self._outbox.put(_END)

    def _fail(self, message: str) -> None:
        with self._lock:
            self._error = message
            self._pending = None
        self._outbox.put(_END)

    def _offer(self, job: SolveJob) -> None:
        with self._lock:
            if self._in_flight:
                if self._pending is not None:
                    self._skipped += 1
                self._pending = job
                return
            job.skipped, self._skipped = self._skipped, 0
            self._in_flight = True
        self._submit(job)

    def _submit(self, job: SolveJob) -> None:
        job.on_done = self._outbox.put
        self._servicer.batcher.submit(job)

    def _take_next(self) -> bool:
        """After an answer was taken: submit the pending job. False when the stream is over."""
        with self._lock:
            job, self._pending = self._pending, None
            if job is None:
                self._in_flight = False
                return not (self._reader_done or self._error is not None)
            job.skipped, self._skipped = self._skipped, 0
        self._submit(job)
        return True

    def cancel(self) -> None:
        """The RPC ended (client cancel, deadline, server stop): wake the generator."""
        self._outbox.put(_END)

    # ---------------------------------------------------------- writer side
    def responses(self, context) -> Iterator["pb.SolveResponse"]:
        self._reader.start()
        while True:
            item = self._outbox.get()
            if item is _END:
                break
            job: SolveJob = item
            more = self._take_next()
            if job.error is not None:
                self._servicer._abort_for(job.error, context)
            yield self._servicer.make_response(job)
            if not more:
                break
        if self._error is not None:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, self._error)


class TokenInterceptor(grpc.ServerInterceptor):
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

    def intercept_service(self, continuation, handler_call_details):
        handler = continuation(handler_call_details)
        if handler is None or handler_call_details.method.startswith("/grpc.health.v1.Health/"):
            return handler
        if self._allowed(handler_call_details.invocation_metadata):
            return handler

        def deny(request, context):
            context.abort(grpc.StatusCode.UNAUTHENTICATED, "missing or wrong token "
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
