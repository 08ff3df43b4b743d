"""C# client vs Python client: the 120 Hz drag round trip against the same server.

    python benchmarks/bench_csharp_client.py [--seconds 5] [--hz 120] [--rounds 2] [--refine 0]
        [--dll PATH] [--artifacts-path DIR]

Starts one ``protores serve --port 0 --threads 1`` subprocess (loopback), builds the
headless C# sample (``unity_client/dotnet/ProtoRes.Posing.Headless``, Release) unless
``--dll`` names a built ``protores-headless.dll``, then alternates, ``--rounds`` times:
the C# ``drag`` command (``DragSession``), then the same drag through the Python client
(``protores.client`` ``DragSession``, in this process). Prints one table: per run the
counters and round-trip p50/p95/p99; per client the percentiles over all its runs; the
ratio C#/Python; and the targets of the Unity client: C# p99 <= 20 ms and within 1.5x of Python's.

Both drags are the same: the effectors of ``examples/effectors.json`` with the rHand
position target moving along a 5 cm circle in the XY plane, one turn per second
(``DragPath.cs`` on the C# side, ``_drag_effectors`` here); request k is sent at
start + k/hz; a 30-request warm-up (each answer awaited) precedes each measured drag.
The round trip is measured as ``benchmarks/bench_serving.py`` measures the Python
stream: the clock is read just before sending sequence s and when the answer to s is
received (C#: in the ``Answered`` event; Python: in the thread reading the stream);
only answered sequences count (a skipped request has no answer). Percentiles are
numpy's linear interpolation on both sides. Other work on the machine changes every
figure: the header shows the load average; note it with any number you quote.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench_support import ServerProcess, cpu_model, serve_command

REPO = Path(__file__).resolve().parents[1]
HEADLESS = REPO / "unity_client" / "dotnet" / "ProtoRes.Posing.Headless"
EFFECTORS = REPO / "examples" / "effectors.json"
JOINT, RADIUS = "rHand", 0.05
TARGET_P99_MS, TARGET_RATIO = 20.0, 1.5


def _percentiles(milliseconds):
    values = np.asarray(milliseconds, dtype=float)
    return tuple(float(np.percentile(values, p)) for p in (50, 95, 99))


def build_headless(artifacts: Path) -> Path:
    dotnet = shutil.which("dotnet")
    if dotnet is None:
        raise SystemExit("no dotnet on PATH: install the .NET SDK or pass --dll")
    subprocess.run([dotnet, "build", str(HEADLESS), "-c", "Release", "--artifacts-path", str(artifacts), "-v", "q",
                    "-nologo"], check=True, stdout=subprocess.DEVNULL)
    found = sorted(artifacts.rglob("protores-headless.dll"))
    found = [p for p in found if "/release" in p.as_posix().lower() and "/obj/" not in p.as_posix()]
    if not found:
        raise SystemExit(f"built, but no protores-headless.dll under {artifacts}")
    return found[0]


def run_csharp(dll: Path, address: str, hz: float, seconds: float, refine: int):
    with tempfile.TemporaryDirectory() as tmp:
        latencies_file = Path(tmp) / "latencies.txt"
        out = subprocess.run(["dotnet", str(dll), "drag", "--server", f"http://{address}", "--hz", str(hz),
                              "--seconds", str(seconds), "--effectors", str(EFFECTORS), "--joint", JOINT,
                              "--radius", str(RADIUS), "--refine", str(refine), "--json",
                              "--latencies", str(latencies_file)],
                             capture_output=True, text=True, cwd=str(REPO), timeout=seconds + 120)
        if out.returncode != 0 and not out.stdout.strip():
            raise SystemExit(f"C# drag failed ({out.returncode}): {out.stderr.strip()}")
        result = json.loads(out.stdout.strip().splitlines()[-1])
        latencies = [float(v) for v in latencies_file.read_text().split()]
    return {"sent": result["sent"], "answered": result["answered"], "skipped": result["skipped"],
            "dropped": result["dropped"], "last_ok": result["last_answered"] == result["last_sent"],
            "latencies": latencies}


def _drag_effectors(base, k: int, hz: float):
    """Request k's effectors: the rHand target on its circle (as DragPath.cs computes it)."""
    from protores.v1 import protores_pb2 as pb

    angle = 2.0 * math.pi * k / hz
    out = []
    for effector in base:
        if effector.joint_name == JOINT and effector.type == pb.EFFECTOR_TYPE_POSITION:
            moved = pb.Effector()
            moved.CopyFrom(effector)
            moved.target_position.x = effector.target_position.x + RADIUS * (math.cos(angle) - 1.0)
            moved.target_position.y = effector.target_position.y + RADIUS * math.sin(angle)
            out.append(moved)
        else:
            out.append(effector)
    return out


def run_python(address: str, hz: float, seconds: float, refine: int, warmup: int = 30):
    from protores.client import PoseClient, effectors_from_json

    base = effectors_from_json(json.loads(EFFECTORS.read_text()))
    with PoseClient(address) as client:
        with client.stream(return_global=True, refine_iterations=refine) as warm:
            for k in range(1, warmup + 1):
                warm.wait(warm.send(_drag_effectors(base, k, hz)), timeout=30)
        drag = client.stream(return_global=True, refine_iterations=refine)
        sent_at = {}
        received = []
        done = threading.Event()

        def read():
            for pose in drag:
                received.append((pose.sequence, time.perf_counter()))
            done.set()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        period = 1.0 / hz
        start = time.perf_counter()
        k = 0
        last = 0
        while time.perf_counter() - start < seconds:
            k += 1
            effectors = _drag_effectors(base, k, hz)
            before = time.perf_counter()
            last = drag.send(effectors)
            sent_at[last] = before
            time.sleep(max(0.0, start + k * period - time.perf_counter()))
        drag.close()
        done.wait(30)
    latencies = [(at - sent_at[s]) * 1000.0 for s, at in received if s in sent_at]
    return {"sent": drag.sent, "answered": drag.answered, "skipped": drag.skipped, "dropped": drag.dropped,
            "last_ok": drag.latest is not None and drag.latest.sequence == last, "latencies": latencies}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--hz", type=float, default=120.0)
    parser.add_argument("--rounds", type=int, default=2, help="C#-then-Python rounds (default 2)")
    parser.add_argument("--refine", type=int, default=0, help="refine_iterations per request (0 = server default)")
    parser.add_argument("--threads", type=int, default=1, help="server torch threads (default 1)")
    parser.add_argument("--dll", type=Path, help="a built protores-headless.dll (default: build it)")
    parser.add_argument("--artifacts-path", type=Path, default=Path(tempfile.gettempdir()) / "protores-bench-csharp",
                        help="dotnet build output folder")
    args = parser.parse_args(argv)

    dll = args.dll or build_headless(args.artifacts_path)
    dotnet_version = subprocess.run(["dotnet", "--version"], capture_output=True, text=True).stdout.strip()
    import grpc

    server = ServerProcess(serve_command("--threads", str(args.threads)))
    runs = []
    try:
        load_before = os.getloadavg()
        for round_ in range(1, args.rounds + 1):
            runs.append(("C#", round_, run_csharp(dll, server.address, args.hz, args.seconds, args.refine)))
            runs.append(("Python", round_, run_python(server.address, args.hz, args.seconds, args.refine)))
        load_after = os.getloadavg()
    finally:
        server.stop()

    print(f"# C# vs Python client, {args.hz:g} Hz drag for {args.seconds:g} s x {args.rounds} rounds, "
          f"one server (--threads {args.threads}, refine {args.refine})")
    print(f"# CPU: {cpu_model()} ({os.cpu_count()} logical); load average before "
          f"{' '.join(f'{v:.2f}' for v in load_before)}, after {' '.join(f'{v:.2f}' for v in load_after)}")
    print(f"# .NET SDK {dotnet_version}; Python {platform.python_version()}, grpcio {grpc.__version__}; "
          f"{time.strftime('%Y-%m-%d %H:%M:%S %Z')}")
    print()
    print("| run | sent | answered | skipped | dropped | last answered | p50 ms | p95 ms | p99 ms |")
    print("| --- | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: |")
    pooled = {"C#": [], "Python": []}
    for client, round_, r in runs:
        pooled[client] += r["latencies"]
        p50, p95, p99 = _percentiles(r["latencies"])
        print(f"| {client} #{round_} | {r['sent']} | {r['answered']} | {r['skipped']} | {r['dropped']} | "
              f"{'yes' if r['last_ok'] else 'NO'} | {p50:.2f} | {p95:.2f} | {p99:.2f} |")
    summary = {client: _percentiles(values) for client, values in pooled.items()}
    for client, (p50, p95, p99) in summary.items():
        print(f"| **{client}, all runs** ({len(pooled[client])} answers) | | | | | | {p50:.2f} | {p95:.2f} | {p99:.2f} |")
    ratios = [c / p if p > 0 else float("inf") for c, p in zip(summary["C#"], summary["Python"])]
    print(f"| ratio C#/Python | | | | | | {ratios[0]:.2f} | {ratios[1]:.2f} | {ratios[2]:.2f} |")
    print()
    cs_p99 = summary["C#"][2]
    print(f"target C# p99 <= {TARGET_P99_MS:g} ms: {cs_p99:.2f} ms, " + ("met" if cs_p99 <= TARGET_P99_MS else "NOT met"))
    print(f"target C# p99 within {TARGET_RATIO:g}x of Python's: {ratios[2]:.2f}x, "
          + ("met" if ratios[2] <= TARGET_RATIO else "NOT met"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
