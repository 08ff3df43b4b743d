"""Shared pytest fixtures, in one place.

* ``mocap_dir``, ``cmu_small_data``, ``bandai_small_data``, ``cmu_skeleton``: real motion
  capture and small datasets built once per session by the real builder
  (``build_dataset``) from a few short clips read in place from ``../shared/mocap`` —
  never copied into the repository. Without that folder every test that needs it is
  skipped with one reason (:data:`NO_MOCAP`), so a fresh clone runs the rest.
* ``shipped_solver``: the shipped model loaded once (one torch thread).
* ``serve``: a factory, ``serve(*args)``, for real ``protores serve`` subprocesses on
  loopback (``--port 0 --threads 1`` and the shipped model, then ``args``); each is
  stopped at the end of the module and must exit 0.
"""
from __future__ import annotations

import functools
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MOCAP_DIR = REPO.parent / "shared" / "mocap"
NO_MOCAP = "motion capture not found at ../shared/mocap (see README: Set up, motion capture)"
CONFIGS = REPO / "training" / "protores_training" / "configs"

# Short clips (seconds each) so a session pays a few seconds for both datasets.
CMU_SMALL_CLIPS = ["09/09_02.bvh", "09/09_03.bvh", "09/09_04.bvh", "09/09_07.bvh", "09/09_08.bvh", "09/09_10.bvh"]
# One real clip of each rig for the BVH reader and folding tests.
CMU_CLIP = "cmu-daz/09/09_03.bvh"
BANDAI_CLIP = "bandai-1/data/dataset-1_dash_giant_001.bvh"
# Ten short clips for the model, sampling and training tests (built once per process).
CMU_TRAINING_CLIPS = [f"09/09_{i:02d}.bvh" for i in range(1, 11)]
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


@functools.lru_cache(maxsize=None)
def _small_cmu_dataset() -> Path:
    from protores_training.dataset_builder import BuildOptions, build_dataset

    root = Path(tempfile.mkdtemp(prefix="protores-model-tests-"))
    bvh_dir = root / "bvh"
    bvh_dir.mkdir()
    for clip in CMU_TRAINING_CLIPS:
        (bvh_dir / Path(clip).name).symlink_to(MOCAP_DIR / "cmu-daz" / clip)
    out = root / "cmu10"
    build_dataset(
        BuildOptions(bvh_dir=bvh_dir, out_dir=out, joints=CONFIGS / "cmu.json",
                     fps=30.0, fraction=1.0, seed=0, scale=None, progress=False),
        command="tests/conftest.py",
    )
    return out


def small_cmu_dataset() -> Path:
    """Folder of a dataset built from ten short real CMU clips (subject 09, symlinked into a
    temporary folder; cached per process, so torchrun's ranks and the tests share it), or
    skip the calling test where the motion capture is missing."""
    require_mocap()
    return _small_cmu_dataset()


@pytest.fixture(scope="session")
def mocap_dir() -> Path:
    """``../shared/mocap`` (read-only motion capture; see its README)."""
    return require_mocap()


def require_mocap() -> Path:
    """``../shared/mocap``, or skip the calling test with :data:`NO_MOCAP`."""
    if not MOCAP_DIR.is_dir():
        pytest.skip(NO_MOCAP)
    return MOCAP_DIR


@pytest.fixture(scope="module")
def cmu_motion(mocap_dir):
    """The parsed BVH of :data:`CMU_CLIP` (every joint)."""
    from protores_training.bvh import read_bvh

    return read_bvh(mocap_dir / CMU_CLIP)


@pytest.fixture(scope="module")
def bandai_motion(mocap_dir):
    """The parsed BVH of :data:`BANDAI_CLIP` (every joint)."""
    from protores_training.bvh import read_bvh

    return read_bvh(mocap_dir / BANDAI_CLIP)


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


@pytest.fixture(scope="session")
def shipped_solver():
    """The shipped model as a :class:`protores.solver.Solver` (one torch thread)."""
    import torch

    from protores.solver import Solver
    from service_support import shipped_checkpoint

    torch.set_num_threads(1)
    return Solver.load(shipped_checkpoint())


@pytest.fixture(scope="module")
def serve():
    """``serve(*args, **kwargs)`` starts ``protores serve --port 0 --threads 1 --checkpoint
    SHIPPED *args`` (``kwargs`` go to :class:`service_support.ServerProcess`) and returns
    it; at the module's end each server still running is stopped and must exit 0."""
    from service_support import ServerProcess, shipped_checkpoint

    started = []

    def start(*args: str, **kwargs) -> "ServerProcess":
        proc = ServerProcess(["--port", "0", "--threads", "1", "--checkpoint", str(shipped_checkpoint()),
                              *args], **kwargs)
        started.append(proc)
        return proc

    yield start
    codes = [(proc.address, proc.stop()) for proc in started if proc.alive()]
    assert all(code == 0 for _, code in codes), f"servers that did not exit 0: {codes}"
