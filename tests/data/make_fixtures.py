"""Writes the small committed test fixtures from the motion capture (run from the repo root):

    PYTHONPATH=server:training python tests/data/make_fixtures.py

Each is one real clip imported by the project's importer (``import_clip``) and its joint
selection config, stored as ``skeleton`` (the skeleton's JSON), ``local_rotations``
(F, J, 3, 3) and ``root_positions`` (F, 3), float64, so the runtime's tests need neither
``../shared/mocap`` nor the training package. Plain arrays only (read with
``allow_pickle=False``); written by the project's deterministic npz writer (fixed member
timestamps, deflated), so a re-run gives the same bytes.

``cmu-09_02.npz``: CMU clip 09/09_02 at 30 fps with ``configs/cmu.json`` (33 frames,
19 joints; about 40 KB).

``bandai-dash_giant_001.npz``: Bandai Namco clip ``dataset-1_dash_giant_001`` at its own
30 fps with ``configs/bandai.json``, every second frame (34 frames, 21 joints; about 50 KB).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from protores_training.dataset_builder import import_clip
from protores_training.joints import load_selection
from protores_training.npzfile import write_npz_deterministic

REPO = Path(__file__).resolve().parents[2]
MOCAP = REPO.parent / "shared" / "mocap"
CONFIGS = REPO / "training" / "protores_training" / "configs"
HERE = Path(__file__).resolve().parent

# name: (clip under ../shared/mocap, selection config, target fps or None, frame step)
FIXTURES = {
    "cmu-09_02.npz": ("cmu-daz/09/09_02.bvh", "cmu.json", 30, 1),
    "bandai-dash_giant_001.npz": ("bandai-1/data/dataset-1_dash_giant_001.bvh", "bandai.json", None, 2),
}


def write_fixture(name: str, clip: str, config: str, fps, step: int) -> Path:
    imported = import_clip(MOCAP / clip, load_selection(CONFIGS / config), target_fps=fps)
    out = HERE / name
    write_npz_deterministic(out, {
        "skeleton": np.array(json.dumps(imported.skeleton.to_dict())),
        "local_rotations": imported.local_rotations.numpy()[::step],
        "root_positions": imported.root_positions.numpy()[::step],
    }, compress=True)
    return out


def main() -> None:
    for name, (clip, config, fps, step) in FIXTURES.items():
        out = write_fixture(name, clip, config, fps, step)
        print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
