"""Overload benchmark: answered-request age under N streams x 60 Hz, RSS over a non-reading flood.

    python benchmarks/bench_overload.py [--seconds 4] [--streams 16,32,64] [--flood-seconds 20]

Every server is a real ``protores serve`` subprocess on loopback (``--port 0``). The
stream clients run in two helper processes of this script (``--client``), so the
clients' own Python work is not serialised behind one GIL. Rows:

* for each N in ``--streams`` and each client API in ``--client-api`` (``sync``: a
  thread per stream, like ``protores.client``; ``aio``: coroutines on one event loop per
  client process): N ``SolveStream`` s, each sending one request every
  1/60 s for ``--seconds`` (a real-time client: when its sender falls behind it sends the
  current frame, it does not catch up). The **age** of an answer is the time from
  sending the request it answers to receiving that answer; p50/p99 over every answer
  after the first second. It also checks each stream's invariant: answered + skipped ==
  sent and the last request sent is answered.
* the non-reading flood: ``--flood-streams`` streams sending as fast as the transport
  lets them for ``--flood-seconds`` and never reading an answer; the server's VmRSS at
  the start, its peak, at the end of the flood, and 3 s after the streams were cancelled.

``--compare REV`` also runs every row against the server code of git revision REV
(extracted with ``git archive`` into a temporary folder) and prints both side by side, with ratios.
The header names the CPU model and the load average: on a shared machine every figure
moves with what else runs.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench_support import ServerProcess, checkout, cpu_model, load_average, serve_command

REPO = Path(__file__).resolve().parents[1]
RATE_HZ = 60.0
WARM_UP_S = 1.0


class Server(ServerProcess):
    """``protores serve --port 0`` from ``source`` (a repository root)."""

    def __init__(self, source: Path, args):
        env = {"OMP_NUM_THREADS": "1",
               "PYTHONPATH": os.pathsep.join([str(source / "server"), os.environ.get("PYTHONPATH", "")])}
        super().__init__(serve_command("--threads", "1", *args), env=env, cwd=source)

    def cpu_seconds(self) -> float:
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime

    def rss_mb(self) -> float:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
        return float("nan")


# ---------------------------------------------------------------- client side
def _base_request():
    from protores.client import effectors_from_json
    from protores.wire import encode_request

    effectors = effectors_from_json(json.loads((REPO / "examples" / "effectors.json").read_text()))
    return encode_request(effectors, 0, True, 0)


class PacedStream:
    """One real-time stream's pacing and bookkeeping, for either client API.

    :meth:`step` says what to do now: ``(request, pause)``, where ``request`` is the frame
    to send (None: the current frame went out already) and ``pause`` the seconds until the
    next frame; ``None`` once ``seconds`` are over. :meth:`answered` takes each answer.
    """

    def __init__(self, seconds: float, rate: float):
        self.seconds, self.period = seconds, 1.0 / rate
        self.request = _base_request()
        self.sent_at = {}
        self.sent = self.last_sent = 0
        self.ages, self.answered_count, self.skipped, self.last_answered = [], 0, 0, 0
        self.start = time.perf_counter()

    def step(self):
        now = time.perf_counter()
        if now - self.start >= self.seconds:
            return None
        frame = int((now - self.start) / self.period) + 1
        request = None
        if frame > self.last_sent:
            request = self.request
            request.sequence = frame
            request.effectors[2].target_position.x = 0.3 + 0.002 * (frame % 100)
            self.sent_at[frame] = time.perf_counter()
            self.sent += 1
            self.last_sent = frame
        return request, max(0.0, self.start + frame * self.period - time.perf_counter())

    def answered(self, response) -> None:
        now = time.perf_counter()
        self.answered_count += 1
        self.skipped += response.skipped
        self.last_answered = response.sequence
        sent = self.sent_at.get(response.sequence)
        if sent is not None and sent - self.start >= WARM_UP_S:
            self.ages.append(now - sent)

    def result(self, error) -> dict:
        return dict(ages=self.ages, sent=self.sent, answered=self.answered_count, skipped=self.skipped,
                    last_sent=self.last_sent, last_answered=self.last_answered, error=error)


def run_paced_stream(stub, seconds: float, rate: float, result: dict) -> None:
    """One real-time stream on the sync API; fills ``result`` (see :class:`PacedStream`)."""
    pacer = PacedStream(seconds, rate)

    def requests():
        while True:
            step = pacer.step()
            if step is None:
                return
            if step[0] is not None:
                yield step[0]
            time.sleep(step[1])

    error = None
    try:
        for response in stub.SolveStream(requests(), timeout=seconds + 60):
            pacer.answered(response)
    except Exception as exc:  # reported, not raised: the table says so
        error = f"{type(exc).__name__}: {exc}"
    result.update(pacer.result(error))


async def run_paced_stream_aio(stub, seconds: float, rate: float, result: dict) -> None:
    """:func:`run_paced_stream` on grpc.aio."""
    import asyncio

    pacer = PacedStream(seconds, rate)

    async def requests():
        while True:
            step = pacer.step()
            if step is None:
                return
            if step[0] is not None:
                yield step[0]
            await asyncio.sleep(step[1])

    error = None
    try:
        async for response in stub.SolveStream(requests(), timeout=seconds + 60):
            pacer.answered(response)
    except Exception as exc:  # reported, not raised: the table says so
        error = f"{type(exc).__name__}: {exc}"
    result.update(pacer.result(error))


def client_main_aio(address: str, streams: int, seconds: float, rate: float) -> int:
    """``--client --client-api aio``: the streams as coroutines on one event loop."""
    import asyncio

    import grpc.aio

    from protores.v1 import protores_pb2_grpc as pb_grpc

    async def run_all():
        channels = [grpc.aio.insecure_channel(address) for _ in range(streams)]
        results = [dict() for _ in range(streams)]
        await asyncio.gather(*[run_paced_stream_aio(pb_grpc.PoseServiceStub(channel), seconds, rate, result)
                               for channel, result in zip(channels, results)])
        for channel in channels:
            await channel.close()
        return results

    print(json.dumps(asyncio.run(run_all())))
    return 0


def client_main(address: str, streams: int, seconds: float, rate: float) -> int:
    """``--client``: run ``streams`` paced streams, a thread each; print one JSON line of results."""
    import grpc

    from protores.v1 import protores_pb2_grpc as pb_grpc

    channels = [grpc.insecure_channel(address) for _ in range(streams)]
    results = [dict() for _ in range(streams)]
    threads = [threading.Thread(target=run_paced_stream,
                                args=(pb_grpc.PoseServiceStub(channels[k]), seconds, rate, results[k]))
               for k in range(streams)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(seconds + 90)
    for channel in channels:
        channel.close()
    print(json.dumps(results))
    return 0


def _children_cpu_seconds() -> float:
    times = os.times()
    return times.children_user + times.children_system


def bench_ages(server: Server, streams: int, seconds: float, processes: int = 2, client_api: str = "sync") -> dict:
    """``streams`` paced streams spread over ``processes`` client processes; with the CPU
    (in cores: CPU seconds / wall seconds) the server and the clients took meanwhile."""
    address = server.address
    began, server_began, clients_began = time.perf_counter(), server.cpu_seconds(), _children_cpu_seconds()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "server"), os.environ.get("PYTHONPATH", "")]))
    shares = [streams // processes + (1 if k < streams % processes else 0) for k in range(processes)]
    clients = [subprocess.Popen([sys.executable, __file__, "--client", address, "--streams", str(n),
                                 "--seconds", str(seconds), "--client-api", client_api],
                                stdout=subprocess.PIPE, text=True, env=env)
               for n in shares if n > 0]
    results = []
    for client in clients:
        out, _ = client.communicate(timeout=seconds + 120)
        results.extend(json.loads(out))
    wall = time.perf_counter() - began
    server_cores = (server.cpu_seconds() - server_began) / wall
    client_cores = (_children_cpu_seconds() - clients_began) / wall  # reaped clients only: the server runs on
    ages = np.concatenate([np.asarray(r["ages"], dtype=float) for r in results]) * 1000.0
    broken = sum(1 for r in results if r["error"] or r["answered"] + r["skipped"] != r["sent"]
                 or r["last_answered"] != r["last_sent"])
    errors = sorted({r["error"] for r in results if r["error"]})
    return {
        "p50": float(np.percentile(ages, 50)) if ages.size else float("nan"),
        "p99": float(np.percentile(ages, 99)) if ages.size else float("nan"),
        "sent": sum(r["sent"] for r in results),
        "answered": sum(r["answered"] for r in results),
        "skipped": sum(r["skipped"] for r in results),
        "broken": broken,
        "errors": errors,
        "server_cores": server_cores,
        "client_cores": client_cores,
    }


def bench_flood(server: Server, streams: int, seconds: float) -> dict:
    """``streams`` streams sending flat out, never reading; the server's RSS (MB)."""
    import grpc

    from protores.v1 import protores_pb2_grpc as pb_grpc

    request = _base_request()
    stop = threading.Event()

    def flat_out():
        k = 0
        while not stop.is_set():
            k += 1
            request.sequence = k
            yield request

    time.sleep(1.0)
    start_rss = server.rss_mb()
    channels = [grpc.insecure_channel(server.address) for _ in range(streams)]
    calls = [pb_grpc.PoseServiceStub(c).SolveStream(flat_out(), timeout=seconds + 60) for c in channels]
    peak, samples = start_rss, []
    began = time.perf_counter()
    while time.perf_counter() - began < seconds:
        time.sleep(0.5)
        rss = server.rss_mb()
        samples.append(rss)
        peak = max(peak, rss)
    end_rss = server.rss_mb()
    stop.set()
    for call in calls:
        call.cancel()
    for channel in channels:
        channel.close()
    time.sleep(3.0)
    after = server.rss_mb()
    half = samples[len(samples) // 2] if samples else start_rss
    return {"start": start_rss, "peak": peak, "end": end_rss, "after": after,
            "late_growth_mb_s": (end_rss - half) / max(seconds / 2, 1e-9)}


# ---------------------------------------------------------------- driver
def measure(source: Path, stream_counts, seconds: float, flood_streams: int, flood_seconds: float,
            server_args, client_apis=("sync",)) -> dict:
    out = {"ages": {}, "flood": None}
    for streams in stream_counts:
        for api in client_apis:
            server = Server(source, server_args)
            try:
                out["ages"][(streams, api)] = bench_ages(server, streams, seconds, client_api=api)
            finally:
                server.stop()
    if flood_seconds > 0:
        server = Server(source, server_args)
        try:
            out["flood"] = bench_flood(server, flood_streams, flood_seconds)
        finally:
            server.stop()
    return out


def print_table(results: dict, flood_streams: int, flood_seconds: float, seconds: float) -> None:
    names = list(results)
    header = ["measurement"] + names
    if len(names) == 2:
        header.append(f"{names[1]} / {names[0]}")
    rows = []

    def add(label, values, fmt):
        row = [label] + [fmt(v) for v in values]
        if len(values) == 2:
            row.append(f"{values[1] / values[0]:.2f}x" if values[0] else "n/a")
        rows.append(row)

    counts = list(results[names[0]]["ages"])
    for streams, api in counts:
        cells = [results[n]["ages"][(streams, api)] for n in names]
        row = f"{streams} x 60 Hz ({api} clients)"
        for key in ("p50", "p99"):
            add(f"{row}, answer age {key} (ms)", [c[key] for c in cells], lambda v: f"{v:.1f}")
        rows.append([f"{row}, CPU cores: server / clients"]
                    + [f"{c['server_cores']:.2f} / {c['client_cores']:.2f}" for c in cells]
                    + ([""] if len(names) == 2 else []))
        label = f"{row}, sent / answered / skipped / broken streams ({seconds:.0f} s)"
        rows.append([label] + [f"{c['sent']} / {c['answered']} / {c['skipped']} / {c['broken']}"
                               + (f" {c['errors'][0][:60]}" if c["errors"] else "") for c in cells]
                    + ([""] if len(names) == 2 else []))
    if results[names[0]]["flood"] is not None:
        floods = [results[n]["flood"] for n in names]
        prefix = f"{flood_streams} non-reading streams, {flood_seconds:.0f} s: RSS MB"
        for key in ("start", "peak", "end", "after"):
            add(f"{prefix} {key}", [f[key] for f in floods], lambda v: f"{v:.1f}")
        add(f"{prefix} peak - start", [f["peak"] - f["start"] for f in floods], lambda v: f"{v:.1f}")
        add(f"{prefix} growth in 2nd half, MB/s", [f["late_growth_mb_s"] for f in floods], lambda v: f"{v:.2f}")
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in rows:
        print("| " + " | ".join(str(c).ljust(w) for c, w in zip(row, widths)) + " |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=4.0, help="seconds per paced-stream row (default 4)")
    parser.add_argument("--streams", default="16,32,64", help="stream counts, comma-separated (default 16,32,64)")
    parser.add_argument("--flood-streams", type=int, default=16, help="non-reading streams (default 16)")
    parser.add_argument("--flood-seconds", type=float, default=20.0,
                        help="seconds of the non-reading flood (default 20; 0 = skip)")
    parser.add_argument("--compare", default=None, metavar="REV",
                        help="also run the server code of git revision REV, side by side")
    parser.add_argument("--server-arg", action="append", default=[],
                        help="extra 'protores serve' argument (repeatable), e.g. --server-arg=--max-streams=96")
    parser.add_argument("--client-api", default="sync,aio",
                        help="the paced clients' gRPC API, comma-separated: sync (a thread per stream, "
                             "as protores.client does) and/or aio (coroutines on one event loop, cheaper "
                             "per message, so less of the shared CPU goes to the clients; default both)")
    parser.add_argument("--client", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "server"))
    if args.client:
        run_client = client_main_aio if args.client_api == "aio" else client_main
        return run_client(args.client, args.streams and int(args.streams), args.seconds, RATE_HZ)
    stream_counts = [int(s) for s in args.streams.split(",") if s]
    client_apis = [a for a in args.client_api.split(",") if a]
    if not client_apis or set(client_apis) - {"sync", "aio"}:
        parser.error(f"--client-api: sync and/or aio, got {args.client_api!r}")
    print(f"CPU: {cpu_model()}; {os.cpu_count()} CPUs; load average {load_average()} at the start")
    results = {}
    with tempfile.TemporaryDirectory(prefix="protores-bench-") as tmp:
        sources = []
        if args.compare:
            sources.append((args.compare, checkout(args.compare, Path(tmp) / "baseline"), []))
        sources.append(("this tree", REPO, args.server_arg))
        for name, source, extra in sources:
            results[name] = measure(source, stream_counts, args.seconds, args.flood_streams,
                                    args.flood_seconds, extra, client_apis)
    print(f"load average {load_average()} at the end")
    print_table(results, args.flood_streams, args.flood_seconds, args.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
