"""Shared pytest fixtures, in one place.

* ``mocap_dir``, ``cmu_small_data``, ``bandai_small_data``, ``cmu_skeleton``: real motion
  capture and small datasets built once per session by the real builder
  (``build_dataset``) from a few short clips read in place from ``../shared/mocap`` —
  never copied into the repository. ``cmu_small_data`` is the one built CMU dataset
  (:data:`CMU_SMALL_CLIPS`, ten clips) for every test that needs one. Without that folder
  every test that needs it is skipped with one reason (:data:`NO_MOCAP`), so a fresh
  clone runs the rest.
* ``cmu_clip``, ``bandai_clip``, ``cmu_skeleton``, ``bandai_skeleton``: one real clip of
  each rig as the project's importer reads it, committed in ``tests/data``
  (``tests/data/make_fixtures.py`` writes them), for the runtime's tests, which need
  neither the motion capture nor the training package.
* ``shipped_solver``: the shipped model loaded once (one torch thread).
* ``serve``: a factory, ``serve(*args)``, for real ``protores serve`` subprocesses on
  loopback (``--port 0 --threads 1`` and the shipped model, then ``args``); each is
  stopped at the end of the module and must exit 0.
* ``stop_signals_restored`` (every test): SIGINT and SIGTERM handlers as they were before
  the test.
"""
from __future__ import annotations

import signal
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MOCAP_DIR = REPO.parent / "shared" / "mocap"
NO_MOCAP = "motion capture not found at ../shared/mocap (see docs/development.md: Motion capture)"
CONFIGS = REPO / "training" / "protores_training" / "configs"
FIXTURE_DATA = REPO / "tests" / "data"
# The committed clips (tests/data/make_fixtures.py says how each was made).
CMU_CLIP_FIXTURE = FIXTURE_DATA / "cmu-09_02.npz"  # 33 frames at 30 fps, 19 joints
BANDAI_CLIP_FIXTURE = FIXTURE_DATA / "bandai-dash_giant_001.npz"  # 34 frames, 21 joints

# The one CMU dataset of the tests: ten short clips of subject 09 (seconds each, a few
# seconds to build; 8 train, 1 val, 1 test clip).
CMU_SMALL_CLIPS = [f"09/09_{i:02d}.bvh" for i in range(1, 11)]
# One real clip of each rig for the BVH reader and folding tests.
CMU_CLIP = "cmu-daz/09/09_03.bvh"
BANDAI_CLIP = "bandai-1/data/dataset-1_dash_giant_001.bvh"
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
    """The tests' CMU dataset folder: :data:`CMU_SMALL_CLIPS` (ten short clips) at 30 fps
    with configs/cmu.json, seed 0."""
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


def read_clip_fixture(path: Path):
    """``(skeleton, local_rotations (F, J, 3, 3), root_positions (F, 3))`` of a committed
    clip, the rotations and roots as float64 tensors."""
    import json

    import numpy as np
    import torch

    from protores.skeleton import Skeleton

    with np.load(path, allow_pickle=False) as data:
        skeleton = Skeleton.from_dict(json.loads(str(data["skeleton"])))
        return skeleton, torch.from_numpy(data["local_rotations"]), torch.from_numpy(data["root_positions"])


# The clips are read per module (40-50 KB each), so no test module sees tensors that
# another one changed in place.
@pytest.fixture(scope="module")
def cmu_clip():
    """CMU clip 09/09_02 (:data:`CMU_CLIP_FIXTURE`): skeleton, local rotations, roots."""
    return read_clip_fixture(CMU_CLIP_FIXTURE)


@pytest.fixture(scope="module")
def bandai_clip():
    """Bandai clip dash_giant_001, every second frame (:data:`BANDAI_CLIP_FIXTURE`)."""
    return read_clip_fixture(BANDAI_CLIP_FIXTURE)


@pytest.fixture(scope="module")
def cmu_skeleton(cmu_clip):
    """The :class:`protores.skeleton.Skeleton` of the CMU joint selection (19 joints), as
    imported from clip 09/09_02."""
    return cmu_clip[0]


@pytest.fixture(scope="module")
def bandai_skeleton(bandai_clip):
    """The Bandai joint selection's skeleton (21 joints), as imported from dash_giant_001."""
    return bandai_clip[0]


@pytest.fixture(scope="session")
def shipped_solver():
    """The shipped model as a :class:`protores.solver.Solver` (one torch thread)."""
    from protores.cpu_threads import set_cpu_threads
    from protores.solver import Solver
    from service_support import shipped_checkpoint

    set_cpu_threads(1)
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


@pytest.fixture(autouse=True)
def stop_signals_restored():
    """Puts SIGINT's and SIGTERM's handlers back after each test. ``protores serve`` run in
    this process (``main(["serve", ...])``, the tests of its start-up errors) leaves both
    ignored on its way out, as a process about to exit should; every subprocess started
    later would inherit "ignore" and outlive SIGTERM, whatever order the tests run in."""
    before = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    yield
    for signum, handler in before.items():
        if handler is not None and signal.getsignal(signum) is not handler:  # None: not set from Python
            signal.signal(signum, handler)
