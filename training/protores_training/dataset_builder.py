"""``protores data build``: BVH folders → a dataset folder (format: :mod:`.dataset`).

Steps: import every file (fold onto the selected joints, resample) → put all clips on one
skeleton → split by clip → drop exact duplicate frames → keep a seeded fraction → write
atomically. Same files, options and seed give byte-identical folders.

Conventions: right-handed, Y up, metres (see :mod:`protores.rotations`).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import torch

from protores.errors import ProtoresError
from protores.files import file_sha256
from protores.kinematics import forward_kinematics
from protores.rotations import axis_angle_to_matrix, matrix_to_quaternion, quaternion_slerp, quaternion_to_matrix
from protores.skeleton import Skeleton

from .dataset import DATASET_FORMAT, SPLITS, STORED_FIELDS
from .npzfile import write_npz_deterministic

__all__ = [
    "BuildOptions",
    "build_dataset",
    "import_clip",
    "ImportedClip",
    "canonicalise_clip",
    "split_clips",
    "resample_plan",
    "nominal_fps",
]


@dataclass
class BuildOptions:
    """Options of ``protores data build`` (see :func:`build_dataset`).

    Attributes:
        bvh_dir: folder searched recursively for ``*.bvh`` (sorted by relative path).
        out_dir: the dataset folder to write (replaced only when the build succeeds).
        joints: a selection config path (``configs/*.json``), or None to keep every joint.
        fps: target frame rate, or None to keep the source rate.
        fraction: share of each split's frames kept (seeded random choice), in (0, 1].
        seed: seeds the clip split and the frame choice.
        scale: file units to metres, overriding the config's ``scale`` when given.
        progress: show a tqdm progress bar over the files.
    """

    bvh_dir: Path
    out_dir: Path
    joints: Optional[Path] = None
    fps: Optional[float] = None
    fraction: float = 1.0
    seed: int = 0
    scale: Optional[float] = None
    progress: bool = True
    files: Optional[List[str]] = None  # relative paths to use instead of all *.bvh


@dataclass
class ImportedClip:
    """One BVH file reduced to the kept joints and resampled.

    ``local_rotations`` ``(F, J, 3, 3)`` and ``root_positions`` ``(F, 3)`` are float64
    torch tensors (metres); ``source_frames`` ``(F,)`` is each frame's (possibly
    fractional) frame index in the file.
    """

    skeleton: Skeleton
    local_rotations: torch.Tensor
    root_positions: torch.Tensor
    source_frames: np.ndarray
    source_fps: float
    source_frame_count: int
    sha256: str
    canonicalised: Dict[str, float] = field(default_factory=dict)


def nominal_fps(fps: float) -> float:
    """The frame rate a file means: BVH frame times are written rounded (``0.0333333``),
    so a rate within 0.01 % of a whole number is taken as that whole number."""
    nearest = round(fps)
    return float(nearest) if nearest >= 1 and abs(fps - nearest) <= 1e-4 * fps else float(fps)


def resample_plan(num_frames: int, source_fps: float, target_fps: Optional[float], skip: int = 0) -> Tuple[Optional[int], np.ndarray]:
    """Which source frames make the resampled clip.

    Returns ``(step, times)``: ``times`` are the (fractional) source frame indices of the
    output frames, starting at frame ``skip``. Rates are first made nominal
    (:func:`nominal_fps`). When the rate ratio is an integer (e.g. 120 → 30 fps) ``step``
    is that integer and ``times`` are whole frames ``skip, skip + step, ...``; otherwise
    ``step`` is None and the frames are interpolated (slerp rotations, lerp root) at
    multiples of ``source_fps / target_fps``, up to the last source frame.
    """
    if num_frames <= skip:
        return 1, np.zeros(0)
    if target_fps is None:
        return 1, np.arange(skip, num_frames, dtype=np.float64)
    ratio = nominal_fps(source_fps) / target_fps
    nearest = round(ratio)
    if nearest >= 1 and abs(ratio - nearest) <= 1e-4 * nearest:
        return int(nearest), np.arange(skip, num_frames, int(nearest), dtype=np.float64)
    last = num_frames - 1
    count = int(math.floor((last - skip) / ratio + 1e-9)) + 1
    return None, skip + np.arange(count, dtype=np.float64) * ratio


def _interpolate(local_rotations: torch.Tensor, root_positions: torch.Tensor, times: np.ndarray) -> Tuple[torch.Tensor, torch.Tensor]:
    """Pose at fractional frame ``times`` (slerp each joint's rotation, lerp the root)."""
    last = local_rotations.shape[0] - 1
    lower = np.clip(np.floor(times).astype(np.int64), 0, last)
    upper = np.minimum(lower + 1, last)
    t = torch.from_numpy(times - lower)
    quaternions = matrix_to_quaternion(local_rotations)
    lo, hi = torch.from_numpy(lower), torch.from_numpy(upper)
    q = quaternion_slerp(quaternions[lo], quaternions[hi], t[:, None].expand(-1, quaternions.shape[1]))
    root = root_positions[lo] + (root_positions[hi] - root_positions[lo]) * t[:, None]
    return quaternion_to_matrix(q), root


def import_clip(path: Union[str, Path], selection, target_fps: Optional[float] = None, data: Optional[bytes] = None) -> ImportedClip:
    """Read one BVH file, resample it and fold it onto ``selection``'s joints.

    For integer rate ratios the frames are picked before any computation (every
    ``step``-th frame from ``selection.skip_leading_frames``); otherwise the folded pose
    is interpolated. See :func:`resample_plan`.
    """
    from .bvh import parse_bvh
    from .joints import fold_motion

    path = Path(path)
    if data is None:
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise ProtoresError(f"{path}: cannot read ({exc.strerror})") from None
    motion = parse_bvh(data, source=str(path))
    step, times = resample_plan(motion.num_frames, motion.fps, target_fps, selection.skip_leading_frames)
    if step is not None:
        folded = fold_motion(motion.with_frames(times.astype(np.int64)), selection)
        rotations, root = folded.local_rotations, folded.root_positions
    else:
        first = selection.skip_leading_frames
        folded = fold_motion(motion.with_frames(slice(first, None)), selection)
        rotations, root = _interpolate(folded.local_rotations, folded.root_positions, times - first)
    return ImportedClip(
        skeleton=folded.skeleton,
        local_rotations=rotations,
        root_positions=root,
        source_frames=times,
        source_fps=motion.fps,
        source_frame_count=motion.num_frames,
        sha256=hashlib.sha256(data).hexdigest(),
    )


def _rotation_between(a: np.ndarray, b: np.ndarray) -> torch.Tensor:
    """The smallest rotation (3, 3) float64 taking direction ``a`` onto direction ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    sin, cos = np.linalg.norm(axis), float(np.dot(a, b))
    if sin < 1e-15:
        return torch.eye(3, dtype=torch.float64)
    return axis_angle_to_matrix(torch.from_numpy(axis / sin * math.atan2(sin, cos)))


def _canonical_offsets(clips: Sequence[ImportedClip]) -> np.ndarray:
    """Per joint, the offset most clips share (ties: the first clip's)."""
    stacked = np.stack([c.skeleton.offsets for c in clips])  # (C, J, 3)
    canonical = stacked[0].copy()
    for j in range(stacked.shape[1]):
        values, counts = np.unique(stacked[:, j], axis=0, return_counts=True)
        best = counts.max()
        for candidate in stacked[:, j]:  # first clip in file order among the most common
            if counts[np.all(values == candidate, axis=1)][0] == best:
                canonical[j] = candidate
                break
    return canonical


def canonicalise_clip(clip: ImportedClip, canonical: np.ndarray, tolerance: float, source: str) -> ImportedClip:
    """Put ``clip`` on the canonical skeleton without moving any joint.

    An offset that differs from the canonical one only in direction (same length within
    ``tolerance``) is absorbed by turning its parent's frame by the rotation ``Q`` between
    the two (parent local ``R Q``, joint local ``Qᵀ R``): every world position is kept
    exactly; the parent's world rotation changes by Q's angle, recorded in the manifest.
    Only allowed when the parent has no other kept child; anything else is an error.
    """
    skeleton = clip.skeleton
    rotations = clip.local_rotations.clone()
    record = {}
    for j in range(1, skeleton.num_joints):
        own, target = skeleton.offsets[j], canonical[j]
        if np.linalg.norm(own - target) <= tolerance:
            continue
        parent = skeleton.parents[j]
        length_gap = abs(np.linalg.norm(own) - np.linalg.norm(target))
        siblings = [c for c in skeleton.children(parent) if c != j]
        if length_gap > tolerance or siblings:
            raise ProtoresError(
                f"{source}: its skeleton differs from the other clips' at joint"
                f" {skeleton.names[j]!r} (offset {np.round(own, 6).tolist()} m vs"
                f" {np.round(target, 6).tolist()} m) and cannot be matched exactly"
            )
        q = _rotation_between(target, own)  # q @ target ∥ own
        rotations[:, parent] = rotations[:, parent] @ q
        rotations[:, j] = q.transpose(-1, -2) @ rotations[:, j]
        record[skeleton.names[parent]] = math.degrees(
            math.acos(max(-1.0, min(1.0, (float(torch.trace(q)) - 1.0) / 2.0)))
        )
    new_skeleton = Skeleton(skeleton.names, skeleton.parents, canonical, skeleton.mirror_pairs)
    return ImportedClip(
        skeleton=new_skeleton,
        local_rotations=rotations,
        root_positions=clip.root_positions,
        source_frames=clip.source_frames,
        source_fps=clip.source_fps,
        source_frame_count=clip.source_frame_count,
        sha256=clip.sha256,
        canonicalised=record,
    )


def split_clips(num_clips: int, seed: int) -> List[str]:
    """Split name per clip: a seeded permutation, 80/10/10 (val and test >= 1 clip each).

    Clips are numbered in sorted file order, so the same files and seed give the same
    split on every machine.
    """
    if num_clips < 3:
        raise ProtoresError(f"need at least 3 clips to split 80/10/10 by clip, found {num_clips}")
    num_val = max(1, round(0.1 * num_clips))
    num_test = max(1, round(0.1 * num_clips))
    order = np.random.default_rng(seed).permutation(num_clips)
    names = ["train"] * num_clips
    for i in order[:num_val]:
        names[int(i)] = "val"
    for i in order[num_val:num_val + num_test]:
        names[int(i)] = "test"
    return names


def _find_files(options: BuildOptions) -> List[str]:
    root = Path(options.bvh_dir)
    if not root.is_dir():
        raise ProtoresError(f"--bvh {root}: no such folder")
    if options.files is not None:
        files = sorted(options.files)
        for name in files:
            if not (root / name).is_file():
                raise ProtoresError(f"--bvh {root}: no file {name}")
        return files
    files = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.suffix.lower() == ".bvh" and p.is_file())
    if not files:
        raise ProtoresError(f"--bvh {root}: no .bvh files found (searched recursively)")
    return files


def _frame_keys(rotations: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """One opaque key per frame: the bytes of its stored rotations and root."""
    flat = np.concatenate((rotations.reshape(len(rotations), -1), roots), axis=1)
    flat = np.ascontiguousarray(flat)
    return flat.view(np.dtype((np.void, flat.dtype.itemsize * flat.shape[1]))).ravel()


def _check_options(options: BuildOptions) -> Path:
    """Validate option values; returns the output folder (errors name the option)."""
    if not 0.0 < options.fraction <= 1.0:
        raise ProtoresError(f"--fraction must be in (0, 1], got {options.fraction}")
    if options.fps is not None and not options.fps > 0:
        raise ProtoresError(f"--fps must be positive, got {options.fps}")
    if options.scale is not None and not options.scale > 0:
        raise ProtoresError(f"--scale must be positive, got {options.scale}")
    out_dir = Path(options.out_dir)
    if out_dir.exists() and (
        not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / "manifest.json").is_file())
    ):
        raise ProtoresError(f"--out {out_dir}: exists and is not a dataset folder; choose another path")
    return out_dir


def _import_all(options: BuildOptions, files: List[str]):
    """Import every file (with a progress bar); returns ``(clips, selection)``."""
    from .bvh import parse_bvh
    from .joints import all_joints_selection, load_selection

    root = Path(options.bvh_dir)
    selection = load_selection(options.joints) if options.joints else None
    if selection is not None and options.scale is not None:
        selection.scale = float(options.scale)
    iterator = files
    if options.progress:
        from tqdm import tqdm  # only the CLI path pays for it

        iterator = tqdm(files, desc="importing BVH", unit="file")
    clips: List[ImportedClip] = []
    for name in iterator:
        path = root / name
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise ProtoresError(f"{path}: cannot read ({exc.strerror})") from None
        if selection is None:  # no config: keep every joint of the first file
            selection = all_joints_selection(parse_bvh(data, str(path)), scale=options.scale or 1.0)
        clips.append(import_clip(path, selection, options.fps, data=data))
    return clips, selection


def _on_common_skeleton(clips: List[ImportedClip], sources: List[str], tolerance: float) -> List[ImportedClip]:
    """All clips on one skeleton (:func:`canonicalise_clip`), hierarchies checked."""
    canonical = _canonical_offsets(clips)
    clips = [canonicalise_clip(c, canonical, tolerance, source) for c, source in zip(clips, sources)]
    first = clips[0].skeleton
    for clip, source in zip(clips, sources):
        if clip.skeleton.names != first.names or clip.skeleton.parents != first.parents:
            raise ProtoresError(f"{source}: its joint hierarchy differs from {sources[0]}'s")
    return clips


def _stored_arrays(clip: ImportedClip, skeleton: Skeleton, clip_id: int) -> Dict[str, np.ndarray]:
    """One clip's frames as stored: float32 quaternions (w >= 0), FK in float64, metres."""
    _, positions = forward_kinematics(
        clip.local_rotations, clip.root_positions, torch.from_numpy(skeleton.offsets), skeleton.parents
    )
    frames = len(clip.source_frames)
    return {
        "local_rotations": matrix_to_quaternion(clip.local_rotations).numpy().astype(np.float32),
        "root_positions": clip.root_positions.numpy().astype(np.float32),
        "global_positions": positions.numpy().astype(np.float32),
        "clip_ids": np.full(frames, clip_id, dtype=np.int32),
        "source_frames": np.asarray(clip.source_frames, dtype=np.float64),
    }


def _first_occurrences(per_clip: List[Dict[str, np.ndarray]]) -> List[np.ndarray]:
    """Per clip, a mask of the frames kept when exact duplicates (identical stored
    rotations and root) are dropped across all clips, first occurrence in file order."""
    keys = [_frame_keys(a["local_rotations"], a["root_positions"]) for a in per_clip]
    all_keys = np.concatenate(keys)
    _, first_index = np.unique(all_keys, return_index=True)
    keep = np.zeros(all_keys.shape[0], dtype=bool)
    keep[first_index] = True
    starts = np.cumsum([0] + [len(k) for k in keys])
    return [keep[starts[i]:starts[i + 1]] for i in range(len(keys))]


def _assemble_split(parts: List[Dict[str, np.ndarray]], num_joints: int, fraction: float, rng_seed) -> Dict[str, np.ndarray]:
    """Concatenate the split's clips; keep a seeded random ``fraction`` of frames, in order."""
    empty = {
        "local_rotations": np.zeros((0, num_joints, 4), np.float32),
        "root_positions": np.zeros((0, 3), np.float32),
        "global_positions": np.zeros((0, num_joints, 3), np.float32),
        "clip_ids": np.zeros(0, np.int32),
        "source_frames": np.zeros(0, np.float64),
    }
    arrays = {k: (np.concatenate([p[k] for p in parts]) if parts else empty[k]) for k in STORED_FIELDS}
    frames = len(arrays["clip_ids"])
    if fraction < 1.0 and frames:
        count = max(1, int(round(fraction * frames)))
        chosen = np.sort(np.random.default_rng(rng_seed).choice(frames, size=count, replace=False))
        arrays = {k: v[chosen] for k, v in arrays.items()}
    return arrays


def _write_atomically(out_dir: Path, skeleton: Skeleton, split_arrays: Dict[str, Dict[str, np.ndarray]], manifest: Dict) -> None:
    """Write the folder beside ``out_dir`` and rename it into place only when complete
    (an existing dataset there is replaced only then); nothing is left behind on error."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    temporary = out_dir.parent / f".{out_dir.name}.building-{os.getpid()}"
    if temporary.exists():
        shutil.rmtree(temporary)
    temporary.mkdir()
    try:
        skeleton.save(temporary / "skeleton.json")
        for split, arrays in split_arrays.items():
            write_npz_deterministic(temporary / f"{split}.npz", arrays)
        manifest["files_sha256"] = {
            name: file_sha256(temporary / name) for name in ["skeleton.json"] + [f"{s}.npz" for s in SPLITS]
        }
        (temporary / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        if out_dir.exists():
            previous = out_dir.parent / f".{out_dir.name}.previous-{os.getpid()}"
            out_dir.rename(previous)
            temporary.rename(out_dir)
            shutil.rmtree(previous)
        else:
            temporary.rename(out_dir)
    finally:
        if temporary.exists():
            shutil.rmtree(temporary)


def build_dataset(options: BuildOptions, command: Optional[str] = None) -> Dict:
    """Build a dataset folder (format: :mod:`protores_training.dataset`); returns the manifest.

    Steps: import every file (fold, resample) → put all clips on one skeleton → split by
    clip (:func:`split_clips`) → drop exact duplicate frames (identical stored rotations
    and root, first occurrence in file order kept, across the whole dataset) → keep a
    seeded random ``fraction`` of each split's frames (in order) → write into a temporary
    folder beside ``out_dir``, renamed into place only when everything succeeded.
    """
    out_dir = _check_options(options)
    files = _find_files(options)
    sources = [str(Path(options.bvh_dir) / name) for name in files]
    clips, selection = _import_all(options, files)
    clips = _on_common_skeleton(clips, sources, selection.fold_tolerance_m)
    skeleton = clips[0].skeleton

    per_clip = [_stored_arrays(clip, skeleton, i) for i, clip in enumerate(clips)]
    keep = _first_occurrences(per_clip)
    split_names = split_clips(len(clips), options.seed)
    split_arrays, split_stats = {}, {}
    for split_index, split in enumerate(SPLITS):
        members = [i for i, name in enumerate(split_names) if name == split]
        parts = [{k: v[keep[i]] for k, v in per_clip[i].items()} for i in members]
        arrays = _assemble_split(parts, skeleton.num_joints, options.fraction, [options.seed, split_index])
        split_arrays[split] = arrays
        split_stats[split] = {
            "clips": len(members),
            "frames": int(len(arrays["clip_ids"])),
            "frames_before_fraction": int(sum(len(p["clip_ids"]) for p in parts)),
        }

    kept_per_clip = {split: np.bincount(a["clip_ids"], minlength=len(clips)) for split, a in split_arrays.items()}
    manifest_clips = []
    for i, (clip, name) in enumerate(zip(clips, files)):
        entry = {
            "id": i,
            "file": name,
            "sha256": clip.sha256,
            "split": split_names[i],
            "source_fps": round(clip.source_fps, 6),
            "source_frames": clip.source_frame_count,
            "resampled_frames": int(len(clip.source_frames)),
            "duplicates_dropped": int((~keep[i]).sum()),
            "kept_frames": int(kept_per_clip[split_names[i]][i]),
        }
        if clip.canonicalised:
            entry["canonicalised_parent_turn_deg"] = {k: round(v, 6) for k, v in clip.canonicalised.items()}
        manifest_clips.append(entry)
    manifest = {
        "format": DATASET_FORMAT,
        # The name from before the builder had its own module: kept so that a dataset
        # built through the API keeps its manifest bytes (eval sets match datasets by them).
        "created_by": command or "protores_training.dataset_builder.build_dataset",
        "options": {
            "bvh": str(options.bvh_dir),
            "joints": str(options.joints) if options.joints else None,
            "fps": options.fps,
            "fraction": options.fraction,
            "seed": options.seed,
            "scale": selection.scale,
        },
        "selection": selection.to_dict(),
        "resampling": _describe_resampling(options.fps, sorted({round(c.source_fps, 3) for c in clips})),
        "duplicates": "exact duplicate frames (identical stored rotations and root) dropped across the whole dataset, first occurrence in file order kept",
        "units": "metres; quaternions (x, y, z, w) with w >= 0; right-handed, Y up",
        "num_joints": skeleton.num_joints,
        "joint_names": skeleton.names,
        "num_clips": len(clips),
        "source_frames_total": int(sum(c.source_frame_count for c in clips)),
        "duplicates_dropped": int(sum(int((~k).sum()) for k in keep)),
        "splits": split_stats,
        "clips": manifest_clips,
    }
    _write_atomically(out_dir, skeleton, split_arrays, manifest)
    return manifest


def _describe_resampling(fps: Optional[float], source_fps: Sequence[float]) -> str:
    if fps is None:
        return "none (source frame rate kept)"
    ratios = [nominal_fps(s) / fps for s in source_fps]
    if all(abs(r - round(r)) <= 1e-4 * max(1, round(r)) and round(r) >= 1 for r in ratios):
        steps = sorted({int(round(r)) for r in ratios})
        return f"every {'/'.join(map(str, steps))}-th source frame ({'/'.join(map(str, source_fps))} fps -> {fps:g} fps)"
    return f"interpolated to {fps:g} fps: slerp of local rotations, linear root"
