"""The skeleton a model is trained on and a service announces.

A :class:`Skeleton` is plain data: joint names, parent indices in topological order
(``parents[0] == -1``, every parent comes before its children), rest offsets in metres
(the child's origin in its parent's frame, right-handed, Y up) and left/right mirror
pairs. It is saved as JSON and carried inside every checkpoint, so nothing in the
runtime hard-codes a particular rig.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .errors import ProtoresError
from .jsonfile import read_json

__all__ = ["Skeleton", "detect_mirror_pairs", "joint_side", "find_joint", "SkeletonError"]

SKELETON_FORMAT = "protores.skeleton/1"


class SkeletonError(ProtoresError, ValueError):
    """A skeleton description is inconsistent (bad parents, names, offsets or pairs).

    A :class:`ProtoresError`, so a command given a bad skeleton reports it as a clean
    error (exit 2); still a ``ValueError`` for code that caught it as one."""


# How a joint name says its side, tried in order: a regex with "<side>" where the side's
# spelling goes, then the left and the right spelling. Pairing a left joint with its right
# twin substitutes one spelling for the other; a candidate only counts when a joint of
# that name exists, so "Leftovers" pairs with nothing.
_SIDE_MARKS: Sequence[Tuple[str, str, str]] = (
    ("<side>", "Left", "Right"),
    ("<side>", "left", "right"),
    ("<side>", "LEFT", "RIGHT"),
    (r"(?<=[_.\-])<side>$", "L", "R"),          # Hand_L, hand.L
    (r"(?<=[_.\-])<side>$", "l", "r"),          # hand_l
    (r"(?<=[_.\-])<side>(?=[_.\-])", "L", "R"),  # Hand_L_end
    (r"^<side>(?=[A-Z_])", "l", "r"),            # lHand, l_hand
    (r"^<side>(?=[A-Z_])", "L", "R"),            # L_Hand
)
_LEFT_TO_RIGHT: Sequence[Tuple[str, str]] = tuple(
    (pattern.replace("<side>", left), right) for pattern, left, right in _SIDE_MARKS
)
_RIGHT_PATTERNS: Sequence[str] = tuple(pattern.replace("<side>", right) for pattern, _, right in _SIDE_MARKS)


def joint_side(name: str) -> Optional[str]:
    """``"left"``, ``"right"`` or ``None`` from a joint name, by the same naming
    conventions :func:`detect_mirror_pairs` pairs joints with (case-sensitive: ``rShldr``
    is right, ``root`` is neither)."""
    if any(re.search(pattern, name) for pattern, _ in _LEFT_TO_RIGHT):
        return "left"
    if any(re.search(pattern, name) for pattern in _RIGHT_PATTERNS):
        return "right"
    return None


def find_joint(skeleton: "Skeleton", pattern: str, side: Optional[str] = None) -> int:
    """First joint whose name matches ``pattern`` (a regular expression, case-insensitive)
    on ``side`` (``"left"``, ``"right"`` or ``None``, as :func:`joint_side` reads names).

    Raises :class:`SkeletonError` naming the pattern and the joints when none matches.
    """
    for i, name in enumerate(skeleton.names):
        if re.search(pattern, name, re.IGNORECASE) and joint_side(name) == side:
            return i
    where = f" on the {side} side" if side else ""
    raise SkeletonError(f"the skeleton has no joint matching /{pattern}/{where}; joints are {skeleton.names}")


def _right_twin_candidates(name: str) -> List[str]:
    out = []
    for pattern, repl in _LEFT_TO_RIGHT:
        twin, count = re.subn(pattern, repl, name, count=1)
        if count:
            out.append(twin)
    return out


def detect_mirror_pairs(names: Sequence[str]) -> List[Tuple[int, int]]:
    """Find (left, right) index pairs from naming conventions.

    Understands ``Left``/``Right`` words, ``l``/``r`` one-letter prefixes (``lHand``),
    and ``_L``/``_R`` (or ``.l``/``.r``) suffixes. A joint is paired only when its twin
    exists; unpaired joints mirror onto themselves.
    """
    index = {n: i for i, n in enumerate(names)}
    pairs: List[Tuple[int, int]] = []
    used = set()
    for i, name in enumerate(names):
        if i in used:
            continue
        for twin in _right_twin_candidates(name):
            j = index.get(twin)
            if j is not None and j != i and j not in used:
                pairs.append((i, j))
                used.update((i, j))
                break
    return pairs


@dataclass
class Skeleton:
    """Joint hierarchy with rest offsets in metres.

    Attributes:
        names: joint names, unique.
        parents: parent index per joint; ``-1`` for the single root at index 0; each
            parent index is smaller than its child's (topological order).
        offsets: ``(J, 3)`` float64, the joint's origin in its parent's frame (metres).
            The root's offset is its rest position and is not used by FK, which takes
            the root position from the pose.
        mirror_pairs: ``(left, right)`` joint index pairs for left/right mirroring.
    """

    names: List[str]
    parents: List[int]
    offsets: np.ndarray
    mirror_pairs: List[Tuple[int, int]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.names = [str(n) for n in self.names]
        self.parents = [int(p) for p in self.parents]
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        self.mirror_pairs = [(int(a), int(b)) for a, b in self.mirror_pairs]
        self.validate()

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        j = len(self.names)
        if j == 0:
            raise SkeletonError("skeleton has no joints")
        if len(set(self.names)) != j:
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise SkeletonError(f"duplicate joint names: {dup}")
        if len(self.parents) != j:
            raise SkeletonError(f"{len(self.parents)} parents for {j} joints")
        if self.offsets.shape != (j, 3):
            raise SkeletonError(f"offsets must have shape ({j}, 3), got {self.offsets.shape}")
        if not np.all(np.isfinite(self.offsets)):
            raise SkeletonError("offsets contain NaN or infinite values")
        if self.parents[0] != -1:
            raise SkeletonError("joint 0 must be the root (parent -1)")
        for i, p in enumerate(self.parents[1:], start=1):
            if not 0 <= p < i:
                raise SkeletonError(
                    f"joint {i} ({self.names[i]!r}) has parent {p}: parents must come first"
                )
        seen = set()
        for a, b in self.mirror_pairs:
            if not (0 <= a < j and 0 <= b < j) or a == b or a in seen or b in seen:
                raise SkeletonError(f"bad mirror pair ({a}, {b})")
            seen.update((a, b))

    # ------------------------------------------------------------------ derived
    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name`` (``KeyError`` naming it if absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"unknown joint {name!r}; joints are {self.names}") from None

    @property
    def mirror_index(self) -> np.ndarray:
        """``(J,)`` permutation sending each joint to its mirror twin (itself if none)."""
        perm = np.arange(self.num_joints)
        for a, b in self.mirror_pairs:
            perm[a], perm[b] = b, a
        return perm

    def children(self, joint: int) -> List[int]:
        return [i for i, p in enumerate(self.parents) if p == joint]

    def bone_lengths(self) -> np.ndarray:
        """``(J,)`` distance of each joint from its parent (0 for the root)."""
        lengths = np.linalg.norm(self.offsets, axis=1)
        lengths[0] = 0.0
        return lengths

    def mirrored(self) -> "Skeleton":
        """The skeleton reflected through the YZ plane (x → −x), twins swapped.

        FK of a mirrored pose on the mirrored skeleton equals the mirror of FK of the
        pose on this one exactly, even for a rig that is not perfectly symmetric.
        """
        perm = self.mirror_index
        offsets = self.offsets[perm].copy()
        offsets[:, 0] *= -1.0
        return Skeleton(list(self.names), list(self.parents), offsets, list(self.mirror_pairs))

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> Dict:
        return {
            "format": SKELETON_FORMAT,
            "units": "metres",
            "convention": "right-handed, Y up; offsets are child origins in the parent frame",
            "names": self.names,
            "parents": self.parents,
            "offsets": [[float(v) for v in row] for row in self.offsets],
            "mirror_pairs": [list(p) for p in self.mirror_pairs],
        }

    @classmethod
    def from_dict(cls, data: Dict) -> "Skeleton":
        try:
            return cls(
                names=data["names"],
                parents=data["parents"],
                offsets=np.asarray(data["offsets"], dtype=np.float64),
                mirror_pairs=[tuple(p) for p in data.get("mirror_pairs", [])],
            )
        except KeyError as exc:
            raise SkeletonError(f"skeleton JSON lacks the field {exc.args[0]!r}") from None

    def save(self, path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path) -> "Skeleton":
        path = Path(path)
        data = read_json(path, "skeleton", error=SkeletonError)
        try:
            return cls.from_dict(data)
        except SkeletonError as exc:
            raise SkeletonError(f"{path}: {exc}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Skeleton):
            return NotImplemented
        return (
            self.names == other.names
            and self.parents == other.parents
            and np.array_equal(self.offsets, other.offsets)
            and sorted(self.mirror_pairs) == sorted(other.mirror_pairs)
        )
