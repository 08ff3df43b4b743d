"""One ``SolveStream``: latest wins, at most one job queued or in flight, an idle timeout."""
from __future__ import annotations

import asyncio
import threading
import time
from typing import AsyncIterator, Optional

import grpc

from ..wire import decode_request
from .batching import Batcher, call_on_loop
from .jobs import JobCancelled, JobMaker, SolveJob, abort_for
from .validation import RequestError

__all__ = ["StreamSession"]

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
    taken, so nothing piles up when a client sends faster than it reads. A stream that
    ends (cancelled by the client, aborted) drops its queued ticket unsolved.

    A stream that receives nothing for ``idle_timeout`` seconds (0 = never) while none
    of its requests is being solved ends with ``DEADLINE_EXCEEDED``, so silent streams
    cannot hold server capacity forever.
    """

    def __init__(self, jobs: JobMaker, batcher: Batcher, loop: asyncio.AbstractEventLoop,
                 idle_timeout: float = 0.0):
        self._jobs = jobs
        self._batcher = batcher
        self._loop = loop
        self._idle_timeout = float(idle_timeout)
        self._lock = threading.Lock()
        self._pending: Optional[bytes] = None  # the newest raw request not yet taken
        self._in_flight = False  # a ticket is queued, being solved, or its answer not yet taken
        self._ticket: Optional[SolveJob] = None
        self._skipped = 0
        self._last_received = time.monotonic()
        self._reader_done = False
        self._failed = False
        self._closed = False  # the RPC is over: a ticket still queued is dropped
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
        self._ticket = SolveJob(None, 0, prepare=self._prepare, on_done=self._on_done)
        self._batcher.submit(self._ticket)

    def _on_done(self, job: SolveJob) -> None:  # the batcher's thread
        call_on_loop(self._loop, self._outbox.put_nowait, job)

    def _prepare(self, job: SolveJob) -> None:
        """On the batcher's thread, as the pass forms: the newest request goes into ``job``."""
        with self._lock:
            if self._closed:
                raise JobCancelled()
            raw, self._pending = self._pending, None
            job.skipped, self._skipped = self._skipped, 0
        request = decode_request(raw)
        try:
            self._jobs.fill_job(job, request)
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

    def _close(self) -> None:
        with self._lock:
            self._closed = True
        if self._ticket is not None:
            self._ticket.cancelled = True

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

    async def responses(self, request_iterator, context) -> AsyncIterator["object"]:
        """The stream's answers (``SolveResponse`` s), until the client half-closes and
        every request it sent is answered or skipped; errors abort ``context``."""
        reader = self._loop.create_task(self._read(request_iterator))
        try:
            while True:
                item = await self._next_item(context)
                if item is _END:
                    return
                job: SolveJob = item
                if job.error is not None:
                    await abort_for(job.error, context)
                more = self._take_next()
                yield self._jobs.response(job)
                if not more:
                    return
        finally:
            self._close()
            reader.cancel()
