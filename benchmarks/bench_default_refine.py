"""Should ``protores serve`` refine by default? Unary round trips, plain and refined, side by side.

The rule: refinement is on by default if it keeps the unary ``Solve`` round trip's
p50 within 1.5× of the plain solve's. One real ``protores serve`` on loopback answers
requests of four kinds, each sent plain (``refine_iterations = -1``) and refined (the
recommended budget, :data:`protores.refine.RECOMMENDED_REFINE_ITERATIONS`) alternately,
request by request, so the machine's other load hits both alike:

* ``example``: ``examples/effectors.json`` (feet, hands, a look-at, a hip rotation), its
  right-hand target moved a little each time (a drag);
* ``one hand``: only a hand target, from CMU test poses (grounding adds the feet);
* ``five-point`` and ``random-06``: the paper-protocol eval-set requests.

Prints a table (p50 / p99 per kind and mode, the p50 ratio) and the decision.

    python benchmarks/bench_default_refine.py [--count 300] [--threads 1]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from bench_support import REPO, ServerProcess, cpu_model, load_average, serve_command

LIMIT = 1.5


def _eval_dir() -> Path:
    return REPO / "eval_sets" / "cmu-test"


def _requests(count: int):
    """``{kind: [list of protores.v1.Effector lists]}``, ``count`` requests per kind."""
    sys.path.insert(0, str(REPO / "server"))
    from protores.effector_json import effectors_from_json
    from protores.effectors import EffectorBatch
    from protores.v1 import protores_pb2 as pb

    example = effectors_from_json(json.loads((REPO / "examples" / "effectors.json").read_text()))

    def moved(k):
        out = [pb.Effector() for _ in example]
        for o, e in zip(out, example):
            o.CopyFrom(e)
        out[2].target_position.x += 0.002 * (k % 100)
        return out

    def from_batch(batch: EffectorBatch, i: int):
        effectors = []
        for j, t, row, tol, w in zip(batch.joint_ids[i].tolist(), batch.types[i].tolist(), batch.data[i].tolist(),
                                     batch.tolerances[i].tolist(), batch.weights[i].tolist()):
            if w <= 0:
                continue
            e = pb.Effector(joint_index=j, type=t + 1, tolerance=tol, weight=w)
            if t == 1:  # rotation: 6D rows back to a quaternion
                import torch

                from protores.rotations import matrix_to_quaternion, rotation_6d_to_matrix
                q = matrix_to_quaternion(rotation_6d_to_matrix(torch.tensor(row, dtype=torch.float64))).tolist()
                e.rotation.CopyFrom(pb.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
            else:
                e.target_position.CopyFrom(pb.Vec3(x=row[0], y=row[1], z=row[2]))
                if t == 2:
                    e.look_at_direction.CopyFrom(pb.Vec3(x=row[3], y=row[4], z=row[5]))
            effectors.append(e)
        return effectors

    import numpy.lib.npyio  # noqa: F401  (np.load below)
    import torch

    eval_dir = _eval_dir()
    kinds = {"example": [moved(k) for k in range(count)]}
    with np.load(eval_dir / "five-point.npz", allow_pickle=False) as data:
        hand = json.loads((eval_dir / "five-point.json").read_text())
        names = hand.get("joint_names")
        positions = data["global_positions"]
    sys.path.insert(0, str(REPO / "training"))
    skeleton_names = json.loads((eval_dir / "eval_set.json").read_text())["skeleton"]["names"]
    r_hand = skeleton_names.index("rHand")
    kinds["one hand"] = [[pb.Effector(joint_index=r_hand, type=pb.EFFECTOR_TYPE_POSITION,
                                      target_position=pb.Vec3(x=float(p[0]), y=float(p[1]), z=float(p[2])))]
                         for p in positions[np.arange(count) % len(positions), r_hand]]
    del names
    for name in ("five-point", "random-06"):
        with np.load(eval_dir / f"{name}.npz", allow_pickle=False) as data:
            batch = EffectorBatch(*(torch.from_numpy(data[k]) for k in ("joint_ids", "types", "data", "tolerances",
                                                                         "weights")))
        kinds[name] = [from_batch(batch, i % batch.batch_size) for i in range(count)]
    return kinds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=300, help="requests per kind and mode (default 300)")
    parser.add_argument("--threads", type=int, default=1, help="the server's torch threads (default 1)")
    args = parser.parse_args()
    sys.path.insert(0, str(REPO / "server"))
    from protores.client import PoseClient
    from protores.refine import RECOMMENDED_REFINE_ITERATIONS

    refine = RECOMMENDED_REFINE_ITERATIONS
    kinds = _requests(args.count)
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} · {cpu_model()} · load {load_average()}")
    server = ServerProcess(serve_command("--threads", str(args.threads), "--default-refine-iterations", "0"))
    rows, plain_all, refined_all = [], [], []
    try:
        with PoseClient(server.address) as client:
            for effectors in list(kinds.values())[0][:20]:  # warm up (tracing, caches)
                client.solve(effectors, refine_iterations=-1)
                client.solve(effectors, refine_iterations=refine)
            for kind, requests in kinds.items():
                times = {-1: [], refine: []}
                iterations = []
                for effectors in requests:
                    for mode in (-1, refine):
                        start = time.perf_counter()
                        pose = client.solve(effectors, refine_iterations=mode, return_global=False)
                        times[mode].append((time.perf_counter() - start) * 1e3)
                        if mode == refine:
                            iterations.append(pose.refine_iterations)
                plain, refined = np.array(times[-1]), np.array(times[refine])
                plain_all.append(plain)
                refined_all.append(refined)
                rows.append((kind, plain, refined, np.array(iterations)))
    finally:
        server.stop()
    print(f"\nUnary Solve round trip, one client, plain vs refine budget {refine}, {args.count} each, interleaved:\n")
    print("| requests | plain p50 / p99 ms | refined p50 / p99 ms | p50 ratio | iterations p50 / max |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for kind, plain, refined, iterations in rows + [("all", np.concatenate(plain_all), np.concatenate(refined_all),
                                                     None)]:
        its = "" if iterations is None else f"{np.median(iterations):.0f} / {iterations.max()}"
        print(f"| {kind} | {np.median(plain):.2f} / {np.percentile(plain, 99):.2f} | "
              f"{np.median(refined):.2f} / {np.percentile(refined, 99):.2f} | "
              f"{np.median(refined) / np.median(plain):.2f} | {its} |")
    ratio = float(np.median(np.concatenate(refined_all)) / np.median(np.concatenate(plain_all)))
    verdict = "within" if ratio <= LIMIT else "beyond"
    print(f"\nall requests: refined p50 / plain p50 = {ratio:.2f}, {verdict} the {LIMIT}× rule "
          f"({'refine by default' if ratio <= LIMIT else 'leave refinement off by default'}); load {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
