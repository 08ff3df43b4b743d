"""File helpers shared by the runtime and training: the one file-hash function."""
from __future__ import annotations

import hashlib
import os
from typing import Union

__all__ = ["file_sha256"]

PathLike = Union[str, os.PathLike]


def file_sha256(path: PathLike) -> str:
    """Hex sha256 of the file's bytes, read in 1 MiB chunks (checkpoints can be large)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()
