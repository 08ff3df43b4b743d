"""One server process against several: ``protores serve --processes N`` side by side.

    python benchmarks/bench_processes.py [--processes 2] [--clients 16 64] [--rounds 3]
                                         [--seconds 3] [--client-processes K]

Starts two real servers on loopback, ``--processes 1`` and ``--processes N`` (both
``--threads 1``, batching on), and drives each with closed-loop clients (every client
keeps one unary ``Solve`` outstanding, each on its own TCP connection, as separate
programs would be: the kernel spreads connections over the N workers). Rounds alternate
between the two servers so the machine's other load hits both alike; the table shows
the median solves/s, p50/p99 round trip over all rounds, the server's CPU use in cores
(its processes' CPU time over the wall time) and the ratio N : 1.

The load generator is Python too and needs CPU of its own: ``--client-processes K``
splits the clients over K processes (default: a quarter of the cores, at least 1). On a
machine with few cores the clients and the workers compete for them; the header gives
the core count, CPU model and load average so the figures can be read for what they are.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from bench_support import ServerProcess, cpu_model, serve_command

REPO = Path(__file__).resolve().parents[1]
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


class Server(ServerProcess):
    """A ``protores serve --processes N`` subprocess; ``cpu_seconds()`` over its processes."""

    def __init__(self, checkpoint: str, processes: int, threads: int):
        super().__init__(serve_command("--checkpoint", checkpoint, "--threads", str(threads),
                                       "--processes", str(processes)), stop_timeout=60.0)
        self.processes = processes

    def _pids(self):
        pids = [self.process.pid]
        for entry in Path("/proc").iterdir():
            if entry.name.isdigit():
                try:
                    fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                except OSError:
                    continue
                if int(fields[1]) == self.process.pid:
                    pids.append(int(entry.name))
        return pids

    def cpu_seconds(self) -> float:
        total = 0
        for pid in self._pids():
            try:
                fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            total += int(fields[11]) + int(fields[12])  # utime + stime
        return total / CLOCK_TICKS


def closed_loop(address: str, clients: int, seconds: float):
    """``clients`` calls outstanding on their own connections for ``seconds`` (after a
    short warm-up); returns (answered, errors, per-call latencies in seconds)."""
    sys.path.insert(0, str(REPO / "server"))
    import grpc

    from protores.v1 import protores_pb2 as pb
    from protores.v1 import protores_pb2_grpc as pb_grpc

    # Each channel its own TCP connection (else one process's channels share one).
    channels = [grpc.insecure_channel(address, options=[("grpc.use_local_subchannel_pool", 1)])
                for _ in range(clients)]
    stubs = [pb_grpc.PoseServiceStub(channel) for channel in channels]
    requests = [pb.SolveRequest(sequence=k, effectors=[pb.Effector(
        joint_index=0, type=pb.EFFECTOR_TYPE_POSITION, target_position=pb.Vec3(x=0.001 * k, y=1.0))])
        for k in range(clients)]
    for channel in channels:
        grpc.channel_ready_future(channel).result(timeout=30)
    lock = threading.Lock()
    state = {"answered": 0, "errors": 0, "open": clients, "measuring": False}
    latencies = []
    finished = threading.Event()
    deadline = [time.perf_counter() + 0.5]  # warm-up first

    def issue(k):
        started = time.perf_counter()
        future = stubs[k].Solve.future(requests[k], timeout=30)
        future.add_done_callback(lambda f, k=k, started=started: done(k, f, started))

    def done(k, future, started):
        now = time.perf_counter()
        with lock:
            if state["measuring"]:
                if future.exception() is None:
                    state["answered"] += 1
                    latencies.append(now - started)
                else:
                    state["errors"] += 1
            again = now < deadline[0]
            if not again:
                state["open"] -= 1
                if state["open"] == 0:
                    finished.set()
        if again:
            issue(k)

    for phase_seconds, measuring in ((0.5, False), (seconds, True)):
        finished.clear()
        state.update(open=clients, measuring=measuring)
        deadline[0] = time.perf_counter() + phase_seconds
        for k in range(clients):
            issue(k)
        finished.wait(60 + phase_seconds)
    for channel in channels:
        channel.close()
    return state["answered"], state["errors"], latencies


def _drive(pool, address: str, clients: int, seconds: float, client_processes: int):
    """Run ``clients`` over ``client_processes`` load generators; solves/s and latencies."""
    shares = [clients // client_processes + (i < clients % client_processes) for i in range(client_processes)]
    shares = [n for n in shares if n]
    if pool is None:
        results = [closed_loop(address, shares[0], seconds)]
    else:
        results = pool.starmap(closed_loop, [(address, n, seconds) for n in shares])
    answered = sum(r[0] for r in results)
    errors = sum(r[1] for r in results)
    latencies = [x for r in results for x in r[2]]
    return answered / seconds, errors, latencies


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", default=None, help="checkpoint (default: the shipped model)")
    parser.add_argument("--processes", type=int, default=2, help="processes of the second server (default 2)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per server process (default 1)")
    parser.add_argument("--clients", type=int, nargs="+", default=[16, 64], help="concurrent clients (default 16 64)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per setting (default 3)")
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds per round (default 3)")
    parser.add_argument("--client-processes", type=int, default=max(1, (os.cpu_count() or 1) // 4),
                        help="load-generator processes (default: a quarter of the cores, at least 1)")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "server"))
    from protores.checkpoint import DEFAULT_CHECKPOINT

    checkpoint = args.checkpoint or str(DEFAULT_CHECKPOINT)
    load_before = os.getloadavg()[0]
    servers = {1: Server(checkpoint, 1, args.threads), args.processes: Server(checkpoint, args.processes, args.threads)}
    pool = (multiprocessing.get_context("spawn").Pool(args.client_processes)
            if args.client_processes > 1 else None)
    rows = []
    try:
        for clients in args.clients:
            rates = {n: [] for n in servers}
            latencies = {n: [] for n in servers}
            cpu = {n: [] for n in servers}
            errors = 0
            for _ in range(args.rounds):
                for n, server in servers.items():
                    cpu_before, wall_before = server.cpu_seconds(), time.perf_counter()
                    rate, failed, lat = _drive(pool, server.address, clients, args.seconds, args.client_processes)
                    cpu[n].append((server.cpu_seconds() - cpu_before) / (time.perf_counter() - wall_before))
                    rates[n].append(rate)
                    latencies[n].extend(lat)
                    errors += failed
            one = float(np.median(rates[1]))
            for n in servers:
                rate = float(np.median(rates[n]))
                p50, p99 = (float(np.percentile(np.asarray(latencies[n]) * 1000.0, q)) for q in (50, 99))
                rows.append((f"{clients} clients", f"--processes {n}", f"{rate:.0f}", f"{p50:.2f}", f"{p99:.2f}",
                             f"{float(np.median(cpu[n])):.2f}", f"{rate / one:.2f}x",
                             f"{errors} errors" if errors else ""))
    finally:
        if pool is not None:
            pool.close()
        for server in servers.values():
            server.stop()

    print(f"CPU: {cpu_model()}; {os.cpu_count()} cores; load average {load_before:.2f} at the start, "
          f"{os.getloadavg()[0]:.2f} at the end")
    print(f"torch threads {args.threads} per server process; {args.client_processes} load-generator "
          f"process(es); {args.rounds} alternating rounds of {args.seconds:g} s; median solves/s, "
          f"latency percentiles over all rounds")
    header = ("load", "server", "solves/s", "p50 ms", "p99 ms", "server cores", "vs 1 process", "note")
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in rows:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(row, widths)) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
