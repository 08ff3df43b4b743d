"""``protores train``: train ProtoRes (or a baseline) on a dataset folder.

One command for one CPU, one GPU, or many processes: launched by ``torchrun``
(``RANK``/``WORLD_SIZE`` in the environment) it runs PyTorch DDP — gloo on CPU, NCCL on
CUDA — with ``--batch-size`` split evenly over the processes; only rank 0 writes files.

Every step's randomness (frames, augmentation, effectors, dropout) comes from a seed
derived from ``(--seed, rank, step)``, so a run is repeatable and ``--resume`` continues
exactly where the saved state left off.

Files in ``--out RUN_DIR``:

* ``checkpoint.pt`` + ``checkpoint.json`` — the weights with the **best** validation
  FK position error so far (what ``protores serve``/``eval`` should load);
* ``last.pt`` + ``last.json`` — the weights at the most recent save;


* ``log.jsonl`` — one JSON object per line: training records (step, loss terms,
  samples/s, learning rate, wall time) and validation records (``"val": {...}``);
* ``validation.png`` — the validation FK error and the learning rate against the step,
  redrawn at every validation (where matplotlib is installed).

The learning rate follows ``--schedule`` (``protores_training.schedule``), a function of
the step recorded in ``run.json`` and in each checkpoint, so a resumed run goes on with
the planned rate.

The validation set is fixed: sampled once (seed 1234, no augmentation) from the
dataset's val split.
"""
from __future__ import annotations

import argparse
import gc
import hashlib
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch
import torch.distributed as dist

from protores import __version__
from protores.checkpoint import load_tensors, save_checkpoint
from protores.cpu_threads import set_cpu_threads
from protores.errors import ProtoresError
from protores.files import file_sha256
from protores.jsonfile import read_json
from protores.networks import ARCHITECTURES, count_parameters, find_architecture, resolve_config

from .dataset import load_split
from .losses import LossScales, protores_loss
from .sampling import SamplingConfig, TrainingBatch, make_training_batch, sample_effector_count
from .curves import write_validation_plot
from .schedule import SCHEDULES, LearningRateSchedule

__all__ = ["configure_parser", "run", "build_model", "model_config", "step_seed", "VALIDATION_SEED"]

VALIDATION_SEED = 1234
VALIDATION_CHUNK = 256
DEFAULT_PRESET = "small"


# ---------------------------------------------------------------- CLI
def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, help="dataset folder made by 'protores data build'")
    parser.add_argument("--arch", default="protores",
                        help="architecture: protores (default), transformer or masked_fcr")
    parser.add_argument("--preset", default=None,
                        help=f"model size preset (ProtoRes: paper, medium, small, tiny; default {DEFAULT_PRESET})")
    parser.add_argument("--config", default=None,
                        help="JSON object of model settings overriding the preset, e.g. '{\"width\": 256}' "
                             "(default: none, the preset as it is)")
    parser.add_argument("--out", required=True, help="run folder (checkpoints and log.jsonl)")
    parser.add_argument("--steps", type=int, default=20000, help="total optimisation steps (default 20000)")
    parser.add_argument("--batch-size", type=int, default=256,
                        help="poses per step, over all processes (default 256; the paper used 2048)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads per process (default: torch's choice)")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where training runs (default cpu)")
    parser.add_argument("--resume", action="store_true", help="continue the run saved in --out")
    parser.add_argument("--init-from", default=None, metavar="CHECKPOINT",
                        help="start a new run from these weights (a checkpoint .pt of the same architecture and "
                             "config, e.g. the shipped model) instead of random ones (default: random)")
    parser.add_argument("--min-effectors", type=int, default=3,
                        help="fewest effectors of a training request (Algorithm 1: 3; default 3)")
    parser.add_argument("--min-positions", type=int, default=3,
                        help="how many of a request's effectors are positions at least (Algorithm 1: 3; default 3)")
    parser.add_argument("--seed", type=int, default=0, help="seed of initialisation and sampling (default 0)")
    parser.add_argument("--lr", type=float, default=2e-4,
                        help="Adam learning rate: the schedule's peak (default 2e-4, the paper's)")
    parser.add_argument("--schedule", default=None, choices=SCHEDULES,
                        help="learning-rate schedule: constant, or cosine (warm-up, then a cosine decay to "
                             "--final-lr-ratio x --lr at --steps); default constant, and with --resume the "
                             "schedule the run recorded")
    parser.add_argument("--warmup-steps", type=int, default=0,
                        help="steps of linear warm-up to --lr (default 0)")
    parser.add_argument("--final-lr-ratio", type=float, default=0.02,
                        help="cosine: the last step's learning rate as a fraction of --lr (default 0.02)")
    parser.add_argument("--val-every", type=int, default=1000,
                        help="validate and save checkpoints every K steps, and at the end (default 1000)")
    parser.add_argument("--val-size", type=int, default=2048, help="poses in the fixed validation set (default 2048)")
    parser.add_argument("--log-every", type=int, default=50, help="write a training record every K steps (default 50)")
    parser.add_argument("--max-wall-minutes", type=float, default=None,
                        help="stop (validate and save) at the first step after this much training time "
                             "(default: no limit)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _check_args(args: argparse.Namespace) -> None:
    for name in ("steps", "batch_size", "val_every", "val_size", "log_every"):
        if getattr(args, name) < 1:
            raise ProtoresError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.threads is not None and args.threads < 1:
        raise ProtoresError(f"--threads must be >= 1, got {args.threads}")
    if args.max_wall_minutes is not None and not args.max_wall_minutes > 0:
        raise ProtoresError(f"--max-wall-minutes must be > 0, got {args.max_wall_minutes}")
    if not args.lr > 0:
        raise ProtoresError(f"--lr must be > 0, got {args.lr}")
    if args.min_effectors < 1 or args.min_effectors > 16:
        raise ProtoresError(f"--min-effectors must be 1..16, got {args.min_effectors}")
    if args.min_positions < 0 or args.min_positions > args.min_effectors:
        raise ProtoresError(f"--min-positions must be 0..--min-effectors ({args.min_effectors}), got {args.min_positions}")
    if args.device == "cuda" and not torch.cuda.is_available():
        raise ProtoresError("--device cuda: no CUDA device is available")


# ---------------------------------------------------------------- models
def _initialise_from(model: torch.nn.Module, arch: str, config: Dict, path: Path) -> None:
    """Load a checkpoint's weights into ``model`` (same architecture and config, checked
    against its JSON metadata; tensors only: ``weights_only=True``)."""
    from protores.checkpoint import checkpoint_paths, load_weights
    from protores.jsonfile import read_json

    weights, metadata_path = checkpoint_paths(path)
    if not weights.is_file():
        raise ProtoresError(f"--init-from {path}: no such checkpoint")
    metadata = read_json(metadata_path)
    if metadata.get("architecture") != arch or metadata.get("config") != config:
        raise ProtoresError(f"--init-from {path}: it is {metadata.get('architecture')} with config "
                            f"{metadata.get('config')}; --arch/--preset/--config must match")
    model.load_state_dict(load_weights(weights))


def _architecture_class(name: str):
    cls = find_architecture(name)
    if cls is None:
        raise ProtoresError(f"--arch: unknown architecture {name!r}; known: {', '.join(sorted(ARCHITECTURES))}")
    return cls


def model_config(arch: str, preset: Optional[str], overrides: Optional[Dict] = None) -> Dict:
    """The full model config for ``arch`` from a preset name and overrides.

    ProtoRes uses :data:`protores.networks.PRESETS`; another architecture's presets are its
    class attribute ``PRESETS`` or its module's ``PRESETS`` (name -> config dict).
    """
    cls = _architecture_class(arch)
    if arch == "protores":
        return resolve_config(overrides, preset or DEFAULT_PRESET)
    presets = getattr(cls, "PRESETS", None) or getattr(sys.modules.get(cls.__module__), "PRESETS", None) or {}
    config: Dict = {}
    if preset is not None:
        if preset not in presets:
            raise ProtoresError(f"--preset: unknown preset {preset!r} for {arch}; presets: {sorted(presets)}")
        config.update(presets[preset])
    config.update(overrides or {})
    return config


def build_model(arch: str, config: Dict, skeleton) -> torch.nn.Module:
    """``ARCHITECTURES[arch](config, skeleton)``."""
    return _architecture_class(arch)(config, skeleton)


# ---------------------------------------------------------------- randomness
def step_seed(seed: int, rank: int, step: int) -> int:
    """A 63-bit seed for ``(seed, rank, step)`` (rank -1: shared by all ranks)."""
    text = f"protores-train:{seed}:{rank}:{step}".encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "little") & ((1 << 63) - 1)


def _generator(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


# ---------------------------------------------------------------- data
def validation_batches(split, size: int, config: SamplingConfig) -> List[TrainingBatch]:
    """The fixed validation set: ``size`` frames, chunks with their own effector counts."""
    gen = _generator(VALIDATION_SEED)
    count = min(size, split.num_frames)
    frames = torch.randperm(split.num_frames, generator=gen)[:count].numpy()
    batches = []
    for start in range(0, count, VALIDATION_CHUNK):
        idx = np.sort(frames[start:start + VALIDATION_CHUNK])
        batches.append(make_training_batch(split.local_rotations[idx], split.root_positions[idx],
                                           split.skeleton, gen, config, augment=False))
    return batches


def training_batch(split, batch_size: int, seed: int, rank: int, step: int,
                   config: SamplingConfig) -> TrainingBatch:
    """Step ``step``'s batch for ``rank`` (N shared by all ranks, frames per rank)."""
    n = sample_effector_count(_generator(step_seed(seed, -1, step)), config, split.skeleton.num_joints)
    gen = _generator(step_seed(seed, rank, step))
    idx = torch.randint(0, split.num_frames, (batch_size,), generator=gen).numpy()
    return make_training_batch(split.local_rotations[idx], split.root_positions[idx], split.skeleton,
                               gen, config, num_effectors=n)


def _to_device(batch: TrainingBatch, device: torch.device) -> TrainingBatch:
    p = batch.poses
    poses = type(p)(p.local_rotations.to(device), p.root_positions.to(device),
                    p.global_rotations.to(device), p.global_positions.to(device))
    return TrainingBatch(poses, batch.effectors.to(device), batch.loss_weights.to(device))


def _loss(model, batch: TrainingBatch, scales: LossScales) -> Dict[str, torch.Tensor]:
    out = model(batch.effectors)
    p = batch.poses
    return protores_loss(out, p.local_rotations, p.global_rotations, p.global_positions,
                         batch.effectors, batch.loss_weights, scales)


def evaluate_batches(model, batches: List[TrainingBatch], device: torch.device,
                     scales: LossScales) -> Dict[str, float]:
    """Validation loss and the paper's metrics (plus effector errors) over ``batches``."""
    from .metrics import MetricAccumulator, pose_metric_samples

    was_training = model.training
    model.eval()
    acc = MetricAccumulator()
    loss_sum, count = 0.0, 0
    with torch.no_grad():
        for batch in batches:
            batch = _to_device(batch, device)
            out = model(batch.effectors)
            p = batch.poses
            terms = protores_loss(out, p.local_rotations, p.global_rotations, p.global_positions,
                                  batch.effectors, batch.loss_weights, scales)
            size = batch.effectors.batch_size
            loss_sum += float(terms["total"]) * size
            count += size
            acc.add(pose_metric_samples(batch.effectors.to("cpu"), out.root_positions.cpu(),
                                        out.local_rotations.cpu(), out.global_rotations.cpu(),
                                        out.global_positions.cpu(), p.root_positions.cpu(),
                                        p.local_rotations.cpu(), p.global_positions.cpu()))
    model.train(was_training)
    summary = {k: v for k, v in acc.summary().items() if v is not None}
    summary["loss"] = loss_sum / max(count, 1)
    return summary


# ---------------------------------------------------------------- distributed
def _distributed(device_kind: str) -> Tuple[int, int, int]:
    """``(rank, world_size, local_rank)``; initialises the process group under torchrun."""
    if "RANK" not in os.environ or "WORLD_SIZE" not in os.environ:
        return 0, 1, 0
    rank, world = int(os.environ["RANK"]), int(os.environ["WORLD_SIZE"])
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device_kind == "cuda" else "gloo")
    return rank, world, local_rank


def _weights_digest(model: torch.nn.Module) -> str:
    digest = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


# ---------------------------------------------------------------- the run
def _command_line(args: argparse.Namespace, world: int) -> str:
    """The command that reproduces this run, rebuilt from the parsed options."""
    parts = ["protores", "train", "--data", str(args.data), "--arch", args.arch]
    if args.preset is not None:
        parts += ["--preset", args.preset]
    if args.config:
        parts += ["--config", args.config]
    parts += ["--out", str(args.out), "--steps", str(args.steps), "--batch-size", str(args.batch_size),
              "--seed", str(args.seed), "--lr", f"{args.lr:g}", "--val-every", str(args.val_every),
              "--val-size", str(args.val_size), "--device", args.device]
    if args.schedule is not None and (args.schedule != "constant" or args.warmup_steps):
        parts += ["--schedule", args.schedule, "--warmup-steps", str(args.warmup_steps)]
        if args.schedule == "cosine":
            parts += ["--final-lr-ratio", f"{args.final_lr_ratio:g}"]
    if args.threads is not None:
        parts += ["--threads", str(args.threads)]
    if args.max_wall_minutes is not None:
        parts += ["--max-wall-minutes", f"{args.max_wall_minutes:g}"]
    if args.resume:
        parts += ["--resume"]
    if args.init_from:
        parts += ["--init-from", str(args.init_from)]
    if (args.min_effectors, args.min_positions) != (3, 3):
        parts += ["--min-effectors", str(args.min_effectors), "--min-positions", str(args.min_positions)]
    command = " ".join(shlex.quote(p) for p in parts)
    if world > 1:
        command = f"torchrun --nproc_per_node {world} -m protores.cli " + command[len("protores "):]
    return command


def _append_log(path: Path, record: Dict) -> None:
    with open(path, "a") as handle:
        handle.write(json.dumps(record) + "\n")


def _progress(total: int, initial: int, disable: bool):
    try:
        from tqdm import tqdm
    except ImportError:  # the runtime stack (Debian 12) has no tqdm; train without a bar
        return None
    interactive = sys.stderr.isatty()
    return tqdm(total=total, initial=initial, disable=disable, unit="step", dynamic_ncols=True,
                mininterval=0.5 if interactive else 30.0)


def run(args: argparse.Namespace) -> int:
    _check_args(args)
    if args.threads is not None:
        set_cpu_threads(args.threads)
    rank, world, local_rank = _distributed(args.device)
    try:
        status = _train(args, rank, world, local_rank)
        if dist.is_initialized():
            # Every rank leaves together: a rank tearing down gloo while another still
            # talks to it can abort the process ("terminate called ...").
            dist.barrier()
    finally:
        if dist.is_initialized():
            gc.collect()  # drop the DDP reducer before its process group goes
            dist.destroy_process_group()
    if world > 1 and "TORCHELASTIC_RUN_ID" in os.environ:
        # A torchrun worker whose work is done: checkpoints and logs are written and
        # closed, the process group is gone. Leave without the interpreter's teardown,
        # where C++ static destructors have been seen to abort a rank now and then
        # (CI, rarely: "terminate called without an active exception", exit -6).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    return status


def _resume_progress(state: dict) -> dict:
    """Step, best metric, wall time, best metrics and optimiser param groups of a resume.pt.

    Files written before the JSON form kept them as pickled floats (readable by torch >= 2
    only); both are read.
    """
    if "progress_json" in state:
        return json.loads(state["progress_json"])
    return {"step": state["step"], "best_metric": state["best_metric"], "elapsed_s": state["elapsed_s"],
            "best_metrics": json.loads(state.get("best_metrics_json", "{}")),
            "param_groups": state["optimizer"]["param_groups"]}


def _train(args: argparse.Namespace, rank: int, world: int, local_rank: int) -> int:
    if args.batch_size % world:
        raise ProtoresError(f"--batch-size {args.batch_size} is not divisible by the {world} processes")
    device = torch.device(f"cuda:{local_rank}" if args.device == "cuda" else "cpu")
    if device.type == "cuda":
        torch.cuda.set_device(device)
    data_dir = Path(args.data)
    train_split = load_split(data_dir, "train")
    val_split = load_split(data_dir, "val")
    if train_split.skeleton != val_split.skeleton:
        raise ProtoresError(f"{data_dir}: train and val splits disagree on the skeleton")
    skeleton = train_split.skeleton
    try:
        overrides = json.loads(args.config) if args.config else None
    except json.JSONDecodeError as exc:
        raise ProtoresError(f"--config: not valid JSON at column {exc.colno} ({exc.msg})") from None
    if overrides is not None and not isinstance(overrides, dict):
        raise ProtoresError("--config must be a JSON object")

    out_dir = Path(args.out)
    run_info_path = out_dir / "run.json"
    resume_path = out_dir / "resume.pt"
    log_path = out_dir / "log.jsonl"
    config = model_config(args.arch, args.preset, overrides)
    history: List[str] = []  # every command that trained this run, in order
    if args.resume:
        if not resume_path.is_file() or not run_info_path.is_file():
            raise ProtoresError(f"{out_dir}: nothing to resume (no resume.pt/run.json; run without --resume)")
        previous = read_json(run_info_path, "run record")
        history = list(previous.get("training_commands", [previous.get("training_command")]))
        if previous["architecture"] != args.arch or previous["config"] != config:
            raise ProtoresError(f"{run_info_path}: the saved run is {previous['architecture']} with config "
                                f"{previous['config']}; --arch/--preset/--config must match to resume")
    elif resume_path.exists() or log_path.exists():
        raise ProtoresError(f"{out_dir}: already holds a run; pass --resume to continue it or choose another --out")
    recorded_schedule = previous.get("lr_schedule") if args.resume else None
    if args.schedule is None and recorded_schedule is not None and recorded_schedule["kind"] != "constant":
        # A planned schedule goes on as planned; a constant one takes --lr, as a hand-made
        # step decay (resume with a lower --lr) always has.
        schedule = LearningRateSchedule.from_dict(recorded_schedule)
    else:
        schedule = LearningRateSchedule(kind=args.schedule or "constant", peak=args.lr, total_steps=args.steps,
                                        warmup_steps=args.warmup_steps, final_ratio=args.final_lr_ratio)

    torch.manual_seed(step_seed(args.seed, -1, -1))  # identical initial weights on every rank
    model = build_model(args.arch, config, skeleton).to(device)
    if args.init_from and not args.resume:
        _initialise_from(model, args.arch, config, Path(args.init_from))
    optimizer = torch.optim.Adam(model.parameters(), lr=args.lr)
    start_step, best_metric, elapsed_before, best_metrics = 0, math.inf, 0.0, {}
    if args.resume:
        state = load_tensors(resume_path, "resume.pt is what 'protores train' writes as it goes; run again "
                                          "without --resume to start over", what="resume state")
        model.load_state_dict(state["model"])
        progress = _resume_progress(state)
        optimizer.load_state_dict({"state": state["optimizer_state"], "param_groups": progress["param_groups"]}
                                  if "optimizer_state" in state else state["optimizer"])
        start_step = int(progress["step"])
        best_metric = float(progress["best_metric"])
        elapsed_before = float(progress["elapsed_s"])
        best_metrics = progress["best_metrics"]
    train_model = model
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        train_model = DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)

    sampling = SamplingConfig(min_effectors=args.min_effectors, min_positions=args.min_positions)
    scales = LossScales()
    per_rank = args.batch_size // world
    val_batches = validation_batches(val_split, args.val_size, sampling) if rank == 0 else []
    manifest_sha = file_sha256(data_dir / "manifest.json")
    # The trivial answer's pose (mean root-relative joint positions of the train split),
    # kept in the metadata so accuracy checks can compare against it without the data.
    mean_pose = (train_split.global_positions - train_split.root_positions[:, None]).mean(axis=0)
    history.append(_command_line(args, world))
    if rank == 0:
        out_dir.mkdir(parents=True, exist_ok=True)
        run_info_path.write_text(json.dumps({
            "architecture": args.arch, "config": config, "data": str(data_dir),
            "data_manifest_sha256": manifest_sha, "training_command": _command_line(args, world),
            "training_commands": history, "parameters": count_parameters(model), "world_size": world,
            "sampling": sampling.to_dict(), "loss_scales": scales.to_dict(), "lr_schedule": schedule.to_dict(),
        }, indent=2) + "\n")

    def save(step: int, val_metrics: Dict, elapsed: float) -> None:
        nonlocal best_metric, best_metrics
        meta = {
            "architecture": args.arch, "config": config, "skeleton": skeleton.to_dict(),
            "data_manifest_sha256": manifest_sha, "data": str(data_dir),
            "training_command": _command_line(args, world), "training_commands": history,
            "steps": step, "batch_size": args.batch_size,
            "lr": args.lr, "lr_schedule": schedule.to_dict(), "seed": args.seed, "world_size": world, "device": args.device,
            "threads": args.threads, "wall_time_s": round(elapsed, 1),
            "parameters": count_parameters(model), "metrics": {"val": val_metrics},
            "project_version": __version__, "torch_version": torch.__version__,
            "mean_pose_root_relative": [[round(float(v), 6) for v in row] for row in mean_pose],
        }
        save_checkpoint(out_dir / "last", model, meta)
        metric = val_metrics.get("fk_mse", math.inf)
        if metric <= best_metric:
            best_metric, best_metrics = metric, dict(val_metrics, step=step)
            save_checkpoint(out_dir / "checkpoint", model, meta)
        tmp = resume_path.with_name("resume.pt.tmp")
        optimizer_state = optimizer.state_dict()
        # Only tensors, ints and strings go into the pickle: torch 1.13's weights_only
        # reader (Debian 12) rejects pickled floats ("Unsupported operand 71"), so the
        # scalars and the optimiser's hyper-parameters travel as JSON (floats exact).
        progress = {"step": step, "best_metric": best_metric, "elapsed_s": elapsed,
                    "best_metrics": best_metrics, "param_groups": optimizer_state["param_groups"]}
        torch.save({"model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
                    "optimizer_state": optimizer_state["state"], "progress_json": json.dumps(progress)}, tmp)
        os.replace(tmp, resume_path)

    bar = _progress(args.steps, start_step, disable=rank != 0 or args.no_progress)
    model.train()
    t_start = time.perf_counter()
    t_window, window_steps = t_start, 0
    step = start_step
    last_val_fk = math.nan
    for step in range(start_step + 1, args.steps + 1):
        for group in optimizer.param_groups:
            group["lr"] = schedule.at(step)
        batch = _to_device(training_batch(train_split, per_rank, args.seed, rank, step, sampling), device)
        torch.manual_seed(step_seed(args.seed, rank, step) ^ 1)  # dropout
        terms = _loss(train_model, batch, scales)
        optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        optimizer.step()
        window_steps += 1
        if bar is not None:
            bar.update(1)
        if step % args.log_every == 0 or step == args.steps:
            now = time.perf_counter()
            samples_per_s = window_steps * args.batch_size / max(now - t_window, 1e-9)
            t_window, window_steps = now, 0
            record = {"step": step, **{k: float(v.detach()) for k, v in terms.items()},
                      "effectors": batch.effectors.num_effectors,
                      "samples_per_s": round(samples_per_s, 1), "lr": schedule.at(step),
                      "wall_s": round(elapsed_before + now - t_start, 2)}
            if rank == 0:
                _append_log(log_path, record)
                if bar is not None:
                    bar.set_postfix(loss=f"{record['total']:.4g}", samples_s=f"{samples_per_s:.0f}",
                                    lr=f"{schedule.at(step):.2g}", val_fk=f"{last_val_fk:.3e}")
        out_of_time = args.max_wall_minutes is not None and (
            elapsed_before + time.perf_counter() - t_start >= 60.0 * args.max_wall_minutes)
        if world > 1 and args.max_wall_minutes is not None:
            flag = torch.tensor([float(out_of_time)], device=device)
            dist.all_reduce(flag)  # every rank stops at the same step
            out_of_time = bool(flag.item() > 0)
        if step % args.val_every == 0 or step == args.steps or out_of_time:
            if rank == 0:
                val = evaluate_batches(model, val_batches, device, scales)
                elapsed = elapsed_before + time.perf_counter() - t_start
                _append_log(log_path, {"step": step, "val": val, "wall_s": round(elapsed, 2)})
                save(step, val, elapsed)
                last_val_fk = val.get("fk_mse", math.nan)
                write_validation_plot(log_path, out_dir / "validation.png")
                if bar is not None:
                    bar.write(f"step {step}: val fk_mse {val.get('fk_mse', float('nan')):.3e} "
                              f"root_mse {val.get('root_mse', float('nan')):.3e} "
                              f"local_geo {val.get('local_geodesic', float('nan')):.3f}")
            if world > 1:
                dist.barrier()
        if out_of_time:
            if rank == 0:
                _append_log(log_path, {"step": step, "stopped": f"--max-wall-minutes {args.max_wall_minutes:g} reached"})
            break
    if bar is not None:
        bar.close()
    if world > 1:
        digests: List[Optional[str]] = [None] * world
        dist.all_gather_object(digests, _weights_digest(model))
        if rank == 0:
            _append_log(log_path, {"step": step, "rank_weight_sha256": digests,
                                   "ranks_identical": len(set(digests)) == 1})
    if rank == 0:
        print(f"trained {args.arch} to step {step}; best val fk_mse "
              f"{best_metrics.get('fk_mse', float('nan')):.4e} at step {best_metrics.get('step')}; "
              f"checkpoint: {out_dir / 'checkpoint.pt'}")
    return 0
