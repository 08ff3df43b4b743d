"""Joint selection: keep a chosen list of BVH joints and fold the rest away exactly.

A selection config (JSON, see ``configs/cmu.json``) names the joints a dataset keeps, in
output order, and may turn End Sites into joints. Every dropped node between two kept
joints is *folded* into the kept child C: with the dropped chain's local transforms
``[R_D | t_D]`` composed into one ``[R | t]``,

    new offset_C = t + R @ t_C,    new local R_C = R @ R_C.

That is exact — every kept joint's world position and rotation is unchanged — when the
new offset is the same in every frame; this is checked against ``fold_tolerance_m`` and
a clear error names the joints otherwise. A dropped joint with no kept descendant is
simply removed. When the file's root is dropped, the first kept joint becomes the root
with its world position and world rotation as root position and root rotation.

Conventions: right-handed, Y up, metres; matrices act on column vectors;
``p_parent = t + R @ p_local`` (the BVH local transform).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Tuple, Union

import numpy as np
import torch

from protores.errors import ProtoresError
from protores.jsonfile import read_json
from protores.skeleton import Skeleton, detect_mirror_pairs

from .bvh import BvhMotion, local_rotation_matrices, local_translations

__all__ = ["JointSelection", "FoldedPose", "load_selection", "fold_motion", "all_joints_selection"]

DEFAULT_FOLD_TOLERANCE_M = 1e-6


@dataclass
class JointSelection:
    """Which joints a dataset keeps (see the module docstring).

    Attributes:
        joints: kept joint names in output order (parents before children; the first
            is the root). Names of End-Site joints appear here too.
        end_sites: new joint name -> name of the joint whose End Site it is.
        scale: file units to metres (0.01 for centimetre files).
        fold_tolerance_m: how far (metres) a folded offset may vary over frames.
        skip_leading_frames: source frames dropped at the start of every clip (frame 0
            of the cgspeed CMU files has its root rotation zeroed, an artifact).
        name: a label for messages and the manifest.
        source: where the selection came from (a config path), for messages.
    """

    joints: List[str]
    end_sites: Dict[str, str] = field(default_factory=dict)
    scale: float = 1.0
    fold_tolerance_m: float = DEFAULT_FOLD_TOLERANCE_M
    skip_leading_frames: int = 0
    name: str = "selection"
    source: str = "<selection>"

    def to_dict(self) -> Dict:
        return {
            "name": self.name,
            "joints": list(self.joints),
            "end_sites": dict(self.end_sites),
            "scale": self.scale,
            "fold_tolerance_m": self.fold_tolerance_m,
            "skip_leading_frames": self.skip_leading_frames,
        }


def load_selection(path: Union[str, Path]) -> JointSelection:
    """Read a selection config; errors name the file and field."""
    path = Path(path)
    data = read_json(path, "joint config")
    if not isinstance(data, dict):
        raise ProtoresError(f"{path}: joint config must be a JSON object")
    known = {"name", "description", "joints", "end_sites", "scale", "fold_tolerance_m", "skip_leading_frames", "notes"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ProtoresError(f"{path}: unknown field(s) {unknown}; known: {sorted(known)}")
    joints = data.get("joints")
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise ProtoresError(f"{path}: field 'joints' must be a non-empty list of joint names")
    if len(set(joints)) != len(joints):
        raise ProtoresError(f"{path}: field 'joints' repeats a name")
    end_sites = data.get("end_sites", {})
    if not isinstance(end_sites, dict) or not all(isinstance(v, str) for v in end_sites.values()):
        raise ProtoresError(f"{path}: field 'end_sites' must map new joint names to parent joint names")
    for new_name in end_sites:
        if new_name not in joints:
            raise ProtoresError(f"{path}: end site {new_name!r} is not listed in 'joints'")
    scale = data.get("scale", 1.0)
    tolerance = data.get("fold_tolerance_m", DEFAULT_FOLD_TOLERANCE_M)
    skip = data.get("skip_leading_frames", 0)
    for key, value in (("scale", scale), ("fold_tolerance_m", tolerance)):
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not value > 0:
            raise ProtoresError(f"{path}: field {key!r} must be a positive number, got {value!r}")
    if not isinstance(skip, int) or isinstance(skip, bool) or skip < 0:
        raise ProtoresError(f"{path}: field 'skip_leading_frames' must be a non-negative integer")
    return JointSelection(
        joints=list(joints),
        end_sites=dict(end_sites),
        scale=float(scale),
        fold_tolerance_m=float(tolerance),
        skip_leading_frames=skip,
        name=str(data.get("name", path.stem)),
        source=str(path),
    )


def all_joints_selection(motion: BvhMotion, scale: float = 1.0) -> JointSelection:
    """A selection keeping every joint of ``motion`` (End Sites dropped).

    A static root (all its channels constant, like Bandai's ``joint_Root``) with a single
    child joint is dropped too, so that child becomes the root: otherwise the child's
    moving position channels could not be a rest offset.
    """
    joints = [i for i, n in enumerate(motion.nodes) if not n.is_end_site]
    root_columns = motion.channel_columns()[0]
    root_values = motion.values[:, root_columns]
    children = [i for i in joints if motion.nodes[i].parent == 0]
    static_root = root_values.size == 0 or bool(np.all(root_values == root_values[:1]))
    if static_root and len(children) == 1:
        joints = joints[1:]
    names = [motion.nodes[i].name for i in joints]
    return JointSelection(joints=names, scale=scale, name="all", source="<all joints>")


@dataclass
class FoldedPose:
    """A motion reduced to the kept joints.

    Attributes:
        skeleton: the kept joints (offsets in metres; the root's offset is zero).
        local_rotations: ``(F, J, 3, 3)`` float64.
        root_positions: ``(F, 3)`` float64, metres.
        offset_deviation_m: the largest frame-to-frame variation of any folded offset.
    """

    skeleton: Skeleton
    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    offset_deviation_m: float


def _resolve_nodes(motion: BvhMotion, selection: JointSelection) -> List[int]:
    """Node index of every kept joint, with errors naming the config and the joint."""
    by_name = {}
    for i, node in enumerate(motion.nodes):
        if not node.is_end_site:
            by_name.setdefault(node.name, i)
    resolved = []
    for name in selection.joints:
        if name in selection.end_sites:
            parent_name = selection.end_sites[name]
            if parent_name not in by_name:
                raise ProtoresError(
                    f"{selection.source}: end site {name!r} names unknown joint {parent_name!r}"
                    f" (not in {motion.source})"
                )
            sites = motion.end_sites_of(by_name[parent_name])
            if len(sites) != 1:
                raise ProtoresError(
                    f"{selection.source}: joint {parent_name!r} has {len(sites)} End Sites in"
                    f" {motion.source}; an end-site joint needs exactly one"
                )
            resolved.append(sites[0])
        elif name in by_name:
            resolved.append(by_name[name])
        else:
            available = ", ".join(sorted(by_name))
            raise ProtoresError(
                f"{selection.source}: unknown joint {name!r} (not in {motion.source}; its joints: {available})"
            )
    return resolved


def _chain(motion: BvhMotion, kept: List[int], position: int) -> Tuple[int, List[int]]:
    """For kept joint number ``position``: its kept parent's position (-1 for the root)
    and the node chain from just below that parent down to the joint itself."""
    kept_position = {node: k for k, node in enumerate(kept)}
    node = kept[position]
    chain = [node]
    parent = motion.nodes[node].parent
    while parent >= 0 and parent not in kept_position:
        chain.append(parent)
        parent = motion.nodes[parent].parent
    chain.reverse()
    return (kept_position[parent] if parent >= 0 else -1), chain


def fold_motion(motion: BvhMotion, selection: JointSelection) -> FoldedPose:
    """Reduce ``motion`` to the selected joints, folding dropped ones exactly.

    Raises :class:`ProtoresError` naming the config and joint for unknown names, an
    order that does not put parents first, or a fold that would not be exact.
    """
    kept = _resolve_nodes(motion, selection)
    chains = [_chain(motion, kept, k) for k in range(len(kept))]
    parents = [p for p, _ in chains]
    if parents[0] != -1:
        raise ProtoresError(
            f"{selection.source}: the first joint ({selection.joints[0]!r}) must be an ancestor"
            f" of all kept joints (it is the root)"
        )
    for k, (parent, _) in enumerate(chains[1:], start=1):
        if parent == -1:
            raise ProtoresError(
                f"{selection.source}: joint {selection.joints[k]!r} is not below the root"
                f" {selection.joints[0]!r}"
            )
        if parent >= k:
            raise ProtoresError(
                f"{selection.source}: joint {selection.joints[k]!r} is listed before its kept"
                f" ancestor {selection.joints[parent]!r}; list parents first"
            )

    needed = sorted({n for _, chain in chains for n in chain})
    slot = {node: i for i, node in enumerate(needed)}
    rotations = local_rotation_matrices(motion, needed)  # (F, M, 3, 3)
    translations = torch.from_numpy(local_translations(motion, selection.scale)[:, needed])  # (F, M, 3)

    frames = motion.num_frames
    local = torch.empty(frames, len(kept), 3, 3, dtype=torch.float64)
    offsets = np.zeros((len(kept), 3))
    root_positions = None
    worst = 0.0
    for k, (parent, chain) in enumerate(chains):
        # Compose [R | t] down the chain: (R, t) <- (R R_n, t + R t_n).
        rotation = rotations[:, slot[chain[0]]]
        translation = translations[:, slot[chain[0]]]
        for node in chain[1:]:
            translation = translation + (rotation @ translations[:, slot[node], :, None])[..., 0]
            rotation = rotation @ rotations[:, slot[node]]
        local[:, k] = rotation
        if parent == -1:
            root_positions = translation
            continue
        reference = translation[0] if frames else torch.zeros(3, dtype=torch.float64)
        deviation = float((translation - reference).norm(dim=-1).max()) if frames else 0.0
        if deviation > selection.fold_tolerance_m:
            names = [motion.nodes[n].name for n in chain]
            moving = [motion.nodes[n].name for n in chain[:-1]] or []
            what = (
                f"its offset from {selection.joints[parent]!r} through dropped joint(s) {moving}"
                if moving
                else f"its offset from {selection.joints[parent]!r} (position channels)"
            )
            raise ProtoresError(
                f"{motion.source}: joint {selection.joints[k]!r} cannot be kept exactly:"
                f" {what} varies by {deviation:.3g} m over the frames (tolerance"
                f" {selection.fold_tolerance_m:g} m, chain {names}); "
                + (
                    "choose the joints to keep with a selection config (--joints)"
                    if selection.source.startswith("<")
                    else f"keep the moving joint in {selection.source}"
                )
            )
        worst = max(worst, deviation)
        offsets[k] = reference.numpy()

    names = list(selection.joints)
    skeleton = Skeleton(names=names, parents=parents, offsets=offsets, mirror_pairs=detect_mirror_pairs(names))
    return FoldedPose(skeleton=skeleton, local_rotations=local, root_positions=root_positions, offset_deviation_m=worst)
