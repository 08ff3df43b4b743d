"""Shared helpers for the model/training tests: a small real CMU dataset, built once.

The dataset is built by the project's own importer from ten short CMU clips (subject
09) read in place from ``../shared/mocap`` (symlinked into a temporary folder, never
copied into the repository), at 30 fps with the shipped joint selection.
"""
from __future__ import annotations

import functools
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MOCAP = REPO.parent / "shared" / "mocap" / "cmu-daz"
CLIPS = [f"09/09_{i:02d}.bvh" for i in range(1, 11)]


@functools.lru_cache(maxsize=None)
def small_cmu_dataset() -> Path:
    """Folder of a dataset built from ten short real CMU clips (cached per process)."""
    from protores_training.dataset_builder import BuildOptions, build_dataset

    root = Path(tempfile.mkdtemp(prefix="protores-model-tests-"))
    bvh_dir = root / "bvh"
    bvh_dir.mkdir()
    for clip in CLIPS:
        (bvh_dir / Path(clip).name).symlink_to(MOCAP / clip)
    out = root / "cmu10"
    build_dataset(
        BuildOptions(bvh_dir=bvh_dir, out_dir=out, joints=REPO / "training/protores_training/configs/cmu.json",
                     fps=30.0, fraction=1.0, seed=0, scale=None, progress=False),
        command="tests/model_fixtures.py",
    )
    return out
