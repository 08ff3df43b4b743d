"""`protores.cpu_threads`: --threads governs the system OpenBLAS too (Debian's torch route)."""
from __future__ import annotations

import pytest
import torch

from protores.cpu_threads import set_cpu_threads, system_openblas_threads


def test_thread_count_reaches_torch_and_the_system_openblas():
    if system_openblas_threads() is None:
        pytest.skip("the system BLAS of this process is not OpenBLAS (PyPI torch, or the reference BLAS)")
    before = torch.get_num_threads()
    try:
        set_cpu_threads(2)
        assert (torch.get_num_threads(), system_openblas_threads()) == (2, 2)
        set_cpu_threads(1)
        assert (torch.get_num_threads(), system_openblas_threads()) == (1, 1)
    finally:
        set_cpu_threads(before)
