"""BVH motion: its data model and the one BVH writer (the reader belongs to the training
package, which re-exports these).

Semantics (the BVH convention, used throughout ProtoRes):

* A node's local transform is a translation followed by a rotation:
  ``p_parent = t + R @ p_local``.
* ``t`` is the node's ``OFFSET``, except that a component with a position channel
  takes the channel's value instead.
* ``R`` is the product of the rotation channels in the order listed:
  ``Zrotation Xrotation Yrotation`` means ``R = Rz @ Rx @ Ry`` (degrees in the file).
* End Sites carry an ``OFFSET`` only (identity rotation).

Values are in file units (:func:`motion_from_pose` writes centimetres, like the shared
datasets). Right-handed, Y up, matrices act on column vectors.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Sequence, Union

import numpy as np
import torch

from .errors import ProtoresError
from .rotations import matrix_to_euler

__all__ = ["BvhError", "BvhNode", "BvhMotion", "format_bvh", "write_bvh", "motion_from_pose"]


class BvhError(ProtoresError):
    """A BVH file is malformed; the message names the file and, where known, the line."""


@dataclass
class BvhNode:
    """One node of the hierarchy: a joint, or an End Site (no channels).

    Attributes:
        name: joint name; ``"End Site"`` for End Sites.
        parent: parent node index, ``-1`` for the root.
        offset: ``(3,)`` the ``OFFSET`` in file units.
        channels: channel names as in the file, normalised to ``"Xposition"`` style.
        is_end_site: True for End Sites.
        line: 1-based line of the declaration, for error messages.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: List[str] = field(default_factory=list)
    is_end_site: bool = False
    line: int = 0


@dataclass
class BvhMotion:
    """A parsed BVH file.

    Attributes:
        nodes: the hierarchy in file order (parents before children), End Sites included.
        frame_time: seconds per frame.
        values: ``(F, C)`` float64 channel values in file order (file units, degrees).
        source: the file name used in error messages.
    """

    nodes: List[BvhNode]
    frame_time: float
    values: np.ndarray
    source: str = "<bvh>"

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def parents(self) -> List[int]:
        return [n.parent for n in self.nodes]

    def channel_columns(self) -> List[slice]:
        """Per node, the slice of ``values`` columns holding its channels."""
        columns, start = [], 0
        for node in self.nodes:
            columns.append(slice(start, start + len(node.channels)))
            start += len(node.channels)
        return columns

    def joint_index(self, name: str) -> int:
        """Index of the (non-End-Site) node called ``name``."""
        for i, node in enumerate(self.nodes):
            if not node.is_end_site and node.name == name:
                return i
        raise KeyError(name)

    def end_sites_of(self, joint: int) -> List[int]:
        """Indices of the End Sites whose parent is node ``joint``."""
        return [i for i, n in enumerate(self.nodes) if n.is_end_site and n.parent == joint]

    def with_frames(self, frames: Union[np.ndarray, slice]) -> "BvhMotion":
        """A copy keeping only the given frames (rows of ``values``)."""
        return BvhMotion(self.nodes, self.frame_time, self.values[frames], self.source)


def _fmt(value: float) -> str:
    text = f"{value:.9g}"
    return "0" if text in ("-0", "0") else text


def format_bvh(motion: BvhMotion) -> str:
    """BVH text for ``motion`` (LF line endings, tab indentation)."""
    children = [[] for _ in motion.nodes]
    for i, node in enumerate(motion.nodes):
        if node.parent >= 0:
            children[node.parent].append(i)
    lines = ["HIERARCHY"]
    emitted: List[int] = []

    def emit(index: int, depth: int) -> None:
        node, pad = motion.nodes[index], "\t" * depth
        emitted.append(index)
        if node.is_end_site:
            lines.append(f"{pad}End Site")
        else:
            lines.append(f"{pad}{'ROOT' if node.parent < 0 else 'JOINT'} {node.name}")
        lines.append(pad + "{")
        lines.append(f"{pad}\tOFFSET {' '.join(_fmt(v) for v in node.offset)}")
        if not node.is_end_site:
            lines.append(f"{pad}\tCHANNELS {len(node.channels)} {' '.join(node.channels)}")
        for child in children[index]:
            emit(child, depth + 1)
        lines.append(pad + "}")

    emit(0, 0)
    # The file lists channels in depth-first order, which may differ from node order.
    columns = motion.channel_columns()
    permutation = [c for index in emitted for c in range(columns[index].start, columns[index].stop)]
    values = motion.values[:, permutation]
    lines += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {_fmt(motion.frame_time)}"]
    lines += [" ".join(_fmt(v) for v in row) for row in values.tolist()]
    return "\n".join(lines) + "\n"


def write_bvh(path: Union[str, Path], motion: BvhMotion) -> None:
    """Write ``motion`` as a BVH file (see :func:`format_bvh`)."""
    Path(path).write_text(format_bvh(motion))


def motion_from_pose(
    names: Sequence[str],
    parents: Sequence[int],
    offsets: np.ndarray,
    local_rotations: torch.Tensor,
    root_positions: torch.Tensor,
    frame_time: float,
    scale: float = 100.0,
    order: str = "ZXY",
) -> BvhMotion:
    """A :class:`BvhMotion` for a pose sequence, ready for :func:`write_bvh`.

    Args:
        names, parents, offsets: the skeleton (offsets ``(J, 3)`` in metres).
        local_rotations: ``(F, J, 3, 3)`` matrices.
        root_positions: ``(F, 3)`` metres.
        frame_time: seconds per frame.
        scale: file units per metre (100 writes centimetres, like the shared datasets).
        order: Euler order of the rotation channels, e.g. ``"ZXY"``.

    The root gets ``X/Y/Zposition`` and three rotation channels, the other joints three
    rotation channels; every leaf joint gets a zero-length End Site so importers keep it.
    """
    order = order.upper()
    rotation_channels = [f"{axis}rotation" for axis in order]
    nodes: List[BvhNode] = []
    new_index = {}
    for j, (name, parent) in enumerate(zip(names, parents)):
        channels = (["Xposition", "Yposition", "Zposition"] if parent < 0 else []) + rotation_channels
        offset = np.zeros(3) if parent < 0 else np.asarray(offsets[j], dtype=np.float64) * scale
        new_index[j] = len(nodes)
        nodes.append(BvhNode(name, new_index.get(parent, -1), offset, channels))
    has_child = {p for p in parents if p >= 0}
    for j in range(len(names)):
        if j not in has_child:
            nodes.append(BvhNode("End Site", new_index[j], np.zeros(3), [], is_end_site=True))
    # End Sites come last in node order; format_bvh writes them under their joints.
    angles = matrix_to_euler(local_rotations.to(torch.float64), order, degrees=True)  # (F, J, 3)
    root = root_positions.to(torch.float64) * scale
    values = torch.cat((root, angles.reshape(angles.shape[0], -1)), dim=-1).numpy()
    return BvhMotion(nodes=nodes, frame_time=float(frame_time), values=values, source="<pose>")
