"""``protores serve --processes N``: several server processes on one port (Linux)."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Set

import grpc
import pytest

from protores.cli import main
from protores.v1 import protores_pb2 as pb
from protores.v1 import protores_pb2_grpc as pb_grpc

from service_support import REPO, ServerProcess, shipped_checkpoint

pytestmark = [pytest.mark.service,
              pytest.mark.skipif(not sys.platform.startswith("linux"), reason="--processes N > 1 is Linux only")]

TCP_LISTEN, TCP_ESTABLISHED = "0A", "01"


def _args(*extra: str) -> List[str]:
    return ["--port", "0", "--threads", "1", "--checkpoint", str(shipped_checkpoint()), *extra]


def _children(pid: int) -> List[int]:
    """Live processes whose parent is ``pid`` (from /proc/*/stat)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return sorted(found)


def _server_sockets(port: int, state: str) -> Set[str]:
    """Socket inodes whose local port is ``port`` in TCP ``state`` (IPv4 and IPv6)."""
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as lines:
            next(lines)
            for line in lines:
                fields = line.split()
                if int(fields[1].rsplit(":", 1)[1], 16) == port and fields[3] == state:
                    inodes.add(fields[9])
    return inodes


def _owners(pids: List[int], inodes: Set[str]) -> Dict[int, int]:
    """How many of ``inodes`` each process holds open."""
    counts = {}
    for pid in pids:
        held = 0
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            held += target.startswith("socket:[") and target[8:-1] in inodes
        counts[pid] = held
    return counts


def _serve_subprocess(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "protores.cli", "serve", "--threads", "1",
                           "--checkpoint", str(shipped_checkpoint()), *args],
                          capture_output=True, text=True, timeout=60, cwd=str(REPO))


def _request(x: float, sequence: int = 0) -> pb.SolveRequest:
    return pb.SolveRequest(sequence=sequence, effectors=[pb.Effector(
        joint_index=0, type=pb.EFFECTOR_TYPE_POSITION, target_position=pb.Vec3(x=x, y=1.0))])


def _own_channel(address: str) -> grpc.Channel:
    # Channels in one process share connections unless told not to: each client here
    # must be its own TCP connection, as separate programs' would be.
    return grpc.insecure_channel(address, options=[("grpc.use_local_subchannel_pool", 1)])


def test_two_processes_share_the_port_serve_every_client_and_stop_cleanly():
    proc = ServerProcess(_args("--processes", "2"))
    channels = []
    try:
        assert proc.stdout_lines == [f"protores: listening on 127.0.0.1:{proc.port}\n"]
        workers = _children(proc.process.pid)
        assert len(workers) == 2, f"children {workers}; stderr:\n{proc.stderr_text()}"
        assert len(_owners(workers, _server_sockets(proc.port, TCP_LISTEN))) == 2
        assert all(n == 1 for n in _owners(workers, _server_sockets(proc.port, TCP_LISTEN)).values())
        # Clients connect until the kernel has given both workers a connection (each
        # connection lands on one of two listeners: 32 all on one is a 2^-31 chance).
        per_worker = {}
        for k in range(32):
            channel = _own_channel(proc.address)
            channels.append(channel)
            stub = pb_grpc.PoseServiceStub(channel)
            answer = stub.Solve(_request(0.01 * k, k), timeout=20)
            assert answer.sequence == k and len(answer.local_rotations) == 4 * 19
            answers = list(stub.SolveStream(iter([_request(0.0, 1), _request(0.1, 2)]), timeout=20))
            assert answers and answers[-1].sequence == 2
            assert sum(1 + a.skipped for a in answers) == 2
            per_worker = _owners(workers, _server_sockets(proc.port, TCP_ESTABLISHED))
            if len(channels) >= 4 and all(per_worker.values()):
                break
        assert all(per_worker.values()), f"connections per worker {per_worker}"
        assert sum(per_worker.values()) == len(channels)  # a connection stays where it landed
        for index in (1, 2):
            assert f"[worker {index} pid " in proc.stderr_text()
        # A second group on the same port is refused at once, in one line; so is a
        # single server (after loading its model): the port is not silently shared.
        busy = f"protores serve: error: cannot listen on 127.0.0.1:{proc.port} (address in use or not available)"
        second_group = _serve_subprocess("--port", str(proc.port), "--processes", "2")
        assert (second_group.returncode, second_group.stdout) == (2, "")
        assert second_group.stderr.splitlines() == [busy]
        single = _serve_subprocess("--port", str(proc.port))
        assert (single.returncode, single.stdout) == (2, "")
        assert busy in single.stderr.splitlines(), single.stderr
    finally:
        for channel in channels:
            channel.close()
        code = proc.stop()
    assert code == 0, f"exit {code}; stderr:\n{proc.stderr_text()}"
    assert proc.process.stdout.read() == ""  # the ready line was the only one
    assert [pid for pid in workers if Path(f"/proc/{pid}").exists()] == []
    assert proc.stderr_text().count("protores serve: stopped") == 3  # two workers, then the parent


def test_a_worker_that_dies_stops_the_group_with_status_one():
    proc = ServerProcess(_args("--processes", "2"))
    workers = _children(proc.process.pid)
    try:
        assert len(workers) == 2
        os.kill(workers[0], signal.SIGKILL)
        code = proc.process.wait(30)
    finally:
        proc.stop()
    assert code == 1
    assert "exited while serving with status -9; stopping the others" in proc.stderr_text()
    assert [pid for pid in workers if Path(f"/proc/{pid}").exists()] == []


def test_sigterm_while_the_workers_start_exits_zero_with_no_worker_left():
    env = dict(os.environ, PYTHONUNBUFFERED="1", OMP_NUM_THREADS="1")
    process = subprocess.Popen([sys.executable, "-m", "protores.cli", "serve", *_args("--processes", "2")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=str(REPO))
    line = process.stderr.readline()
    assert line.startswith("protores serve: started 2 processes on 127.0.0.1:"), line
    workers = _children(process.pid)
    process.send_signal(signal.SIGTERM)  # the workers are still starting Python
    out, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    assert out == ""  # never announced
    assert len(workers) == 2
    assert [pid for pid in workers if Path(f"/proc/{pid}").exists()] == []


def test_a_busy_port_is_one_clear_error(capsys):
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        code = main(["serve", "--port", str(port), "--processes", "2", "--checkpoint", str(shipped_checkpoint())])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.splitlines() == [f"protores serve: error: cannot listen on 127.0.0.1:{port} "
                                "(address in use or not available)"]


@pytest.mark.parametrize("count", ["0", "-3"])
def test_processes_must_be_at_least_one(capsys, count):
    code = main(["serve", "--processes", count, "--checkpoint", str(shipped_checkpoint())])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.splitlines() == [f"protores serve: error: --processes must be >= 1, got {count}"]


def test_a_worker_start_up_error_is_reported_once(tmp_path, capsys):
    missing = tmp_path / "missing.pt"
    code = main(["serve", "--port", "0", "--processes", "2", "--checkpoint", str(missing)])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    errors = [line for line in err.splitlines() if line.startswith("protores serve: error:")]
    assert len(errors) == 1 and str(tmp_path / "missing") in errors[0], err
    assert "Traceback" not in err
