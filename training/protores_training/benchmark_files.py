"""The old name of :mod:`.eval_sets` (reader) and :mod:`.eval_set_maker` (maker).

Kept so that code written before eval sets got their name still imports; new code uses
the two modules directly.
"""
from protores.files import file_sha256

from .eval_set_maker import find_landmarks, limb_groups
from .eval_set_maker import make_eval_set as make_benchmark
from .eval_sets import EVAL_SET_FORMAT as BENCHMARK_FORMAT
from .eval_sets import EvalFile as BenchmarkFile
from .eval_sets import load_eval_file as load_benchmark_file
from .eval_sets import load_eval_set as load_benchmark
from .eval_sets import skeleton_sha256
from .npzfile import write_npz_deterministic

__all__ = [
    "BENCHMARK_FORMAT",
    "BenchmarkFile",
    "limb_groups",
    "find_landmarks",
    "make_benchmark",
    "load_benchmark",
    "load_benchmark_file",
    "skeleton_sha256",
    "file_sha256",
    "write_npz_deterministic",
]
