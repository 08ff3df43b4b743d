"""The servicer in-process, on one event loop, with a fake solver: no sockets, no model.

The fake solver is the test double for what these tests are not about (the network): it
records every pass (the requests' ``target_position.x``, which the tests set to the
sequence number, and the thread it ran on) and can be held at a gate, so the order of
events is set by the test, not by timing. The servicer, the stream sessions, the jobs
and the batcher (with its worker thread) are the real ones.
"""
from __future__ import annotations

import asyncio
import threading
import time
from types import SimpleNamespace

import grpc
import numpy as np
import pytest
import torch

from protores.service.batching import Batcher
from protores.service.servicer import PoseServicer
from protores.skeleton import Skeleton
from protores.v1 import protores_pb2 as pb

pytestmark = pytest.mark.service

J = 3


class FakeSolver:
    """Answers every request with the rest pose after ``latency`` s; records its passes.

    ``hold()`` makes the next passes wait at a gate until ``release()``; ``entered`` is
    set when a pass reaches the gate.
    """

    skeleton = Skeleton(names=["hips", "spine", "head"], parents=[-1, 0, 1],
                        offsets=np.array([[0, 1, 0], [0, 0.2, 0], [0, 0.3, 0]], dtype=np.float64), mirror_pairs=[])
    max_effectors = 8
    model_id = "fake-model"
    metadata = {"architecture": "fake"}

    def __init__(self, latency: float = 0.0):
        self.latency = latency
        self.passes = []  # (sequences, refine_iterations, thread name)
        self._gate = threading.Event()
        self._gate.set()
        self.entered = threading.Event()

    def hold(self):
        self._gate.clear()
        self.entered.clear()

    def release(self):
        self._gate.set()

    def solve(self, batch, refine_iterations=0, posing=None, current_pose=None):
        self.entered.set()
        assert self._gate.wait(10), "the test never released the gate"
        if self.latency:
            time.sleep(self.latency)
        b = batch.data.shape[0]
        self.passes.append(([int(x) for x in batch.data[:, 0, 0].tolist()], refine_iterations,
                            threading.current_thread().name))
        unit = torch.tensor([0.0, 0.0, 0.0, 1.0])
        return SimpleNamespace(
            root_positions=torch.zeros(b, 3), local_rotations=unit.repeat(b, J, 1),
            global_positions=torch.zeros(b, J, 3), global_rotations=unit.repeat(b, J, 1),
            solve_seconds=self.latency, demoted=None, refine_iterations=None)


class Aborted(Exception):
    pass


class FakeContext:
    """What the servicer uses of ``grpc.aio.ServicerContext``: ``abort`` raises, as grpc's does."""

    def __init__(self):
        self.code = None
        self.details = None

    async def abort(self, code, details):
        self.code, self.details = code, details
        raise Aborted(details)


def request(sequence: int, refine_iterations: int = -1, joint: int = 2) -> pb.SolveRequest:
    """A valid request whose target x is its sequence (the fake solver records it)."""
    return pb.SolveRequest(sequence=sequence, effectors=[pb.Effector(
        joint_index=joint, type=pb.EFFECTOR_TYPE_POSITION, target_position=pb.Vec3(x=float(sequence), y=1.0))],
        options=pb.SolveOptions(refine_iterations=refine_iterations))


class Wire:
    """The client end of a stream: raw request bytes in, half-close with ``close()``."""

    def __init__(self):
        self.queue: "asyncio.Queue" = asyncio.Queue()
        self.sent = 0

    def send(self, message) -> None:
        self.sent += 1
        self.queue.put_nowait(message.SerializeToString())

    def close(self) -> None:
        self.queue.put_nowait(None)

    def __aiter__(self):
        return self

    async def __anext__(self):
        item = await self.queue.get()
        if item is None:
            raise StopAsyncIteration
        return item

    async def taken(self) -> None:
        """Until the server's reader has taken everything sent so far."""
        while not self.queue.empty():
            await asyncio.sleep(0)
        await asyncio.sleep(0)


async def collect(stream, into: list) -> None:
    async for response in stream:
        into.append(response)


async def until(event: threading.Event, timeout: float = 10.0) -> None:
    """Wait on the loop (without blocking it) for an event set by the batcher's thread."""
    deadline = time.monotonic() + timeout
    while not event.is_set():
        assert time.monotonic() < deadline, "timed out"
        await asyncio.sleep(0.001)


def make_service(solver, idle_timeout=0.0, max_streams=0, default_refine=0):
    batcher = Batcher(solver, max_batch=16, window_s=0.0).start()
    servicer = PoseServicer(solver, batcher, default_refine_iterations=default_refine,
                            max_streams=max_streams, stream_idle_timeout=idle_timeout)
    return servicer, batcher


def test_a_stream_answers_the_newest_request_and_counts_every_skipped_one():
    solver = FakeSolver()

    async def scenario():
        servicer, batcher = make_service(solver)
        wire, answers = Wire(), []
        try:
            solver.hold()
            reading = asyncio.create_task(collect(servicer.SolveStream(wire, FakeContext()), answers))
            wire.send(request(1))
            await until(solver.entered)  # request 1 is being solved
            for sequence in range(2, 11):  # nine more while it is: the newest wins
                wire.send(request(sequence))
            await wire.taken()
            solver.release()
            wire.close()
            await asyncio.wait_for(reading, 10)
        finally:
            batcher.stop()
        return wire.sent, answers

    sent, answers = asyncio.run(scenario())
    assert [a.sequence for a in answers] == [1, 10]
    assert [a.skipped for a in answers] == [0, 8]
    assert len(answers) + sum(a.skipped for a in answers) == sent == 10
    assert [p[0] for p in solver.passes] == [[1], [10]]  # requests 2..9 were never solved
    assert answers[1].model_id == "fake-model" and len(answers[1].local_rotations) == 4 * J


def test_the_accounting_holds_for_a_flood_with_a_slow_solver():
    solver = FakeSolver(latency=0.002)

    async def scenario():
        servicer, batcher = make_service(solver)
        wire, answers = Wire(), []
        try:
            reading = asyncio.create_task(collect(servicer.SolveStream(wire, FakeContext()), answers))
            for sequence in range(1, 301):
                wire.send(request(sequence))
                if sequence % 7 == 0:
                    await asyncio.sleep(0.001)
            wire.close()
            await asyncio.wait_for(reading, 30)
        finally:
            batcher.stop()
        return wire.sent, answers

    sent, answers = asyncio.run(scenario())
    sequences = [a.sequence for a in answers]
    assert sequences == sorted(sequences) and sequences[-1] == 300  # the last request is always answered
    assert len(answers) + sum(a.skipped for a in answers) == sent == 300
    assert sum(len(p[0]) for p in solver.passes) == len(answers)  # one solve per answer, none wasted


def test_a_silent_stream_is_closed_but_one_waiting_for_its_answer_is_not():
    solver = FakeSolver(latency=0.3)  # longer than the idle timeout

    async def scenario():
        servicer, batcher = make_service(solver, idle_timeout=0.15)
        wire, answers, context = Wire(), [], FakeContext()
        try:
            wire.send(request(1))
            start = time.monotonic()
            with pytest.raises(Aborted):
                await asyncio.wait_for(collect(servicer.SolveStream(wire, context), answers), 10)
            elapsed = time.monotonic() - start
            silent = FakeContext()
            start = time.monotonic()
            with pytest.raises(Aborted):
                await asyncio.wait_for(collect(servicer.SolveStream(Wire(), silent), []), 10)
            silent_for = time.monotonic() - start
        finally:
            batcher.stop()
        return answers, context, elapsed, silent, silent_for

    answers, context, elapsed, silent, silent_for = asyncio.run(scenario())
    # Answered after 0.3 s although the timeout is 0.15 s (a request in flight is not
    # idleness); then closed, since nothing came for longer than the timeout.
    assert [a.sequence for a in answers] == [1]
    assert context.code == grpc.StatusCode.DEADLINE_EXCEEDED and "stream idle" in context.details
    assert 0.3 <= elapsed < 5.0
    assert silent.code == grpc.StatusCode.DEADLINE_EXCEEDED and 0.15 <= silent_for < 5.0


def test_a_cancelled_stream_or_call_costs_no_further_solve():
    solver = FakeSolver()

    async def scenario():
        servicer, batcher = make_service(solver)
        try:
            solver.hold()
            busy = asyncio.create_task(servicer.Solve(request(1), FakeContext()))
            await until(solver.entered)  # the worker is busy with request 1
            wire = Wire()
            stream = asyncio.create_task(collect(servicer.SolveStream(wire, FakeContext()), []))
            wire.send(request(2))
            await wire.taken()  # its ticket is queued behind request 1
            unary = asyncio.create_task(servicer.Solve(request(3), FakeContext()))
            for _ in range(5):
                await asyncio.sleep(0)  # the unary job is queued too
            stream.cancel()
            unary.cancel()
            await asyncio.gather(stream, unary, return_exceptions=True)
            solver.release()
            first = await asyncio.wait_for(busy, 10)
            after = await asyncio.wait_for(servicer.Solve(request(4), FakeContext()), 10)
        finally:
            batcher.stop()
        return first, after, batcher

    first, after, batcher = asyncio.run(scenario())
    assert first.sequence == 1 and after.sequence == 4
    assert [p[0] for p in solver.passes] == [[1], [4]]  # neither 2 nor 3 was solved
    assert batcher.dropped == 2


def test_placement_lone_short_calls_inline_long_or_concurrent_ones_on_the_worker():
    solver = FakeSolver()
    main = threading.current_thread().name

    async def scenario():
        servicer, batcher = make_service(solver)
        batcher.inline_budget_s = 0.01
        try:
            # A budget never seen has no estimate: queued; once seen (and short), inline.
            await servicer.Solve(request(1), FakeContext())
            await servicer.Solve(request(2), FakeContext())
            # A budget whose last pass took longer than the inline budget: queued.
            solver.latency = 0.02
            await servicer.Solve(request(3, refine_iterations=7), FakeContext())
            await servicer.Solve(request(4, refine_iterations=7), FakeContext())
            solver.latency = 0.0
            # Calls that arrive together see each other: both queued, none holds the loop.
            await asyncio.gather(servicer.Solve(request(5), FakeContext()), servicer.Solve(request(6), FakeContext()))
            # Calls that come while the worker is busy share its next pass.
            solver.hold()
            busy = asyncio.create_task(servicer.Solve(request(7), FakeContext()))
            await until(solver.entered)
            waiting = [asyncio.create_task(servicer.Solve(request(k), FakeContext())) for k in (8, 9, 10)]
            for _ in range(5):
                await asyncio.sleep(0)
            solver.release()
            answers = await asyncio.wait_for(asyncio.gather(busy, *waiting), 10)
        finally:
            batcher.stop()
        return answers

    answers = asyncio.run(scenario())
    where = {tuple(sequences): thread for sequences, _, thread in solver.passes}
    assert where[(1,)] == "protores-batcher" and where[(2,)] == main
    assert where[(3,)] == "protores-batcher" and where[(4,)] == "protores-batcher"
    assert all(where.get(s) == "protores-batcher" for s in ((5,), (6,), (5, 6)) if s in where)
    assert (5,) in where or (5, 6) in where
    assert where[(8, 9, 10)] == "protores-batcher"
    assert [a.batch_size for a in answers] == [1, 3, 3, 3]


def test_bad_requests_are_invalid_argument_naming_the_field_and_the_stream_limit_holds():
    solver = FakeSolver()

    async def scenario():
        servicer, batcher = make_service(solver, max_streams=1)
        try:
            bad = request(1)
            bad.effectors[0].joint_index = 99
            unary = FakeContext()
            with pytest.raises(Aborted):
                await servicer.Solve(bad, unary)
            wire, streamed = Wire(), FakeContext()
            first = asyncio.create_task(collect(servicer.SolveStream(wire, streamed), []))
            await asyncio.sleep(0)
            second = FakeContext()
            with pytest.raises(Aborted):
                await collect(servicer.SolveStream(Wire(), second), [])
            wire.send(bad)
            with pytest.raises(Aborted):
                await asyncio.wait_for(first, 10)
        finally:
            batcher.stop()
        return unary, streamed, second, servicer

    unary, streamed, second, servicer = asyncio.run(scenario())
    assert unary.code == grpc.StatusCode.INVALID_ARGUMENT and "effectors[0].joint_index" in unary.details
    assert streamed.code == grpc.StatusCode.INVALID_ARGUMENT
    assert "request sequence 1" in streamed.details and "effectors[0].joint_index" in streamed.details
    assert second.code == grpc.StatusCode.RESOURCE_EXHAUSTED and "--max-streams" in second.details
    assert servicer.open_streams == 0 and solver.passes == []
