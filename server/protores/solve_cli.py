"""``protores solve``: effectors from a JSON file → a server → pose.json or pose.bvh.

The effector file (see the README's "Effector JSON" and ``examples/effectors.json``)::

    {"effectors": [
        {"joint": "lHand", "type": "position", "position": [0.3, 1.3, 0.3]},
        {"joint": "head", "type": "look_at", "target": [0, 1.6, 2], "direction": [0, 0, 1]},
        {"joint": "hip", "type": "rotation", "rotation": [0, 0.2588, 0, 0.9659], "weight": 0.5}
    ]}

Output ``.json``: the pose (``protores.pose/1``: skeleton, root position, local and
global rotations as ``(x, y, z, w)``, global positions, all in metres) plus the
effectors, which ``protores render`` draws. Output ``.bvh``: one frame, the skeleton's
hierarchy, offsets and root position in centimetres (the unit of the source motion
capture), rotations as ``Zrotation Xrotation Yrotation`` Euler angles in degrees.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np
import torch

from .bvh import format_bvh, motion_from_pose
from .errors import ProtoresError
from .jsonfile import read_json
from .rotations import quaternion_to_matrix
from .skeleton import Skeleton

__all__ = ["configure_parser", "run", "read_effector_file", "pose_document", "pose_to_bvh",
           "POSE_FORMAT", "BVH_SCALE", "BVH_ORDER"]

POSE_FORMAT = "protores.pose/1"
BVH_SCALE = 100.0  # metres -> centimetres
BVH_ORDER = "ZXY"  # channels Zrotation Xrotation Yrotation: R = Rz @ Rx @ Ry


DEFAULT_SERVER = "127.0.0.1:50051"
# Short, so an unreachable server is reported quickly; a solve on a running server takes
# milliseconds (the first refined one well under a second).
DEFAULT_TIMEOUT_SECONDS = 5.0


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--server", default=DEFAULT_SERVER,
                        help=f"HOST:PORT of a protores server (default {DEFAULT_SERVER})")
    parser.add_argument("--effectors", required=True, help="effector JSON file (see README)")
    parser.add_argument("--out", required=True, help="pose.json or pose.bvh")
    parser.add_argument("--refine-iterations", type=int, default=0, metavar="N",
                        help="refinement iterations: 0 = the server's default, -1 = off, N > 0 = up to N "
                             "(5 lands strict effectors; default 0)")
    parser.add_argument("--free-feet", action="store_true",
                        help="no grounding: leave the feet where the network puts them when no effector is on a leg "
                             "(default: kept on the floor)")
    parser.add_argument("--token", default=os.environ.get("PROTORES_TOKEN") or None,
                        help="token of a server started with --token (default: $PROTORES_TOKEN)")
    parser.add_argument("--tls-cert", default=None, help="CA/server certificate (PEM) of a TLS server")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_SECONDS,
                        help=f"seconds to connect, and to solve (default {DEFAULT_TIMEOUT_SECONDS:g})")


def read_effector_file(path: Path) -> Dict:
    """Parse ``path`` as JSON; errors name the file, line and column."""
    return read_json(path)


def pose_document(skeleton: Skeleton, pose, effectors: List, model_id: str) -> Dict:
    """The ``protores.pose/1`` JSON document of a solved pose."""
    return {
        "format": POSE_FORMAT,
        "units": "metres",
        "convention": "right-handed, Y up; quaternions (x, y, z, w); local rotations in the parent frame",
        "model_id": model_id,
        "skeleton": skeleton.to_dict(),
        "root_position": [float(v) for v in pose.root_position],
        "local_rotations": np.asarray(pose.local_rotations, dtype=float).round(7).tolist(),
        "global_positions": np.asarray(pose.global_positions, dtype=float).round(7).tolist(),
        "global_rotations": np.asarray(pose.global_rotations, dtype=float).round(7).tolist(),
        "effectors": effectors,
    }


def pose_to_bvh(skeleton: Skeleton, root_position: Sequence[float], local_rotations: np.ndarray,
                frame_time: float = 1.0 / 30.0) -> str:
    """One-frame BVH text of a pose (centimetres, ``ZXY`` Euler degrees), written by
    :func:`protores.bvh.format_bvh` like every BVH the project writes.

    ``local_rotations`` ``(J, 4)`` quaternions ``(x, y, z, w)``; leaves get a zero-length
    End Site.
    """
    rotations = quaternion_to_matrix(torch.as_tensor(np.asarray(local_rotations, dtype=np.float64)))
    root = torch.as_tensor(np.asarray(root_position, dtype=np.float64)).reshape(1, 3)
    motion = motion_from_pose(skeleton.names, skeleton.parents, skeleton.offsets, rotations[None], root,
                              frame_time, scale=BVH_SCALE, order=BVH_ORDER)
    return format_bvh(motion)


def run(args: argparse.Namespace) -> int:
    from .client import PoseClient, ServiceError, effectors_from_json  # grpc only when used

    effector_path, out = Path(args.effectors), Path(args.out)
    if out.suffix.lower() not in (".json", ".bvh"):
        raise ProtoresError(f"--out {out}: the file name must end in .json or .bvh")
    if args.refine_iterations < -1:
        raise ProtoresError(f"--refine-iterations {args.refine_iterations}: use -1 (off), 0 (server default) "
                            "or N > 0")
    if not args.timeout > 0:
        raise ProtoresError(f"--timeout {args.timeout:g}: must be > 0 seconds")
    document = read_effector_file(effector_path)
    effectors = effectors_from_json(document, str(effector_path))
    try:
        with PoseClient(args.server, token=args.token, tls_root_cert=args.tls_cert, timeout=args.timeout) as client:
            skeleton = client.skeleton
            pose = client.solve(effectors, return_global=True, refine_iterations=args.refine_iterations,
                                free_feet=args.free_feet)
    except ServiceError as exc:
        raise ProtoresError(f"{effector_path}: {exc}") from None
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".bvh":
        out.write_text(pose_to_bvh(skeleton, pose.root_position, pose.local_rotations))
    else:
        out.write_text(json.dumps(pose_document(skeleton, pose, document["effectors"], pose.model_id), indent=1) + "\n")
    print(f"protores solve: {len(effectors)} effectors -> {out} (model {pose.model_id}, "
          f"{pose.solve_seconds * 1000:.1f} ms solve, {pose.refine_iterations} refinement iterations)")
    for index in pose.unmet_effectors:
        print(f"protores solve: effector {index} ({document['effectors'][index].get('joint', '?')}) is out of reach "
              "with the others; reached for as far as possible")
    return 0
