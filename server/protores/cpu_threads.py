"""One CPU thread count for torch and for the BLAS beneath it.

Debian's ``python3-torch`` calls the system ``libblas.so.3``. Where that is OpenBLAS
(``libopenblas0-pthread``, the fast one), OpenBLAS keeps its own thread pool, sized to
every core and deaf to ``torch.set_num_threads``: ``--threads 1`` would still run BLAS
calls on two threads, which on a shared 2-core machine is slower than one. PyPI's torch
brings its own BLAS that ``set_num_threads`` already governs.
"""
from __future__ import annotations

import ctypes
import os

import torch

__all__ = ["set_cpu_threads", "system_openblas_threads"]

_SYSTEM_BLAS = "libblas.so.3"


def _system_openblas():
    """The process's already-loaded system BLAS, where it is OpenBLAS; else None."""
    try:
        # RTLD_NOLOAD: only a library this process has loaded already (never load one).
        library = ctypes.CDLL(_SYSTEM_BLAS, mode=os.RTLD_NOLOAD)
    except (OSError, AttributeError):
        return None
    return library if hasattr(library, "openblas_set_num_threads") else None


def system_openblas_threads():
    """OpenBLAS's thread count in this process, or None where the system BLAS is not OpenBLAS."""
    library = _system_openblas()
    return None if library is None else int(library.openblas_get_num_threads())


def set_cpu_threads(threads: int) -> None:
    """Use ``threads`` CPU threads for torch's intra-op work and for the system OpenBLAS."""
    torch.set_num_threads(int(threads))
    library = _system_openblas()
    if library is not None:
        library.openblas_set_num_threads(int(threads))
