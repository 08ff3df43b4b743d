"""Serving benchmark: in-process solve, gRPC round trip, a 120 Hz drag stream, throughput.

    python benchmarks/bench_serving.py [--checkpoint FILE] [--threads 1] [--quick]

Prints one table. Every server is a real ``protores serve`` subprocess on loopback
(``--port 0``); clients run in this process. Rows:

* in-process ``Solver.solve`` at batch 1 (p50/p99), without and with refinement
  (interleaved; the refined row says what refinement adds: target <= 3 ms);
* gRPC unary ``Solve`` round trip from one client (p50/p99), plain and refined;
* a 120 Hz ``SolveStream`` for a few seconds: p99 latency from send to the answer of
  each answered request, and how many requests were skipped (latest wins);
* aggregate solves/s with 1, 4, 16 and 64 concurrent closed-loop clients (each keeps one
  call outstanding), with batching on (``--max-batch 64``) and off (``--max-batch 1``).

Targets (the serving targets, shipped model, the project's 2-core machine): unary p50 <= 5 ms;
120 Hz stream p99 <= 20 ms; 16 clients >= 3x one client with batching on. The table
says whether each was met. Other work on the machine changes every figure: note it.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from bench_support import ServerProcess, serve_command

REPO = Path(__file__).resolve().parents[1]


def _percentiles(seconds):
    values = np.asarray(seconds) * 1000.0
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def _request_effectors():
    from protores.effector_json import effectors_from_json

    return effectors_from_json(json.loads((REPO / "examples" / "effectors.json").read_text()))


def _varied(effectors, k):
    """A copy of the example with the first position target moved a little (a drag)."""
    from protores.v1 import protores_pb2 as pb

    out = [pb.Effector() for _ in effectors]
    for o, e in zip(out, effectors):
        o.CopyFrom(e)
    out[2].target_position.x += 0.002 * (k % 100)
    return out


def bench_in_process(checkpoint, threads, refine, count):
    """Plain and refined ``Solver.solve`` at batch 1, interleaved request by request so
    the machine's other load hits both alike; the refined row says what refinement adds."""
    from protores.service.validation import validate_request
    from protores.solver import Solver
    from protores.v1 import protores_pb2 as pb

    solver = Solver.load(checkpoint, threads=threads)
    index = {n: i for i, n in enumerate(solver.skeleton.names)}
    batch = validate_request(pb.SolveRequest(effectors=_request_effectors()), index, solver.max_effectors).batch
    settings = (0, refine) if refine > 0 else (0,)
    times = {iterations: [] for iterations in settings}
    try:
        for _ in range(10):
            for iterations in settings:
                solver.solve(batch, refine_iterations=iterations)
    except ImportError as exc:  # refinement needs nothing extra, but say so if it fails
        return solver.model_id, [("in-process solve, batch 1, refine", "n/a", f"({exc})", "")]
    for _ in range(count):
        for iterations in settings:
            start = time.perf_counter()
            solver.solve(batch, refine_iterations=iterations)
            times[iterations].append(time.perf_counter() - start)
    rows = []
    plain_p50 = _percentiles(times[0])[0]
    for iterations in settings:
        p50, p99 = _percentiles(times[iterations])
        note = ""
        if iterations:
            added = p50 - plain_p50
            note = f"adds {added:.2f} ms at p50, target <= 3 ms: " + ("met" if added <= 3.0 else "NOT met")
        rows.append((f"in-process solve, batch 1, refine {iterations}", f"p50 {p50:.2f} ms",
                     f"p99 {p99:.2f} ms", note))
    return solver.model_id, rows


def bench_unary(address, count, refine):
    """Round trips from one client; plain and refined requests interleaved."""
    from protores.client import PoseClient

    effectors = _request_effectors()
    settings = (-1, refine) if refine > 0 else (-1,)  # -1 = off, whatever the server's default
    times = {iterations: [] for iterations in settings}
    with PoseClient(address) as client:
        for k in range(20):
            for iterations in settings:
                client.solve(_varied(effectors, k), refine_iterations=iterations)
        for k in range(count):
            for iterations in settings:
                start = time.perf_counter()
                client.solve(_varied(effectors, k), refine_iterations=iterations)
                times[iterations].append(time.perf_counter() - start)
    return {iterations: _percentiles(values) for iterations, values in times.items()}


def bench_stream(address, seconds, rate=120.0):
    from protores.client import PoseClient

    effectors = _request_effectors()
    sent_at = {}
    latencies = []
    with PoseClient(address) as client:
        drag = client.stream(return_global=True)
        done = threading.Event()

        def read():
            for pose in drag:
                latencies.append(time.perf_counter() - sent_at[pose.sequence])
            done.set()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        period = 1.0 / rate
        start = time.perf_counter()
        k = 0
        while time.perf_counter() - start < seconds:
            k += 1
            sent_at[k] = time.perf_counter()
            drag.send(_varied(effectors, k))
            next_time = start + k * period
            time.sleep(max(0.0, next_time - time.perf_counter()))
        drag.close()
        done.wait(30)
    p50, p99 = _percentiles(latencies)
    return k, len(latencies), drag.skipped, p50, p99


def bench_throughput(address, clients, seconds):
    """Closed loop: ``clients`` calls outstanding at all times; returns solves per second."""
    import grpc

    from protores.v1 import protores_pb2_grpc as pb_grpc
    from protores.wire import encode_request

    effectors = _request_effectors()
    requests = [encode_request(_varied(effectors, k), k, True, 0) for k in range(clients)]
    channels = [grpc.insecure_channel(address) for _ in range(min(clients, 8))]
    stubs = [pb_grpc.PoseServiceStub(c) for c in channels]
    lock = threading.Lock()
    state = {"done": 0, "errors": 0, "open": 0, "batch_sum": 0}
    finished = threading.Event()
    deadline = [0.0]

    def issue(k):
        future = stubs[k % len(stubs)].Solve.future(requests[k], timeout=30)
        future.add_done_callback(lambda f, k=k: on_done(k, f))

    def on_done(k, future):
        with lock:
            if future.exception() is None:
                state["done"] += 1
                state["batch_sum"] += future.result().batch_size
            else:
                state["errors"] += 1
            again = time.perf_counter() < deadline[0]
            if not again:
                state["open"] -= 1
                if state["open"] == 0:
                    finished.set()
        if again:
            issue(k)

    # warm up, then measure
    deadline[0] = time.perf_counter() + 0.5
    state["open"] = clients
    for k in range(clients):
        issue(k)
    finished.wait(60)
    finished.clear()
    state.update(done=0, errors=0, open=clients, batch_sum=0)
    start = time.perf_counter()
    deadline[0] = start + seconds
    for k in range(clients):
        issue(k)
    finished.wait(60 + seconds)
    elapsed = time.perf_counter() - start
    for c in channels:
        c.close()
    return state["done"] / elapsed, state["errors"], state["batch_sum"] / max(state["done"], 1)


def scaling_only(checkpoint, threads, rounds, seconds) -> int:
    """1 and 16 clients alternating on one batching server; medians and their ratio."""
    server = ServerProcess(serve_command("--checkpoint", checkpoint, "--threads", str(threads), "--max-batch", "64"))
    try:
        rates = {1: [], 16: []}
        for _ in range(rounds):
            for clients in rates:
                rates[clients].append(bench_throughput(server.address, clients, seconds)[0])
    finally:
        server.stop()
    one, sixteen = float(np.median(rates[1])), float(np.median(rates[16]))
    print(f"1 client {one:.0f} solves/s, 16 clients {sixteen:.0f} solves/s, ratio {sixteen / one:.2f}x "
          f"(median of {rounds} rounds of {seconds:.0f} s; load average {os.getloadavg()[0]:.2f})")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", default=None, help="checkpoint (default: the shipped model)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads of the solver/server (default 1)")
    parser.add_argument("--refine", type=int, default=None,
                        help="refinement iterations for the refined rows, 0 = none "
                             "(default: protores.refine.RECOMMENDED_REFINE_ITERATIONS)")
    parser.add_argument("--quick", action="store_true", help="fewer requests and shorter runs")
    parser.add_argument("--scaling-only", action="store_true",
                        help="only 1 and 16 closed-loop clients on one batching server, alternating, "
                             "and their ratio (a quick A/B of server-side changes)")
    parser.add_argument("--rounds", type=int, default=3,
                        help="alternating rounds per throughput setting; the median is shown (default 3)")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "server"))
    from protores.checkpoint import DEFAULT_CHECKPOINT

    from protores.refine import RECOMMENDED_REFINE_ITERATIONS

    checkpoint = args.checkpoint or str(DEFAULT_CHECKPOINT)
    if args.refine is None:
        args.refine = RECOMMENDED_REFINE_ITERATIONS
    count = 100 if args.quick else 400
    seconds = 1.0 if args.quick else 2.0
    if args.scaling_only:
        return scaling_only(checkpoint, args.threads, args.rounds, seconds)
    model_id, rows = bench_in_process(checkpoint, args.threads, args.refine, count)

    common = ["--checkpoint", checkpoint, "--threads", str(args.threads)]
    throughput = {}
    batching_on = ServerProcess(serve_command(*common, "--max-batch", "64"))
    batching_off = ServerProcess(serve_command(*common, "--max-batch", "1"))
    try:
        unary = bench_unary(batching_on.address, count, args.refine)
        p50, p99 = unary[-1]
        rows.append(("gRPC unary Solve round trip, 1 client", f"p50 {p50:.2f} ms", f"p99 {p99:.2f} ms",
                     "target p50 <= 5 ms: " + ("met" if p50 <= 5.0 else "NOT met")))
        if args.refine > 0:
            r50, r99 = unary[args.refine]
            rows.append((f"gRPC unary Solve round trip, refine {args.refine}", f"p50 {r50:.2f} ms",
                         f"p99 {r99:.2f} ms", f"adds {r50 - p50:.2f} ms at p50"))
        sent, answered, skipped, s50, s99 = bench_stream(batching_on.address, 2.0 if args.quick else 5.0)
        rows.append((f"120 Hz SolveStream, {sent} sent, {answered} answered", f"p99 {s99:.2f} ms",
                     f"skipped {skipped}", "target p99 <= 20 ms: " + ("met" if s99 <= 20.0 else "NOT met")))
        # Short rounds alternating between the two servers, median per setting, so slow
        # changes in the machine's other load hit both settings alike.
        for clients in (1, 4, 16, 64):
            rates = {"on": [], "off": []}
            batches = []
            errors = 0
            for _ in range(args.rounds):
                for name, server in (("on", batching_on), ("off", batching_off)):
                    rate, failed, mean_batch = bench_throughput(server.address, clients, seconds)
                    rates[name].append(rate)
                    errors += failed
                    if name == "on":
                        batches.append(mean_batch)
            throughput[clients] = (float(np.median(rates["on"])), float(np.median(rates["off"])), errors,
                                   float(np.mean(batches)))
    finally:
        batching_on.stop()
        batching_off.stop()
    for clients in (1, 4, 16, 64):
        on, off, errors, mean_batch = throughput[clients]
        note = f"mean batch {mean_batch:.1f}"
        if clients == 16:
            ratio = on / throughput[1][0]
            note += f"; {ratio:.1f}x 1 client, target >= 3x: " + ("met" if ratio >= 3.0 else "NOT met")
        rows.append((f"{clients} concurrent clients, solves/s", f"batching on {on:.0f}", f"off {off:.0f}",
                     note + (f" ({errors} errors)" if errors else "")))

    print(f"model {model_id}; torch threads {args.threads}; cpu count {os.cpu_count()}; "
          f"load average {os.getloadavg()[0]:.2f} at the end")
    widths = [max(len(str(r[i])) for r in rows) for i in range(4)]
    header = ("measurement", "value", "value", "note")
    widths = [max(w, len(h)) for w, h in zip(widths, header)]
    line = "| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |"
    print(line)
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in rows:
        print("| " + " | ".join(str(c).ljust(w) for c, w in zip(row, widths)) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
