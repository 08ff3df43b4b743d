"""Dynamic batching: one worker thread turns concurrent requests into one forward pass.

Handlers :meth:`Batcher.submit` a :class:`SolveJob` (one validated request) and wait
for it. The worker takes the oldest job, then gathers more — those already queued, and
for up to ``window_s`` more when the previous pass was shared (so a lone client never
waits for company that is not coming) — up to ``max_batch``; it pads them to one
:class:`EffectorBatch` with :meth:`EffectorBatch.concatenate` and calls
``Solver.solve`` once per distinct refinement setting. ``max_batch = 1`` solves one
request at a time.

A lone unary call takes a shortcut (:meth:`Batcher.try_solve_alone`): when no pass is
running, nothing is queued and the last pass was not shared, the calling thread — the
server's event loop — solves its own job (one lock keeps passes one at a time), saving
two thread hand-offs, which on a busy machine cost more than the bookkeeping of a pass.

A stream's job may come without its request: ``prepare`` fills it in when the job is
gathered into a pass, so the stream answers the newest request it has at that moment,
not the one it had when it joined the queue (latest wins up to the last instant; see
:mod:`.servicer`). A ``prepare`` that raises finishes that job with the error.

The queue needs no bound of its own: every unary call waiting on it counts against the
server's concurrent-call limit (``--workers``) and every stream has at most one job
queued or in flight (see :mod:`.servicer`).
"""
from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np
import torch

from ..effectors import EffectorBatch
from ..errors import ProtoresError
from ..posing import FREE_FEET_POSING, CurrentPose

__all__ = ["SolveJob", "SolvedPose", "Batcher", "NonFiniteSolution"]

log = logging.getLogger("protores.service")


class NonFiniteSolution(RuntimeError):
    """The network (or refinement) gave NaN or infinity: the server's fault, never sent as OK."""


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


@dataclass
class SolveJob:
    """One request on its way through the batcher.

    ``refine_iterations`` is already resolved (0 = none). ``on_done`` (optional) is
    called from the worker thread when the job finishes; otherwise wait on :attr:`done`.
    ``prepare`` (optional) is called on the worker thread just before the job's pass and
    sets ``batch`` and the other request fields (a stream's newest request).
    """

    batch: Optional[EffectorBatch]
    refine_iterations: int
    free_feet: bool = False
    current_pose: Optional[Tuple[np.ndarray, np.ndarray]] = None  # (J, 4) xyzw, (3,)
    sequence: int = 0
    return_global: bool = False
    skipped: int = 0
    on_done: Optional[Callable[["SolveJob"], None]] = None
    prepare: Optional[Callable[["SolveJob"], None]] = None
    done: threading.Event = field(default_factory=threading.Event)
    result: Optional[SolvedPose] = None
    error: Optional[BaseException] = None

    def finish(self, result: Optional[SolvedPose] = None, error: Optional[BaseException] = None) -> None:
        self.result, self.error = result, error
        self.done.set()
        if self.on_done is not None:
            try:
                self.on_done(self)
            except Exception:  # a broken callback must not kill the worker
                log.exception("solve job callback failed")


_STOP = object()


def _group_key(job: SolveJob) -> tuple:
    """Jobs solved in one pass must agree on these (the solver takes them per batch)."""
    return job.refine_iterations, job.free_feet, job.current_pose is not None and job.refine_iterations > 0


class Batcher:
    """The solve worker. ``start()`` it, ``submit()`` jobs, ``stop()`` when done."""

    def __init__(self, solver, max_batch: int = 64, window_s: float = 0.001):
        if max_batch < 1:
            raise ProtoresError(f"--max-batch must be >= 1, got {max_batch}")
        self.solver = solver
        self.max_batch = int(max_batch)
        self.window_s = float(window_s)
        self._queue: "queue.Queue" = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="protores-batcher", daemon=True)
        self._last_batch_size = 1
        self._solving = threading.Lock()  # one forward pass at a time
        self.passes = 0  # forward passes run (for tests and the benchmark)
        self.solved = 0  # requests answered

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

    def try_solve_alone(self, job: SolveJob) -> bool:
        """Solve ``job`` on the calling thread if the worker is idle and was last solving
        alone (the shortcut above); False, with nothing done, otherwise."""
        if self._last_batch_size == 1 and self._queue.empty() and self._solving.acquire(blocking=False):
            try:
                self._solve_group([job], job.refine_iterations)
            finally:
                self._solving.release()
            return True
        return False

    def solve_now(self, job: SolveJob, timeout: Optional[float] = None) -> SolveJob:
        """Solve ``job`` and wait for it, blocking (the warm-up, tests); see the shortcut above."""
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
            with self._solving:
                jobs, stopping = self._gather(first)
                self._last_batch_size = len(jobs)
                groups: Dict[tuple, List[SolveJob]] = {}
                for job in self._prepared(jobs):
                    groups.setdefault(_group_key(job), []).append(job)
                for group in groups.values():
                    self._solve_group(group, group[0].refine_iterations)
            if stopping:
                # drain what arrived before the stop so no caller waits forever
                while True:
                    try:
                        job = self._queue.get_nowait()
                    except queue.Empty:
                        return
                    if job is not _STOP:
                        for ready in self._prepared([job]):
                            self._solve_group([ready], ready.refine_iterations)

    @staticmethod
    def _prepared(jobs: List[SolveJob]) -> List[SolveJob]:
        """``jobs`` with their requests filled in; one whose ``prepare`` fails is finished."""
        ready = []
        for job in jobs:
            if job.prepare is not None:
                try:
                    job.prepare(job)
                except Exception as exc:  # e.g. RequestError: that stream's caller reports it
                    job.finish(error=exc)
                    continue
            ready.append(job)
        return ready

    def _solve_group(self, jobs: List[SolveJob], iterations: int) -> None:
        """Solve jobs that share :func:`_group_key` in one pass."""
        try:
            batch = jobs[0].batch if len(jobs) == 1 else EffectorBatch.concatenate([j.batch for j in jobs])
            posing = FREE_FEET_POSING if jobs[0].free_feet else None
            current = None
            if jobs[0].current_pose is not None and iterations > 0:
                current = CurrentPose(torch.from_numpy(np.stack([j.current_pose[0] for j in jobs])),
                                      torch.from_numpy(np.stack([j.current_pose[1] for j in jobs])))
            result = self.solver.solve(batch, refine_iterations=iterations, posing=posing, current_pose=current)
            unmet = [()] * len(jobs) if result.demoted is None else [
                tuple(int(k) for k in row.nonzero().flatten().tolist()) for row in result.demoted]
            root = result.root_positions.detach().cpu().numpy()
            local = result.local_rotations.detach().cpu().numpy()
            positions = result.global_positions.detach().cpu().numpy()
            rotations = result.global_rotations.detach().cpu().numpy()
            ran = result.refine_iterations
            ran = [0] * len(jobs) if ran is None else ran.tolist()
        except Exception as exc:  # reported to each caller; the worker lives on
            if not isinstance(exc, ProtoresError):
                log.exception("solve failed for a batch of %d", len(jobs))
            for job in jobs:
                job.finish(error=exc)
            return
        self.passes += 1
        self.solved += len(jobs)
        for i, job in enumerate(jobs):
            if not (np.isfinite(root[i]).all() and np.isfinite(local[i]).all() and np.isfinite(positions[i]).all()
                    and np.isfinite(rotations[i]).all()):
                job.finish(error=NonFiniteSolution("the solver produced non-finite values (NaN or infinity); "
                                                   "nothing was sent"))
                continue
            job.finish(SolvedPose(root[i], local[i], positions[i], rotations[i],
                                  float(result.solve_seconds), len(jobs), int(ran[i]), unmet[i]))
