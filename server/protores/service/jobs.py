"""A solve on its way through the service: wire request -> :class:`SolveJob` -> response.

* :class:`JobMaker` turns a decoded ``SolveRequest`` into a job (the checks of
  :mod:`.validation`, the server's default refinement budget) and a finished job into its
  ``SolveResponse`` (:func:`protores.wire.encode_response`).
* :func:`abort_for` turns a job's error into the gRPC status the caller gets:
  a bad request is ``INVALID_ARGUMENT`` naming the field, anything else ``INTERNAL``.
"""
from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Tuple, Union

import grpc
import numpy as np

from ..effectors import EffectorBatch
from ..errors import ProtoresError
from ..wire import Undecodable, encode_response
from .validation import RequestError, ValidRequest, validate_request

__all__ = ["SolveJob", "SolvedPose", "NonFiniteSolution", "JobCancelled", "JobMaker", "abort_for"]

log = logging.getLogger("protores.service")


class NonFiniteSolution(RuntimeError):
    """The network (or refinement) gave NaN or infinity: the server's fault, never sent as OK."""


class JobCancelled(Exception):
    """Raised by a job's ``prepare`` when its caller has gone: the job is dropped unsolved."""


@dataclass
class SolvedPose:
    """One request's answer as CPU float32 numpy arrays (see ``SolveResult``)."""

    root_position: np.ndarray  # (3,)
    local_rotations: np.ndarray  # (J, 4) xyzw
    global_positions: np.ndarray  # (J, 3)
    global_rotations: np.ndarray  # (J, 4) xyzw
    solve_seconds: float  # the whole forward pass (+ refinement) this request shared
    batch_size: int  # requests in that pass
    refine_iterations: int  # refinement iterations this pose ran (0: not refined)
    unmet_effectors: Tuple[int, ...] = ()  # strict effectors refinement could not meet with the others


class SolveJob:
    """One request on its way through the batcher.

    Args:
        request: the :class:`ValidRequest` (or a bare :class:`EffectorBatch`, made into
            one with the keyword fields below; or None when ``prepare`` fills it in).
        refine_iterations: the budget, already resolved (0 = none).
        on_done: called (from whichever thread solved it) when the job finishes; else
            wait on :attr:`done`.
        prepare: called on the batcher's thread just before the job's pass; sets
            :attr:`request` (a stream's newest) or raises (the job finishes with that
            error; :class:`JobCancelled` drops it unsolved).

    ``cancelled`` set (by the loop, when the caller went away) drops the job unsolved
    if it has not been gathered into a pass yet.
    """

    __slots__ = ("request", "refine_iterations", "skipped", "on_done", "prepare", "cancelled",
                 "done", "result", "error")

    def __init__(self, request: Union[ValidRequest, EffectorBatch, None], refine_iterations: int = 0, *,
                 sequence: int = 0, return_global: bool = False, free_feet: bool = False,
                 current_pose: Optional[Tuple[np.ndarray, np.ndarray]] = None,
                 on_done: Optional[Callable[["SolveJob"], None]] = None,
                 prepare: Optional[Callable[["SolveJob"], None]] = None):
        if isinstance(request, EffectorBatch):
            request = ValidRequest(sequence, request, return_global, refine_iterations, free_feet, current_pose)
        self.request: Optional[ValidRequest] = request
        self.refine_iterations = int(refine_iterations)
        self.skipped = 0
        self.on_done = on_done
        self.prepare = prepare
        self.cancelled = False
        self.done = threading.Event()
        self.result: Optional[SolvedPose] = None
        self.error: Optional[BaseException] = None

    # The request's fields, read by the batcher.
    @property
    def batch(self) -> EffectorBatch:
        return self.request.batch

    @property
    def sequence(self) -> int:
        return self.request.sequence if self.request is not None else 0

    @property
    def free_feet(self) -> bool:
        return self.request.free_feet

    @property
    def current_pose(self):
        return self.request.current_pose

    def finish(self, result: Optional[SolvedPose] = None, error: Optional[BaseException] = None) -> None:
        self.result, self.error = result, error
        self.done.set()
        if self.on_done is not None:
            try:
                self.on_done(self)
            except Exception:  # a broken callback must not kill the worker
                log.exception("solve job callback failed")


class JobMaker:
    """Requests into jobs and finished jobs into responses, for one served model.

    Args:
        joint_index: joint name -> index of the served skeleton.
        max_effectors: the most effectors a request may carry.
        default_refine_iterations: what a request's ``refine_iterations = 0`` means.
        model_id: sent in every response.
    """

    def __init__(self, joint_index: Dict[str, int], max_effectors: int, default_refine_iterations: int,
                 model_id: str):
        self.joint_index = joint_index
        self.max_effectors = int(max_effectors)
        self.default_refine_iterations = int(default_refine_iterations)
        self.model_id = str(model_id)

    def budget(self, valid: ValidRequest) -> int:
        """The refinement budget of a checked request (0 = none)."""
        refine = valid.refine_iterations
        return self.default_refine_iterations if refine == 0 else max(refine, 0)

    def check(self, request) -> ValidRequest:
        """The checked form of a decoded request; raises :class:`RequestError` naming the field."""
        if isinstance(request, Undecodable):
            raise RequestError(request.message)
        return validate_request(request, self.joint_index, self.max_effectors)

    def make_job(self, request) -> SolveJob:
        """A job for a decoded request; raises :class:`RequestError` naming the bad field."""
        valid = self.check(request)
        return SolveJob(valid, self.budget(valid))

    def fill_job(self, job: SolveJob, request) -> SolveJob:
        """Put a decoded request into ``job`` (a stream's ticket); raises :class:`RequestError`."""
        valid = self.check(request)
        job.request, job.refine_iterations = valid, self.budget(valid)
        return job

    def response(self, job: SolveJob):
        """The ``SolveResponse`` of a finished job."""
        request = job.request
        return encode_response(job.result, request.sequence, job.skipped, self.model_id, request.return_global)


async def abort_for(error: BaseException, context) -> None:
    """End the call with the status ``error`` stands for (never returns)."""
    if isinstance(error, (RequestError, ProtoresError)):
        await context.abort(grpc.StatusCode.INVALID_ARGUMENT, str(error))
    if isinstance(error, NonFiniteSolution):
        await context.abort(grpc.StatusCode.INTERNAL, str(error))
    await context.abort(grpc.StatusCode.INTERNAL, f"solve failed: {type(error).__name__}")
