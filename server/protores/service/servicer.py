"""``protores.v1.PoseService``: info, skeleton, unary solve, latest-wins streams.

Thin on purpose: a request becomes a job (:mod:`.jobs`), ``await batcher.solve(job)``
solves it (:mod:`.batching` decides where), a stream is a :class:`~.stream.StreamSession`.
The servicer keeps no state between calls apart from open streams, so any number of
replicas can sit behind a gRPC load balancer.
"""
from __future__ import annotations

import asyncio

import grpc

from .. import __version__
from ..v1 import protores_pb2 as pb
from ..v1 import protores_pb2_grpc as pb_grpc
from ..wire import PROTOCOL_MAJOR, PROTOCOL_VERSION, SERVICE_NAME, decode_request, lenient_parser, skeleton_to_message
from .batching import Batcher
from .jobs import JobMaker, SolveJob, abort_for
from .stream import StreamSession
from .validation import RequestError

__all__ = ["PoseServicer", "pose_service_handler"]


def pose_service_handler(servicer: "PoseServicer") -> grpc.GenericRpcHandler:
    """The ``protores.v1.PoseService`` method table, with lenient request parsing."""
    methods = {
        "GetInfo": grpc.unary_unary_rpc_method_handler(
            servicer.GetInfo, lenient_parser(pb.GetInfoRequest), pb.ServerInfo.SerializeToString),
        "GetSkeleton": grpc.unary_unary_rpc_method_handler(
            servicer.GetSkeleton, lenient_parser(pb.GetSkeletonRequest), pb.Skeleton.SerializeToString),
        "Solve": grpc.unary_unary_rpc_method_handler(
            servicer.Solve, decode_request, pb.SolveResponse.SerializeToString),
        # Raw bytes: a stream parses only the request it is about to solve (latest wins
        # before parsing, so a flood costs a copy per message, not a parse and a check).
        "SolveStream": grpc.stream_stream_rpc_method_handler(
            servicer.SolveStream, None, pb.SolveResponse.SerializeToString),
    }
    return grpc.method_handlers_generic_handler(SERVICE_NAME, methods)


class PoseServicer(pb_grpc.PoseServiceServicer):
    """Answers ``protores.v1.PoseService`` calls with one :class:`Batcher`.

    Args:
        solver: a :class:`protores.solver.Solver` (or anything with its ``skeleton``,
            ``max_effectors``, ``model_id`` and ``solve``).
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
        self.max_streams = int(max_streams)
        self.stream_idle_timeout = float(stream_idle_timeout)
        self.open_streams = 0  # SolveStreams in progress (on the loop only)
        skeleton = solver.skeleton
        self.jobs = JobMaker({name: i for i, name in enumerate(skeleton.names)}, solver.max_effectors,
                             default_refine_iterations, solver.model_id)
        self._skeleton_message = skeleton_to_message(skeleton)
        self.info = pb.ServerInfo(
            protocol_version=PROTOCOL_VERSION,
            protocol_major=PROTOCOL_MAJOR,
            server_version=__version__,
            model_id=str(solver.model_id),
            architecture=str(getattr(solver, "metadata", {}).get("architecture", "")),
            num_joints=skeleton.num_joints,
            joint_names=list(skeleton.names),
            max_effectors=int(solver.max_effectors),
            default_refine_iterations=int(default_refine_iterations),
            max_batch=batcher.max_batch,
            max_request_bytes=int(max_request_bytes),
            device=str(device),
            max_streams=self.max_streams,
            stream_idle_timeout_seconds=self.stream_idle_timeout,
            max_concurrent_calls=int(max_concurrent_calls),
        )

    def make_job(self, request) -> SolveJob:
        """A job for a decoded request; raises :class:`RequestError` naming the bad field."""
        return self.jobs.make_job(request)

    # ------------------------------------------------------------ RPCs (on the event loop)
    async def GetInfo(self, request, context):
        return self.info

    async def GetSkeleton(self, request, context):
        return self._skeleton_message

    async def Solve(self, request, context):
        try:
            job = self.jobs.make_job(request)
        except RequestError as exc:
            await context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(exc))
        await self.batcher.solve(job)
        if job.error is not None:
            await abort_for(job.error, context)
        return self.jobs.response(job)

    async def SolveStream(self, request_iterator, context):
        if self.max_streams and self.open_streams >= self.max_streams:
            await context.abort(grpc.StatusCode.RESOURCE_EXHAUSTED,
                                f"too many open streams (limit {self.max_streams}, --max-streams)")
        self.open_streams += 1
        try:
            session = StreamSession(self.jobs, self.batcher, asyncio.get_running_loop(), self.stream_idle_timeout)
            async for response in session.responses(request_iterator, context):
                yield response
        finally:  # however the RPC ended: finished, aborted, cancelled by the client
            self.open_streams -= 1
