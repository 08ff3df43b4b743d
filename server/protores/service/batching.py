"""Dynamic batching: one worker thread turns concurrent requests into one forward pass.

Handlers ``await batcher.solve(job)`` (:class:`~.jobs.SolveJob`, one checked request);
that one call decides where the job runs. The worker takes the oldest job, then gathers more — those already queued, and
for up to ``window_s`` more when the previous pass was shared (so a lone client never
waits for company that is not coming) — up to ``max_batch``; it pads them to one
:class:`EffectorBatch` with :meth:`EffectorBatch.concatenate` and calls
``Solver.solve`` once per distinct refinement setting. ``max_batch = 1`` solves one
request at a time.

A lone call is solved on the event loop itself (inline): when no other call arrived
with it, no pass is running, nothing is queued, the last pass was not shared, and a
pass like it recently took at most :data:`INLINE_BUDGET_S`, the loop solves the job
(one lock keeps passes one at a time), saving two thread hand-offs, which on a busy
machine cost more than the bookkeeping of a pass. Everything else is queued for the
worker thread, so concurrent calls share a pass and a long refinement never holds the
loop (and the health checks on it).

A stream's job may come without its request: ``prepare`` fills it in when the job is
gathered into a pass, so the stream answers the newest request it has at that moment,
not the one it had when it joined the queue (latest wins up to the last instant; see
:mod:`.stream`). A ``prepare`` that raises finishes that job with the error; a job whose
caller went away (``cancelled``, or ``prepare`` raising ``JobCancelled``) is dropped
unsolved.

The queue needs no bound of its own: every unary call waiting on it counts against the
server's concurrent-call limit (``--workers``) and every stream has at most one job
queued or in flight (see :mod:`.stream`).
"""
from __future__ import annotations

import asyncio
import logging
import queue
import threading
import time
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch

from ..effectors import EffectorBatch
from ..errors import ProtoresError
from ..posing import FREE_FEET_POSING, CurrentPose
from .jobs import JobCancelled, NonFiniteSolution, SolvedPose, SolveJob

__all__ = ["Batcher", "SolveJob", "SolvedPose", "NonFiniteSolution", "INLINE_BUDGET_S", "call_on_loop"]

# The longest a lone solve may hold the event loop (health checks and every other call
# wait meanwhile): a job expected to take longer goes to the worker thread.
INLINE_BUDGET_S = 0.02

log = logging.getLogger("protores.service")


_STOP = object()
Outcome = Tuple[SolveJob, Optional[SolvedPose], Optional[BaseException]]


def _group_key(job: SolveJob) -> tuple:
    """Jobs solved in one pass must agree on these (the solver takes them per batch)."""
    return job.refine_iterations, job.free_feet, job.current_pose is not None and job.refine_iterations > 0


class Batcher:
    """The solve worker. ``start()`` it, ``submit()`` jobs, ``stop()`` when done."""

    def __init__(self, solver, max_batch: int = 64, window_s: float = 0.001,
                 inline_budget_s: float = INLINE_BUDGET_S):
        if max_batch < 1:
            raise ProtoresError(f"--max-batch must be >= 1, got {max_batch}")
        self.solver = solver
        self.max_batch = int(max_batch)
        self.window_s = float(window_s)
        self._queue: "queue.Queue" = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="protores-batcher", daemon=True)
        self._last_batch_size = 1
        self._solving = threading.Lock()  # one forward pass at a time
        self.inline_budget_s = float(inline_budget_s)
        # Seconds the latest pass of each refinement budget took: the inline policy's estimate.
        self._recent_seconds: Dict[int, float] = {}
        self._arriving = 0  # solve() calls between arrival and their choice of path (loop only)
        self.passes = 0  # forward passes run (for tests and the benchmark)
        self.solved = 0  # requests answered
        self.inline = 0  # jobs solved on the calling thread (for tests)
        self.dropped = 0  # jobs dropped unsolved because their caller went away

    def start(self) -> "Batcher":
        self._thread.start()
        return self

    def stop(self, timeout: Optional[float] = 5.0) -> None:
        """Finish the jobs already queued, then end the worker."""
        self._queue.put(_STOP)
        self._thread.join(timeout)

    def submit(self, job: SolveJob) -> SolveJob:
        self._queue.put(job)
        return job

    async def solve(self, job: SolveJob) -> SolveJob:
        """Solve ``job`` (on the running event loop): inline when alone and short, else on
        the worker thread; returns it finished (``result`` or ``error``). If the awaiting
        call is cancelled first, a job still queued is dropped unsolved."""
        # Calls that arrived together all get past this sleep(0) before any goes on, so
        # they see each other and share a pass instead of being solved one by one here.
        self._arriving += 1
        try:
            await asyncio.sleep(0)
            alone = self._arriving == 1
        finally:
            self._arriving -= 1
        if alone and self.fits_inline(job) and self.try_solve_alone(job):
            return job
        loop = asyncio.get_running_loop()
        finished = loop.create_future()
        job.on_done = lambda _job: call_on_loop(loop, _resolve, finished)
        self.submit(job)
        try:
            await finished
        except asyncio.CancelledError:
            job.cancelled = True  # not gathered yet: never solved
            raise
        return job

    def fits_inline(self, job: SolveJob) -> bool:
        """Whether a pass like ``job``'s recently took at most the inline budget (unknown: no)."""
        seconds = self._recent_seconds.get(job.refine_iterations)
        return seconds is not None and seconds <= self.inline_budget_s

    def try_solve_alone(self, job: SolveJob) -> bool:
        """Solve ``job`` on the calling thread if the worker is idle and was last solving
        alone; False, with nothing done, otherwise."""
        if self._last_batch_size == 1 and self._queue.empty() and self._solving.acquire(blocking=False):
            try:
                outcomes = self._solve_group([job], job.refine_iterations)
            finally:
                self._solving.release()
            self.inline += 1
            _finish(outcomes)
            return True
        return False

    def solve_now(self, job: SolveJob, timeout: Optional[float] = None) -> SolveJob:
        """Solve ``job`` and wait for it, blocking (the warm-up, tests)."""
        if not self.try_solve_alone(job):
            self.submit(job)
            job.done.wait(timeout)
        return job

    # ------------------------------------------------------------ worker
    def _gather(self, first: SolveJob) -> (List[SolveJob], bool):
        jobs = [first]
        stopping = False
        deadline = time.perf_counter() + (self.window_s if self._last_batch_size > 1 else 0.0)
        while len(jobs) < self.max_batch:
            remaining = deadline - time.perf_counter()
            try:
                job = self._queue.get(timeout=remaining) if remaining > 0 else self._queue.get_nowait()
            except queue.Empty:
                break
            if job is _STOP:
                stopping = True
                break
            jobs.append(job)
        return jobs, stopping

    def _run(self) -> None:
        while True:
            first = self._queue.get()
            if first is _STOP:
                return
            outcomes: List[Outcome] = []
            with self._solving:
                jobs, stopping = self._gather(first)
                self._last_batch_size = len(jobs)
                groups: Dict[tuple, List[SolveJob]] = {}
                for job in self._prepared(jobs, outcomes):
                    groups.setdefault(_group_key(job), []).append(job)
                for group in groups.values():
                    outcomes += self._solve_group(group, group[0].refine_iterations)
            # Answers go out once the lock is free, so a caller woken by its answer
            # finds the worker idle and may take the inline path at once.
            _finish(outcomes)
            if stopping:
                # drain what arrived before the stop so no caller waits forever
                while True:
                    try:
                        job = self._queue.get_nowait()
                    except queue.Empty:
                        return
                    if job is not _STOP:
                        outcomes = []
                        for ready in self._prepared([job], outcomes):
                            outcomes += self._solve_group([ready], ready.refine_iterations)
                        _finish(outcomes)

    def _prepared(self, jobs: List[SolveJob], outcomes: List[Outcome]) -> List[SolveJob]:
        """``jobs`` with their requests filled in; one whose ``prepare`` fails goes to
        ``outcomes`` with its error, one whose caller went away is dropped."""
        ready = []
        for job in jobs:
            if job.cancelled:
                self.dropped += 1
                continue
            if job.prepare is not None:
                try:
                    job.prepare(job)
                except JobCancelled:
                    self.dropped += 1
                    continue
                except Exception as exc:  # e.g. RequestError: that stream's caller reports it
                    outcomes.append((job, None, exc))
                    continue
            ready.append(job)
        return ready

    def _solve_group(self, jobs: List[SolveJob], iterations: int) -> List[Outcome]:
        """Solve jobs that share :func:`_group_key` in one pass; their outcomes, to :func:`_finish`."""
        try:
            requests = [job.request for job in jobs]
            first = requests[0]
            batch = first.batch if len(jobs) == 1 else EffectorBatch.concatenate([r.batch for r in requests])
            posing = FREE_FEET_POSING if first.free_feet else None
            current = None
            if first.current_pose is not None and iterations > 0:
                current = CurrentPose(torch.from_numpy(np.stack([r.current_pose[0] for r in requests])),
                                      torch.from_numpy(np.stack([r.current_pose[1] for r in requests])))
            result = self.solver.solve(batch, refine_iterations=iterations, posing=posing, current_pose=current)
            demoted = result.demoted if iterations > 0 else None  # nothing is demoted without refinement
            unmet = [()] * len(jobs) if demoted is None or not bool(demoted.any()) else [
                tuple(int(k) for k in row.nonzero().flatten().tolist()) for row in demoted]
            root = _as_numpy(result.root_positions)
            local = _as_numpy(result.local_rotations)
            positions = _as_numpy(result.global_positions)
            rotations = _as_numpy(result.global_rotations)
            ran = result.refine_iterations
            ran = [0] * len(jobs) if ran is None else ran.tolist()
            # Four array checks for the whole pass, not four per pose; per pose only
            # when one failed.
            finite = None
            if not (np.isfinite(root).all() and np.isfinite(local).all() and np.isfinite(positions).all()
                    and np.isfinite(rotations).all()):
                finite = (np.isfinite(root).all(axis=1) & np.isfinite(local).all(axis=(1, 2))
                          & np.isfinite(positions).all(axis=(1, 2)) & np.isfinite(rotations).all(axis=(1, 2)))
        except Exception as exc:  # reported to each caller; the worker lives on
            if not isinstance(exc, ProtoresError):
                log.exception("solve failed for a batch of %d", len(jobs))
            return [(job, None, exc) for job in jobs]
        seconds = float(result.solve_seconds)
        self._recent_seconds[iterations] = seconds
        self.passes += 1
        self.solved += len(jobs)
        outcomes = []
        for i, job in enumerate(jobs):
            if finite is not None and not finite[i]:
                outcomes.append((job, None, NonFiniteSolution(
                    "the solver produced non-finite values (NaN or infinity); nothing was sent")))
            else:
                outcomes.append((job, SolvedPose(root[i], local[i], positions[i], rotations[i],
                                                 seconds, len(jobs), int(ran[i]), unmet[i]), None))
        return outcomes


def _as_numpy(tensor: torch.Tensor) -> np.ndarray:
    """``tensor`` as numpy, sharing memory where it can (a CPU tensor needing no grad:
    one call instead of three)."""
    if tensor.is_cpu and not tensor.requires_grad:
        return tensor.numpy()
    return tensor.detach().cpu().numpy()


def _finish(outcomes: List[Outcome]) -> None:
    for job, result, error in outcomes:
        job.finish(result, error)


def _resolve(future: "asyncio.Future") -> None:
    if not future.done():  # the awaiting call may have been cancelled meanwhile
        future.set_result(None)


def call_on_loop(loop: asyncio.AbstractEventLoop, callback, *args) -> None:
    """From the worker thread onto the loop; a loop already closed (server stopped) drops it."""
    try:
        loop.call_soon_threadsafe(callback, *args)
    except RuntimeError:
        pass
