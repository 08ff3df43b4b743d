"""Shared pytest fixtures: where the motion capture lives and small real datasets.

The datasets are built once per test session by the real builder (``build_dataset``)
from a few short clips read in place from ``../shared/mocap`` — never copied into the
repository — so tests run on a fresh clone where ``data/`` does not exist.
"""
from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MOCAP_DIR = REPO.parent / "shared" / "mocap"
CONFIGS = REPO / "training" / "protores_training" / "configs"

# Short clips (seconds each) so a session pays a few seconds for both datasets.
CMU_SMALL_CLIPS = ["09/09_02.bvh", "09/09_03.bvh", "09/09_04.bvh", "09/09_07.bvh", "09/09_08.bvh", "09/09_10.bvh"]
BANDAI_SMALL_CLIPS = [
    "dataset-1_byebye_angry_001.bvh",
    "dataset-1_dash_chimpira_001.bvh",
    "dataset-1_dash_giant_001.bvh",
    "dataset-1_dash_musical_001.bvh",
    "dataset-1_run_masculinity_001.bvh",
    "dataset-1_walk_normal_002.bvh",  # one of the clips whose right shin offset differs
]


def _build_small(tmp_root: Path, name: str, bvh_dir: Path, clips, config: str, fps):
    from protores_training.dataset_builder import BuildOptions, build_dataset

    out = tmp_root / name
    build_dataset(
        BuildOptions(
            bvh_dir=bvh_dir, out_dir=out, joints=CONFIGS / config, fps=fps, seed=0, progress=False, files=list(clips)
        )
    )
    return out


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    """``../shared/mocap`` (read-only motion capture; see its README)."""
    if not MOCAP_DIR.is_dir():
        pytest.skip(f"{MOCAP_DIR} is missing")
    return MOCAP_DIR


@pytest.fixture(scope="session")
def cmu_small_data(tmp_path_factory, mocap_dir) -> Path:
    """A dataset folder built from 6 short CMU clips at 30 fps with configs/cmu.json."""
    return _build_small(
        tmp_path_factory.mktemp("cmu_small"), "cmu", mocap_dir / "cmu-daz", CMU_SMALL_CLIPS, "cmu.json", 30
    )


@pytest.fixture(scope="session")
def bandai_small_data(tmp_path_factory, mocap_dir) -> Path:
    """A dataset folder built from 6 short Bandai clips (30 fps) with configs/bandai.json."""
    return _build_small(
        tmp_path_factory.mktemp("bandai_small"), "bandai", mocap_dir / "bandai-1" / "data",
        BANDAI_SMALL_CLIPS, "bandai.json", None,
    )


@pytest.fixture(scope="session")
def cmu_skeleton(cmu_small_data):
    """The :class:`protores.skeleton.Skeleton` of the CMU joint selection (19 joints)."""
    from protores.skeleton import Skeleton

    return Skeleton.load(cmu_small_data / "skeleton.json")
