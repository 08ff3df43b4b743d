"""``protores render pose.json -o pose.png``: a headless picture of a pose and its effectors.

Two orthographic views of the world (right-handed, Y up, metres): front (X right, Y up)
and side (Z right, Y up). Bones are grey lines; position effectors are red crosses at
their targets with a dashed line to their joint; rotation effectors are orange rings
on their joints; look-at effectors are green arrows from the joint towards the target.
matplotlib (Agg) is imported inside :func:`run`, so the service never needs it.
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Dict, List

import numpy as np

from .errors import ProtoresError
from .jsonfile import read_json

__all__ = ["configure_parser", "run", "load_pose_document"]

_VIEWS = (("front", 0, "x (m)"), ("side", 2, "z (m)"))


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("pose", help="pose JSON written by 'protores solve --out pose.json'")
    parser.add_argument("-o", "--out", required=True, help="PNG file to write")
    parser.add_argument("--dpi", type=int, default=100, help="resolution (default 100)")


def load_pose_document(path: Path) -> Dict:
    """Read and check a ``protores.pose/1`` document; errors name the file and field."""
    document = read_json(path)
    if not isinstance(document, dict) or document.get("format") != "protores.pose/1":
        raise ProtoresError(f"{path}: not a protores pose (expected \"format\": \"protores.pose/1\")")
    for key in ("skeleton", "global_positions"):
        if key not in document:
            raise ProtoresError(f"{path}: missing field {key!r}")
    names = document["skeleton"].get("names", [])
    positions = np.asarray(document["global_positions"], dtype=float)
    if positions.shape != (len(names), 3) or len(document["skeleton"].get("parents", [])) != len(names):
        raise ProtoresError(f"{path}: global_positions must be {len(names)} rows of 3 numbers, one per joint")
    return document


def _effector_joint(effector: Dict, names: List[str]):
    joint = effector.get("joint")
    if isinstance(joint, int) and 0 <= joint < len(names):
        return joint
    if isinstance(joint, str) and joint in names:
        return names.index(joint)
    return None


def run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path, out = Path(args.pose), Path(args.out)
    if out.suffix.lower() != ".png":
        raise ProtoresError(f"-o {out}: the file name must end in .png")
    document = load_pose_document(path)
    names = document["skeleton"]["names"]
    parents = document["skeleton"]["parents"]
    positions = np.asarray(document["global_positions"], dtype=float)
    effectors = [e for e in document.get("effectors", []) if isinstance(e, dict)]

    figure, axes = plt.subplots(1, 2, figsize=(9, 6))
    for ax, (title, horizontal, label) in zip(axes, _VIEWS):
        for j, p in enumerate(parents):
            if p >= 0:
                ax.plot(positions[[p, j], horizontal], positions[[p, j], 1], color="0.35", lw=2.5,
                        solid_capstyle="round", zorder=1)
        ax.scatter(positions[:, horizontal], positions[:, 1], s=12, color="0.1", zorder=2)
        for effector in effectors:
            j = _effector_joint(effector, names)
            if j is None:
                continue
            kind = effector.get("type")
            joint_xy = (positions[j, horizontal], positions[j, 1])
            if kind == "position" and len(effector.get("position", [])) == 3:
                target = effector["position"]
                ax.plot([joint_xy[0], target[horizontal]], [joint_xy[1], target[1]], "r--", lw=1, zorder=3)
                ax.scatter([target[horizontal]], [target[1]], marker="x", s=60, color="red", zorder=4)
            elif kind == "rotation":
                ax.scatter([joint_xy[0]], [joint_xy[1]], s=160, facecolors="none", edgecolors="orange",
                           linewidths=2, zorder=4)
            elif kind == "look_at" and len(effector.get("target", [])) == 3:
                target = np.asarray(effector["target"], dtype=float)
                direction = np.array([target[horizontal] - joint_xy[0], target[1] - joint_xy[1]])
                norm = np.linalg.norm(direction)
                if norm > 1e-9:
                    direction = direction / norm * 0.3
                    ax.annotate("", xy=(joint_xy[0] + direction[0], joint_xy[1] + direction[1]), xytext=joint_xy,
                                arrowprops={"arrowstyle": "->", "color": "green", "lw": 1.5}, zorder=4)
        ax.set_title(title)
        ax.set_xlabel(label)
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    figure.suptitle(f"{path.name} — model {document.get('model_id', '?')}", fontsize=10)
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=args.dpi)
    plt.close(figure)
    print(f"protores render: {path} -> {out}")
    return 0
