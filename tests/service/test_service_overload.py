"""The service under pressure: streams shed load, non-readers are bounded, idle streams cannot lock out.

Real ``protores serve`` processes on loopback. No timing is asserted beyond generous
bounds; the figures themselves come from ``benchmarks/bench_overload.py``.
"""
from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import grpc
import numpy as np
import pytest

from protores.v1 import protores_pb2 as pb
from protores.v1 import protores_pb2_grpc as pb_grpc


pytestmark = pytest.mark.service


def _effector(k: int) -> "pb.Effector":
    return pb.Effector(joint_index=k % 19, type=pb.EFFECTOR_TYPE_POSITION,
                       target_position=pb.Vec3(x=0.01 * (k % 7), y=1.0, z=0.1))


# 64 effectors: the most expensive request to check, so a reader that checks every
# message falls far behind a client sending flat out.
HEAVY = pb.SolveRequest(effectors=[_effector(k) for k in range(64)])
LIGHT = pb.SolveRequest(effectors=[_effector(0)])


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS")


class FloodStream:
    """One stream sending ``request`` flat out for ``seconds``; records what it sent and got."""

    def __init__(self, address: str, request, seconds: float, read: bool = True):
        self.channel = grpc.insecure_channel(address)
        self.request = pb.SolveRequest()
        self.request.CopyFrom(request)
        self.seconds = seconds
        self.last_sent = 0
        self.stop = threading.Event()
        self.gaps = []  # at each answer: newest sequence sent - sequence answered
        self.answered, self.skipped, self.last_answered = 0, 0, 0
        self.error = None
        self.call = pb_grpc.PoseServiceStub(self.channel).SolveStream(self._requests(), timeout=seconds + 60)
        self.reader = threading.Thread(target=self._read, daemon=True) if read else None
        if self.reader:
            self.reader.start()

    def _requests(self):
        end = time.monotonic() + self.seconds
        while time.monotonic() < end and not self.stop.is_set():
            self.last_sent += 1
            self.request.sequence = self.last_sent
            yield self.request

    def _read(self):
        try:
            for response in self.call:
                self.gaps.append(self.last_sent - response.sequence)
                self.answered += 1
                self.skipped += response.skipped
                self.last_answered = response.sequence
        except grpc.RpcError as error:
            self.error = error

    def finish(self, timeout: float = 60.0):
        if self.reader:
            self.reader.join(timeout)
        else:
            self.stop.set()
            self.call.cancel()
        self.channel.close()


def test_a_flood_of_streams_gets_answers_to_recent_requests_and_keeps_every_invariant(serve):
    # Four streams sending 64-effector requests as fast as the client can: far more than
    # the server can check one by one. The server must answer recent requests (latest
    # wins before parsing, the transport buffering little), not requests that queued
    # behind thousands of their predecessors; and every stream stays exact.
    server = serve()
    try:
        streams = [FloodStream(server.address, HEAVY, seconds=4.0) for _ in range(4)]
        for stream in streams:
            stream.finish()
        for stream in streams:
            assert stream.error is None, stream.error
            assert stream.answered > 0
            assert stream.answered + stream.skipped == stream.last_sent, "answered + skipped == sent"
            assert stream.last_answered == stream.last_sent, "the newest request is always answered"
            late = stream.gaps[len(stream.gaps) // 2:]  # the second half, after any start-up
            # The server reads raw messages as they come and its transport reads ahead
            # 1 KiB per stream, so few requests are ever waiting; the old server, which
            # checked each one and let the window grow, lagged over a thousand behind.
            assert np.median(late) < 300, f"answers lag {np.median(late):.0f} requests behind the newest"
    finally:
        assert server.stop() == 0


def _thread_count(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("Threads:"):
            return int(line.split()[1])
    raise AssertionError("no Threads")


def test_open_streams_cost_the_server_no_threads(serve):
    # Every stream is a coroutine on the server's one event loop. The thread-pool server
    # this replaced took two threads per stream (the handler and its reader), and at
    # 64 streams x 60 Hz spent most of its CPU switching between them.
    server = serve()
    try:
        with grpc.insecure_channel(server.address) as channel:
            assert len(pb_grpc.PoseServiceStub(channel).Solve(LIGHT, timeout=20).local_rotations) > 0
        before = _thread_count(server.process.pid)
        streams = [FloodStream(server.address, LIGHT, seconds=3.0) for _ in range(32)]
        time.sleep(1.5)
        during = _thread_count(server.process.pid)
        for stream in streams:
            stream.finish()
        for stream in streams:
            assert stream.error is None, stream.error
            assert stream.answered > 0 and stream.last_answered == stream.last_sent
        assert during - before < 8, f"32 open streams took {during - before} more server threads"
    finally:
        assert server.stop() == 0


def test_senders_that_never_read_do_not_grow_the_server_without_bound(serve):
    # 16 streams sending flat out and never reading an answer: the server keeps at most
    # one answer and one raw request per stream, and bounds what the transport buffers.
    server = serve()
    try:
        time.sleep(0.5)
        start = _rss_mb(server.process.pid)
        streams = [FloodStream(server.address, LIGHT, seconds=60.0, read=False) for _ in range(16)]
        peak = start
        for _ in range(40):  # 20 s
            time.sleep(0.5)
            peak = max(peak, _rss_mb(server.process.pid))
        for stream in streams:
            stream.finish()
        time.sleep(2.0)
        after = _rss_mb(server.process.pid)
        assert server.alive()
        # The old server grew 1-2 MB/s here (19-43 MB in 20 s, depending on how fast the
        # clients got to send), and kept it after close; this one grows about 6 MB.
        assert peak - start < 14.0, f"RSS grew {peak - start:.1f} MB during the flood"
        assert after - start < 12.0, f"RSS stayed {after - start:.1f} MB above the start after close"
        # ... and still answers.
        with grpc.insecure_channel(server.address) as channel:
            assert len(pb_grpc.PoseServiceStub(channel).Solve(LIGHT, timeout=20).local_rotations) > 0
    finally:
        assert server.stop() == 0


def _silent_requests(release: threading.Event):
    release.wait(60)
    return
    yield  # a generator that sends nothing until released


def test_idle_streams_cannot_lock_out_unary_calls_and_are_closed_after_the_idle_timeout(serve):
    workers = 8
    server = serve("--workers", str(workers), "--stream-idle-timeout", "2")
    release = threading.Event()
    channel = grpc.insecure_channel(server.address)
    stub = pb_grpc.PoseServiceStub(channel)
    try:
        info = stub.GetInfo(pb.GetInfoRequest(), timeout=10)
        assert info.max_streams == 6, "the default: three quarters of --workers"
        assert info.stream_idle_timeout_seconds == 2.0
        assert info.max_concurrent_calls == workers
        # As many silent streams as there are workers: on the old server these took every
        # thread and every other call failed with RESOURCE_EXHAUSTED.
        opened = time.monotonic()
        calls = [stub.SolveStream(_silent_requests(release), timeout=60) for _ in range(workers)]
        outcomes = [None] * workers

        def wait_for_end(k):
            try:
                outcomes[k] = ("ok", list(calls[k]), time.monotonic() - opened)
            except grpc.RpcError as error:
                outcomes[k] = (error.code(), error.details(), time.monotonic() - opened)

        waiters = [threading.Thread(target=wait_for_end, args=(k,), daemon=True) for k in range(workers)]
        for waiter in waiters:
            waiter.start()
        time.sleep(0.5)
        assert len(stub.Solve(LIGHT, timeout=10).local_rotations) > 0, "unary calls keep their threads"
        assert stub.GetInfo(pb.GetInfoRequest(), timeout=10).max_streams == 6
        try:
            from grpc_health.v1 import health_pb2, health_pb2_grpc
        except ImportError:
            pass
        else:
            status = health_pb2_grpc.HealthStub(channel).Check(health_pb2.HealthCheckRequest(), timeout=10).status
            assert status == health_pb2.HealthCheckResponse.SERVING
        for waiter in waiters:
            waiter.join(30)
        codes = [outcome[0] for outcome in outcomes]
        assert codes.count(grpc.StatusCode.RESOURCE_EXHAUSTED) == 2, outcomes
        assert codes.count(grpc.StatusCode.DEADLINE_EXCEEDED) == 6, outcomes
        for code, details, when in outcomes:
            if code == grpc.StatusCode.RESOURCE_EXHAUSTED:
                assert "too many open streams (limit 6" in details
            else:
                assert "stream idle: no request for 2 s" in details
                assert when >= 1.5, "closed only once idle for the timeout"
        # Their threads and slots are back, and streams that end normally give theirs back
        # too: more streams one after another than the limit all open and are answered.
        for k in range(1, 9):
            answers = list(stub.SolveStream(iter([pb.SolveRequest(sequence=k, effectors=LIGHT.effectors)]),
                                            timeout=20))
            assert [a.sequence for a in answers] == [k]
    finally:
        release.set()
        channel.close()
        assert server.stop() == 0


def test_a_stream_that_keeps_sending_is_not_idle_and_limits_are_checked(serve):
    server = serve("--stream-idle-timeout", "1")
    try:
        with grpc.insecure_channel(server.address) as channel:
            stub = pb_grpc.PoseServiceStub(channel)

            def slow():  # one request every 0.4 s for 2.4 s: never 1 s without one
                for k in range(1, 7):
                    yield pb.SolveRequest(sequence=k, effectors=LIGHT.effectors)
                    time.sleep(0.4)

            answers = list(stub.SolveStream(slow(), timeout=30))
            assert answers[-1].sequence == 6
            assert len(answers) + sum(a.skipped for a in answers) == 6
    finally:
        assert server.stop() == 0
    for args, message in ((["--workers", "4", "--max-streams", "4"], "--max-streams must be 1..3"),
                          (["--stream-idle-timeout", "-1"], "--stream-idle-timeout must be >= 0"),
                          (["--stream-idle-timeout", "nan"], "--stream-idle-timeout must be >= 0")):
        with pytest.raises(RuntimeError, match="server did not start") as caught:
            serve(*args)
        assert message in str(caught.value)


def test_an_invalid_request_that_is_the_newest_still_ends_the_stream(serve):
    # Latest wins before validation: a bad request superseded before its turn may be
    # skipped, but a bad request that is the newest when its turn comes ends the stream.
    server = serve()
    try:
        with grpc.insecure_channel(server.address) as channel:
            stub = pb_grpc.PoseServiceStub(channel)
            bad = pb.SolveRequest(sequence=50, effectors=[pb.Effector(
                joint_index=0, type=pb.EFFECTOR_TYPE_ROTATION, rotation=pb.Quaternion())])
            requests = [pb.SolveRequest(sequence=k, effectors=HEAVY.effectors) for k in range(1, 50)] + [bad]
            with pytest.raises(grpc.RpcError) as caught:
                list(stub.SolveStream(iter(requests), timeout=30))
            assert caught.value.code() == grpc.StatusCode.INVALID_ARGUMENT
            assert "request sequence 50: effectors[0].rotation: zero quaternion" in caught.value.details()
    finally:
        assert server.stop() == 0


def test_serve_help_describes_the_stream_limits():
    out = subprocess.run([sys.executable, "-m", "protores.cli", "serve", "--help"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.split())
    assert "--max-streams" in text and "75% of --workers, 96 for 128" in text
    assert "--stream-idle-timeout" in text and "(default 60; 0 = never)" in text
