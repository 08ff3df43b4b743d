"""Writes the small committed test fixtures from the motion capture (run from the repo root):

    PYTHONPATH=server:training python tests/data/make_fixtures.py

``cmu-09_02.npz``: CMU clip 09/09_02 imported at 30 fps with ``configs/cmu.json`` (33 frames,
19 joints): ``skeleton`` (the skeleton's JSON), ``local_rotations`` (F, J, 3, 3) and
``root_positions`` (F, 3), float64, so runtime tests need neither ``../shared/mocap`` nor
the training package. Plain arrays only (read with ``allow_pickle=False``).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from protores_training.dataset_builder import import_clip
from protores_training.joints import load_selection

REPO = Path(__file__).resolve().parents[2]


def main() -> None:
    clip = REPO.parent / "shared" / "mocap" / "cmu-daz" / "09" / "09_02.bvh"
    selection = load_selection(REPO / "training" / "protores_training" / "configs" / "cmu.json")
    imported = import_clip(clip, selection, target_fps=30)
    out = Path(__file__).resolve().parent / "cmu-09_02.npz"
    with open(out, "wb") as f:
        np.savez_compressed(f, skeleton=np.array(json.dumps(imported.skeleton.to_dict())),
                            local_rotations=imported.local_rotations.numpy(),
                            root_positions=imported.root_positions.numpy())
    print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
