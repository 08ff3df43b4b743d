"""Architectures by name, so a checkpoint can rebuild any of them.

Every architecture is built as ``Cls(config, skeleton)`` and maps an
:class:`~protores.effectors.EffectorBatch` to a :class:`~.blocks.ModelOutput`; the
package (:mod:`protores.networks`) registers the built-in ones when it is imported.
"""
from __future__ import annotations

from typing import Dict, Optional, Type

from torch import nn

__all__ = ["ARCHITECTURES", "register_architecture", "find_architecture"]

ARCHITECTURES: Dict[str, Type[nn.Module]] = {}


def register_architecture(name: str, cls: Type[nn.Module]) -> Type[nn.Module]:
    """Make ``cls`` buildable from checkpoints as ``name``; returns ``cls``.

    ``cls(config: dict, skeleton: Skeleton)`` must build the module and its
    ``forward(EffectorBatch)`` must return a :class:`ModelOutput`.
    """
    existing = ARCHITECTURES.get(name)
    if existing is not None and existing is not cls:
        raise ValueError(f"architecture {name!r} is already registered to {existing.__name__}")
    ARCHITECTURES[name] = cls
    return cls


def find_architecture(name: str) -> Optional[Type[nn.Module]]:
    """The class registered as ``name``, or ``None``."""
    return ARCHITECTURES.get(name)
