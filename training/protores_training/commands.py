"""The ``protores`` subcommands this package provides.

``pyproject.toml`` registers each under the entry-point group ``protores.commands``; the
runtime's CLI (:mod:`protores.cli`) finds them there, so it never names this package.
Only the chosen command's module is imported, when it runs.
"""
from protores.cli import Command

DATA = Command("protores_training.data_cli", "build training datasets from BVH motion capture")
TRAIN = Command("protores_training.train", "train a ProtoRes model (or a baseline)")
EVALSET = Command("protores_training.eval_set_cli", "make a frozen eval set (accuracy test files) from a dataset split")
EVAL = Command("protores_training.evaluate", "score checkpoints and baselines on eval sets")

__all__ = ["DATA", "TRAIN", "EVALSET", "EVAL"]
