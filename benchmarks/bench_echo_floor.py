"""gRPC unary round trip of ``protores serve`` beside grpcio's own floor, in one run.

    python benchmarks/bench_echo_floor.py [--checkpoint FILE] [--calls 2000]

Four servers, each a subprocess on loopback:

* **echo**: a minimal grpcio server (this file, ``--echo-server``; sync, a thread pool)
  that answers each call with a fixed reply of the size of a real ``SolveResponse`` —
  grpcio-python's floor for these message sizes, with no protobuf parsing and no work;
* **echo, aio**: the same on grpc.aio (``--echo-api aio``), the API ``protores serve``
  is built on — its floor;
* **protores, traced**: ``protores serve`` as shipped (the traced forward);
* **protores, eager**: the same with ``PROTORES_NO_JIT=1``;
* with ``--compare REV``, also ``protores serve`` from git revision REV (traced), to set
  a server change against the one before it in the same run.

One client in this process sends the same pre-serialised ``SolveRequest`` (the README
example's effectors) to all three, call by call in turn, so the machine's other load hits
them alike, and receives raw bytes (no client-side parsing in any row). Prints the CPU
model and load average, p50/p99 per server and each round trip / echo floor ratio (both
floors) and each server's own ``solve_seconds`` (p50: the solve inside the server); then
the mean time of each part of the call that runs inside the server (parsing, validation,
the solve, the batcher's bookkeeping, the response), measured in
this process.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from concurrent import futures
from pathlib import Path

import numpy as np

from bench_support import ServerProcess, checkout, cpu_model, load_average, serve_command

REPO = Path(__file__).resolve().parents[1]
SOLVE_METHOD = "/protores.v1.PoseService/Solve"
ECHO_METHOD = "/bench.Echo/Echo"


def run_echo_server(reply_bytes: int, workers: int, api: str = "sync") -> int:
    """The echo server: bytes in, a fixed ``reply_bytes`` reply out; runs until killed."""
    import grpc

    reply = b"\x00" * reply_bytes
    if api == "aio":
        import asyncio

        import grpc.aio

        async def echo(request, context):
            return reply

        async def serve_aio():
            server = grpc.aio.server(handlers=[grpc.method_handlers_generic_handler(
                "bench.Echo", {"Echo": grpc.unary_unary_rpc_method_handler(echo)})])
            port = server.add_insecure_port("127.0.0.1:0")
            await server.start()
            print(f"echo: listening on 127.0.0.1:{port}", flush=True)
            await server.wait_for_termination()

        asyncio.run(serve_aio())
        return 0
    handler = grpc.method_handlers_generic_handler(
        "bench.Echo", {"Echo": grpc.unary_unary_rpc_method_handler(lambda request, context: reply)})
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=workers), handlers=[handler])
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    print(f"echo: listening on 127.0.0.1:{port}", flush=True)
    server.wait_for_termination()
    return 0


def example_request() -> bytes:
    from protores.client import effectors_from_json
    from protores.wire import encode_request

    effectors = effectors_from_json(json.loads((REPO / "examples" / "effectors.json").read_text()))
    return encode_request(effectors, 1, True, -1).SerializeToString()  # refinement off


def time_round_trips(calls: dict, count: int, seed: int = 0) -> dict:
    """p50/p99 ms of each zero-argument call, run in turn ``count`` times after a warm-up.

    Each round takes the servers in a fresh (seeded) random order: in a fixed order the
    server timed right after a heavy one (the eager server) paid 5-13 % for its place.
    """
    for _ in range(50):
        for call in calls.values():
            call()
    times = {name: [] for name in calls}
    order = list(calls.items())
    rng = random.Random(seed)
    for _ in range(count):
        rng.shuffle(order)
        for name, call in order:
            start = time.perf_counter()
            call()
            times[name].append(time.perf_counter() - start)
    return {name: (float(np.percentile(v, 50)) * 1e3, float(np.percentile(v, 99)) * 1e3) for name, v in times.items()}


def server_solve_ms(calls: dict, count: int) -> dict:
    """p50 of each server's own ``solve_seconds`` (the solver's whole call, inside the
    server), in ms: what of the round trip is the solve."""
    from protores.v1 import protores_pb2 as pb

    out = {}
    for name, call in calls.items():
        seconds = [pb.SolveResponse.FromString(call()).solve_seconds for _ in range(count)]
        out[name] = float(np.percentile(seconds, 50)) * 1e3
    return out


def in_process_parts(checkpoint: str, threads: int, request: bytes, count: int) -> dict:
    """Mean ms of each part of a unary Solve that runs inside the server, one after another."""
    from protores.cpu_threads import set_cpu_threads
    from protores.service.batching import Batcher
    from protores.service.jobs import JobMaker
    from protores.solver import Solver
    from protores.wire import decode_request

    set_cpu_threads(threads)
    solver = Solver.load(checkpoint, threads=threads)
    batcher = Batcher(solver)  # not started: try_solve_alone solves on this thread
    jobs = JobMaker({name: i for i, name in enumerate(solver.skeleton.names)}, solver.max_effectors, 0,
                    solver.model_id)
    message = decode_request(request)
    job = jobs.make_job(message)
    batcher.try_solve_alone(job)
    response = jobs.response(job)

    def solve_job():
        batcher.try_solve_alone(jobs.make_job(message))

    parts = {
        "parse the request": lambda: decode_request(request),
        "validate it": lambda: jobs.make_job(message),
        "solver.solve": lambda: solver.solve(job.batch, refine_iterations=0),
        "validate + solve as the batcher does": solve_job,
        "build the response": lambda: jobs.response(job),
        "serialise it": response.SerializeToString,
    }
    out = {}
    for name, part in parts.items():
        for _ in range(min(100, count)):
            part()
        start = time.perf_counter()
        for _ in range(count):
            part()
        out[name] = (time.perf_counter() - start) / count * 1e3
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", default=None, help="checkpoint (default: the shipped model)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the servers (default 1)")
    parser.add_argument("--calls", type=int, default=2000, help="round trips per server (default 2000)")
    parser.add_argument("--compare", default=None, metavar="REV",
                        help="also time the server code of git revision REV (traced), interleaved with the rest")
    parser.add_argument("--echo-server", type=int, metavar="REPLY_BYTES", help=argparse.SUPPRESS)
    parser.add_argument("--echo-api", default="sync", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo_server is not None:
        return run_echo_server(args.echo_server, workers=16, api=args.echo_api)
    sys.path.insert(0, str(REPO / "server"))
    import grpc

    from protores.checkpoint import DEFAULT_CHECKPOINT

    checkpoint = args.checkpoint or str(DEFAULT_CHECKPOINT)
    request = example_request()
    serve = serve_command("--checkpoint", checkpoint, "--threads", str(args.threads))
    servers = {"protores, traced": ServerProcess(serve, {"PROTORES_NO_JIT": "0"}),
               "protores, eager": ServerProcess(serve, {"PROTORES_NO_JIT": "1"})}
    if args.compare:
        source = checkout(args.compare, Path(tempfile.mkdtemp(prefix="protores-bench-")) / "baseline")
        servers[f"protores {args.compare}, traced"] = ServerProcess(
            serve, {"PROTORES_NO_JIT": "0", "PYTHONPATH": os.pathsep.join(
                [str(source / "server"), os.environ.get("PYTHONPATH", "")])}, cwd=source)
    channels = []
    try:
        calls = {}
        for name, server in servers.items():
            channel = grpc.insecure_channel(server.address)
            channels.append(channel)
            calls[name] = (lambda method: lambda: method(request, timeout=30))(channel.unary_unary(SOLVE_METHOD))
        reply_bytes = len(calls["protores, traced"]())
        echo_calls = {}
        for name, api in (("echo", "sync"), ("echo, aio", "aio")):
            servers[name] = ServerProcess([sys.executable, __file__, "--echo-server", str(reply_bytes),
                                           "--echo-api", api])
            channel = grpc.insecure_channel(servers[name].address)
            channels.append(channel)
            echo_calls[name] = (lambda method: lambda: method(request, timeout=30))(channel.unary_unary(ECHO_METHOD))
        solve_calls = calls
        calls = {**echo_calls, **calls}
        results = time_round_trips(calls, args.calls)
        solve_ms = server_solve_ms(solve_calls, min(args.calls, 500))
    finally:
        for channel in channels:
            channel.close()
        for server in servers.values():
            server.stop()
    import torch

    floor, aio_floor = results["echo"][0], results["echo, aio"][0]
    print(f"CPU {cpu_model()} ({os.cpu_count()} logical); load average "
          f"{load_average()} at the end; grpcio {grpc.__version__}, "
          f"torch {torch.__version__}, {args.threads} torch thread(s)")
    print(f"unary round trip, one client, {args.calls} calls per server interleaved in a fresh random order each round; request {len(request)} B, "
          f"reply {reply_bytes} B")
    print("| server | p50 ms | p99 ms | p50 / echo floor | p50 / aio echo floor | its solve_seconds p50 ms |\n"
          "| --- | ---: | ---: | ---: | ---: | ---: |")
    for name in ["echo", "echo, aio", "protores, traced", "protores, eager"] + [n for n in results if args.compare and args.compare in n]:
        p50, p99 = results[name]
        solve = f"{solve_ms[name]:.3f}" if name in solve_ms else ""
        print(f"| {name} | {p50:.3f} | {p99:.3f} | {p50 / floor:.2f}x | {p50 / aio_floor:.2f}x | {solve} |")
    parts = in_process_parts(checkpoint, args.threads, request, args.calls)
    print(f"\nin the server's process (mean of {args.calls} calls each):")
    print("| part | ms |\n| --- | ---: |")
    for name, ms in parts.items():
        print(f"| {name} | {ms:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
