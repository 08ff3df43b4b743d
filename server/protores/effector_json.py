"""Effector JSON: the file form of a request's effectors (``protores solve``, the
benchmarks' example request), read into ``protores.v1.Effector`` messages.

A document is ``{"effectors": [EFFECTOR, ...]}`` (other top-level keys, such as a
``"comment"``, are ignored); each effector is described in :func:`effector_from_dict`
and in docs/service.md, "Effector JSON". Every error names where it is, e.g.
``pose.json: effectors[2].position: expected 3 numbers, got 2``.
"""
from __future__ import annotations

from typing import List, Mapping

from .effector_messages import float_values, look_at, position, rotation
from .errors import ProtoresError
from .v1 import protores_pb2 as pb

__all__ = ["effector_from_dict", "effectors_from_json"]


def effector_from_dict(entry: Mapping, where: str = "effector") -> "pb.Effector":
    """One effector from its JSON form (see docs/service.md, "Effector JSON").

    ``{"joint": "lHand" | 10, "type": "position" | "rotation" | "look_at",
    "position": [x, y, z] | "rotation": [x, y, z, w] | "target": [x, y, z] +
    "direction": [x, y, z], "tolerance": 0.0, "weight": 1.0}``. ``where`` prefixes
    error messages (e.g. ``"pose.json: effectors[2]"``).
    """
    if not isinstance(entry, Mapping):
        raise ProtoresError(f"{where}: expected an object, got {type(entry).__name__}")
    known = {"joint", "type", "position", "rotation", "target", "direction", "tolerance", "weight"}
    unknown = sorted(set(entry) - known)
    if unknown:
        raise ProtoresError(f"{where}: unknown field(s) {unknown}; fields are {sorted(known)}")
    if "joint" not in entry:
        raise ProtoresError(f"{where}.joint: missing (a joint name or index)")
    joint = entry["joint"]
    if not isinstance(joint, (str, int)) or isinstance(joint, bool):
        raise ProtoresError(f"{where}.joint: expected a joint name or index, got {joint!r}")
    kind = entry.get("type")
    tolerance = entry.get("tolerance", 0.0)
    weight = entry.get("weight")
    for name, value in (("tolerance", tolerance), ("weight", weight)):
        if value is not None and (not isinstance(value, (int, float)) or isinstance(value, bool)):
            raise ProtoresError(f"{where}.{name}: expected a number, got {value!r}")

    def need(name: str, size: int) -> List[float]:
        if name not in entry:
            raise ProtoresError(f"{where}.{name}: missing (required for type {kind!r})")
        value = entry[name]
        if not isinstance(value, (list, tuple)) or any(
                not isinstance(v, (int, float)) or isinstance(v, bool) for v in value):
            raise ProtoresError(f"{where}.{name}: expected {size} numbers, got {value!r}")
        return float_values(value, size, f"{where}.{name}")

    try:
        if kind == "position":
            return position(joint, need("position", 3), tolerance, weight)
        if kind == "rotation":
            return rotation(joint, need("rotation", 4), tolerance, weight)
        if kind == "look_at":
            return look_at(joint, need("target", 3), need("direction", 3), tolerance, weight)
    except ProtoresError as exc:
        if str(exc).startswith(where):
            raise
        raise ProtoresError(f"{where}: {exc}") from None
    raise ProtoresError(f"{where}.type: expected 'position', 'rotation' or 'look_at', got {kind!r}")


def effectors_from_json(data, where: str = "effectors") -> List["pb.Effector"]:
    """The effector list of a parsed effector JSON document (``{"effectors": [...]}``)."""
    # other top-level keys (e.g. "comment") are ignored
    if not isinstance(data, Mapping) or not isinstance(data.get("effectors"), list):
        raise ProtoresError(f"{where}: expected an object with an 'effectors' list")
    return [effector_from_dict(e, f"{where}: effectors[{i}]") for i, e in enumerate(data["effectors"])]
