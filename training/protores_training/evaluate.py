"""``protores eval``: score checkpoints and the classic IK baseline on frozen eval sets.

Every method solves the same requests from :mod:`protores_training.eval_sets`
folders and is scored with :mod:`protores_training.metrics`. The output is laid out like
Table 1 of the ProtoRes paper — methods as rows, datasets × metrics as columns, plus
parameter count, per-solve time at batch 1 on this machine and the training budget —
as markdown (printed and written to ``results.md``), JSON (``results.json``) and a PNG
chart (``results.png``).

Eval-set groups: ``random`` pools the files ``random-06`` … ``random-12`` (as the
paper does); ``five-point``, ``six-point`` and ``look-at`` are single files. The classic
IK solver handles positional effectors only, so it is scored on the 5- and 6-point files.

Learned models run through :class:`protores.solver.Solver` (the deployed path); with
``--refine-iterations N`` each ProtoRes checkpoint gets a second row solved with up to
``N`` refinement iterations. ``--posing classic`` (``--classic-posing``) solves with
:data:`protores.posing.CLASSIC_POSING` (no grounding, the classic refinement) instead of the
defaults, ``--posing both`` gives every learned row in both forms, side by side.

Editing-scenario folders (``protores evalset make --scenarios editing``) are scored by
:mod:`protores_training.scenario_eval` — sequences step by step with the previous answer
as the current pose — and get their own tables; with ``--data`` (the dataset the folder
came from) their naturalness is measured against its training split.
"""
from __future__ import annotations

import argparse
import json
import re
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import torch

from protores.cpu_threads import set_cpu_threads
from protores.effectors import EffectorBatch
from protores.errors import ProtoresError
from protores.files import file_sha256
from protores.rotations import quaternion_to_matrix
from protores.skeleton import Skeleton

from .eval_sets import EvalFile, load_eval_set, skeleton_sha256
from .metrics import MetricAccumulator, pose_metric_samples, summarize
from .scenario_eval import is_scenario_file, reference_summary, render_scenarios, score_scenario_file

__all__ = ["SolvedPoses", "Method", "evaluate", "render_markdown", "configure_parser", "run", "GROUPS"]

ARCHITECTURE_LABELS = {"protores": "ProtoRes", "transformer": "Transformer", "masked_fcr": "Masked-FCR"}
GROUPS = ("random", "five-point", "six-point", "look-at")
GROUP_TITLES = {
    "random": "Random 6–12 effectors (pooled)",
    "five-point": "5-point (chest, hands, feet; FinalIK setup)",
    "six-point": "6-point (hips, neck, hands, feet)",
    "look-at": "Look-at (hips, hands, feet positions + head look-at)",
}
CHUNK = 256  # poses per forward pass
POSING_CHOICES = ("default", "classic", "both")
CLASSIC_SUFFIX = " (classic posing)"


def _group_of(file: EvalFile) -> str:
    return "random" if file.header.get("kind") == "random" else file.name


@dataclass
class SolvedPoses:
    """Solved poses as matrices (float64): the inputs :func:`pose_metric_samples` needs,
    plus the local rotations as quaternions ``(x, y, z, w)`` where the method has them
    (the current pose of a sequence's next step)."""

    root_positions: torch.Tensor
    local_rotations: torch.Tensor
    global_rotations: torch.Tensor
    global_positions: torch.Tensor
    local_quaternions: Optional[torch.Tensor] = None


@dataclass
class Method:
    """One row of the table: a name and a batched ``solve(EffectorBatch) -> SolvedPoses``.

    Learned methods' ``solve`` also takes ``current_pose`` (a
    :class:`protores.posing.CurrentPose`, or ``None``), which scenario sequences pass.
    """

    label: str
    solve: Callable[[EffectorBatch], SolvedPoses]
    skeleton: Skeleton
    parameters: Optional[int]
    budget: str
    groups: Optional[Sequence[str]] = None  # None: every group
    details: Dict = field(default_factory=dict)


def _learned_method(path: str, label: Optional[str], refine_iterations: int, posing: str = "default",
                    solver=None) -> Method:
    from protores.networks import count_parameters
    from protores.posing import CLASSIC_POSING, DEFAULT_POSING
    from protores.solver import Solver

    solver = Solver.load(path) if solver is None else solver
    options = CLASSIC_POSING if posing == "classic" else DEFAULT_POSING
    meta = solver.metadata
    arch = meta.get("architecture", "?")
    steps, batch = meta.get("steps"), meta.get("batch_size")
    # The run's budget is in its command; the checkpoint may be its best, earlier step.
    planned = re.search(r"--steps[ =](\d+)", meta.get("training_command") or "")
    if steps is None or batch is None:
        budget = "unknown"
    elif planned and int(planned.group(1)) != int(steps):
        budget = f"{steps} × {batch} (checkpoint of a run planned for {planned.group(1)} steps)"
    else:
        budget = f"{steps} × {batch}"

    def solve(effectors: EffectorBatch, current_pose=None) -> SolvedPoses:
        result = solver.solve(effectors, refine_iterations=refine_iterations, posing=options,
                              current_pose=current_pose)
        return SolvedPoses(
            result.root_positions.double(),
            quaternion_to_matrix(result.local_rotations.double()),
            quaternion_to_matrix(result.global_rotations.double()),
            result.global_positions.double(),
            result.local_rotations,
        )

    name = label or ARCHITECTURE_LABELS.get(arch, arch)
    if refine_iterations > 0:
        name = f"{name} + refine {refine_iterations}"
    if posing == "classic":
        name += CLASSIC_SUFFIX
    return Method(name, solve, solver.skeleton, count_parameters(solver.model), budget,
                  details={"checkpoint": str(path), "architecture": arch, "model_id": solver.model_id,
                           "steps": steps, "batch_size": batch, "refine_iterations": refine_iterations,
                           "posing": posing, "training_command": meta.get("training_command")})


def _classic_ik_method(data_dir: str, iterations: int) -> Method:
    from .baselines.classic_ik import ClassicIK
    from .dataset import load_split

    split = load_split(data_dir, "train")
    ik = ClassicIK.from_split(split, iterations=iterations)

    def solve(effectors: EffectorBatch) -> SolvedPoses:
        r = ik.solve(effectors)
        return SolvedPoses(r.root_positions, r.local_rotations, r.global_rotations, r.global_positions)

    return Method("Classic IK (CCD)", solve, split.skeleton, 0, "none (mean pose of train)",
                  groups=("five-point", "six-point"),
                  details={"data": str(data_dir), "iterations": iterations, "start": "mean train pose"})


def _score_file(method: Method, file: EvalFile):
    parts = []
    for start in range(0, file.num_poses, CHUNK):
        stop = min(start + CHUNK, file.num_poses)
        batch = file.effectors.rows(slice(start, stop))
        solved = method.solve(batch)
        parts.append(
            pose_metric_samples(
                batch,
                solved.root_positions,
                solved.local_rotations,
                solved.global_rotations,
                solved.global_positions,
                torch.from_numpy(file.root_positions[start:stop]).double(),
                quaternion_to_matrix(torch.from_numpy(file.local_rotations[start:stop]).double()),
                torch.from_numpy(file.global_positions[start:stop]).double(),
            )
        )
    acc = MetricAccumulator(parts)
    return acc.pooled()


def _time_per_solve_ms(jobs: Sequence[Tuple[Method, EvalFile]], count: int) -> List[float]:
    """Median wall time (ms) of single-request solves (batch 1) for each ``(method, file)``.

    The methods take turns request by request (round robin, after two warm-ups each), so
    a shared machine's changing load falls on all of them alike.
    """
    count = max(1, min([count] + [f.num_poses for _, f in jobs]))
    for method, file in jobs:
        for i in range(min(2, file.num_poses)):
            method.solve(file.effectors.rows(slice(i, i + 1)))
    times: List[List[float]] = [[] for _ in jobs]
    for i in range(count):
        for k, (method, file) in enumerate(jobs):
            batch = file.effectors.rows(slice(i, i + 1))
            start = time.perf_counter()
            method.solve(batch)
            times[k].append(time.perf_counter() - start)
    return [1000.0 * statistics.median(t) for t in times]


def evaluate(methods: Sequence[Method], eval_sets_loaded: Sequence[Tuple[str, Dict, Skeleton, List[EvalFile]]],
             timing_solves: int = 30, progress: bool = True, references: Optional[Dict] = None) -> Dict:
    """Score every method on every eval set whose skeleton it shares.

    ``eval_sets_loaded`` are ``(dataset name, index, skeleton, files)``. Returns the JSON-ready
    results: ``{"datasets": {name: {"eval_set": ..., "methods": {label: ...}}}}``; a
    method's ``"scenarios"`` holds its editing-scenario summaries
    (:func:`protores_training.scenario_eval.score_scenario_file`) by file name.
    ``references`` maps a dataset name to ``(NaturalnessReference, description)`` for
    the scenario files' naturalness.
    """
    references = references or {}
    results: Dict = {"datasets": {}}
    jobs = []
    for dataset, index, skeleton, files in eval_sets_loaded:
        for method in methods:
            if skeleton_sha256(method.skeleton) == index["skeleton_sha256"]:
                jobs.append((dataset, index, files, method))
    timing_jobs: List[Tuple[str, Method, EvalFile]] = []
    iterator = jobs
    if progress:
        from tqdm import tqdm

        iterator = tqdm(jobs, desc="eval", unit="method")
    for dataset, index, files, method in iterator:
        entry = results["datasets"].setdefault(dataset, {
            "eval_set": {k: index.get(k) for k in ("seed", "split", "num_poses", "skeleton_sha256", "source_manifest_sha256")},
            "methods": {},
        })
        chosen = [f for f in files if method.groups is None or _group_of(f) in method.groups]
        per_file, per_group, scenarios = {}, {}, {}
        accumulators: Dict[str, MetricAccumulator] = {}
        reference, described = references.get(dataset, (None, None))
        if any(is_scenario_file(f) for f in files) and "scenario_reference" not in entry:
            entry["scenario_reference"] = reference_summary(files, skeleton, reference)
            entry["naturalness_reference"] = described
        for file in chosen:
            if is_scenario_file(file):
                scenarios[file.name] = dict(score_scenario_file(method.solve, file, skeleton, reference),
                                            kind=file.header["kind"])
                continue
            samples = _score_file(method, file)
            per_file[file.name] = summarize(samples)
            accumulators.setdefault(_group_of(file), MetricAccumulator()).add(samples)
        for group, acc in accumulators.items():
            per_group[group] = acc.summary()
        timing_file = next((f for f in chosen if f.name == "random-09"), None) or (chosen[0] if chosen else None)
        if timing_file is not None:
            timing_jobs.append((dataset, method, timing_file))
        entry["methods"][method.label] = {
            "parameters": method.parameters,
            "budget": method.budget,
            "ms_per_solve_batch1": None,
            "timing_file": timing_file.name if timing_file is not None else None,
            "groups": per_group,
            "files": per_file,
            "details": method.details,
        }
        if scenarios:
            entry["methods"][method.label]["scenarios"] = scenarios
    if timing_jobs:
        timings = _time_per_solve_ms([(m, f) for _, m, f in timing_jobs], timing_solves)
        for (dataset, method, _), ms in zip(timing_jobs, timings):
            results["datasets"][dataset]["methods"][method.label]["ms_per_solve_batch1"] = ms
    results["timing"] = ("median of single-request solves, all methods taking turns request by request "
                         f"({timing_solves} each)")
    return results


# ---------------------------------------------------------------- rendering
def _fmt(value: Optional[float], scale: float = 1.0, digits: int = 2) -> str:
    return "—" if value is None else f"{value * scale:.{digits}f}"


def _fmt_sig(value: Optional[float], scale: float = 1.0) -> str:
    """Three significant figures (MSEs span orders of magnitude)."""
    return "—" if value is None else f"{value * scale:.3g}"


def render_markdown(results: Dict, threads: int) -> str:
    """The Table-1-style markdown for ``results`` (see :func:`evaluate`)."""
    datasets = list(results["datasets"])
    labels: List[str] = []
    for d in datasets:
        for label in results["datasets"][d]["methods"]:
            if label not in labels:
                labels.append(label)
    lines = []
    for group in GROUPS:
        present = [d for d in datasets
                   if any(group in m["groups"] for m in results["datasets"][d]["methods"].values())]
        if not present:
            continue
        lines.append(f"### {GROUP_TITLES[group]}")
        lines.append("")
        header = ["Method"]
        for d in present:
            header += [f"{d} L_gpd ×10⁻³", f"{d} L_ikd ×10⁻³", f"{d} L_loc-geo"]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        for label in labels:
            cells = [label]
            seen = False
            for d in present:
                m = results["datasets"][d]["methods"].get(label, {}).get("groups", {}).get(group)
                seen |= m is not None
                m = m or {}
                cells += [_fmt_sig(m.get("root_mse"), 1e3), _fmt_sig(m.get("fk_mse"), 1e3),
                          _fmt(m.get("local_geodesic"), 1, 3)]
            if seen:
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    paper = [d for d in datasets if any(m["groups"] for m in results["datasets"][d]["methods"].values())]
    if paper:
        lines.append("### Effector errors (what an animator sees)")
        lines.append("")
        lines.append("| Dataset | Method | Eval-set file | position mm (mean) | position mm (p95) | rotation ° (mean) | look-at ° (mean) "
                     "| position mm (max) | rotation ° (p95) | rotation ° (max) | look-at ° (p95) | look-at ° (max) |")
        lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for d in paper:
        for label, m in results["datasets"][d]["methods"].items():
            for group in GROUPS:
                s = m["groups"].get(group)
                if s is None:
                    continue
                lines.append(f"| {d} | {label} | {group} | {_fmt(s['position_effector_mm_mean'], 1, 1)} | "
                             f"{_fmt(s['position_effector_mm_p95'], 1, 1)} | {_fmt(s['rotation_effector_deg_mean'], 1, 1)} | "
                             f"{_fmt(s['look_at_deg_mean'], 1, 1)} | {_fmt(s.get('position_effector_mm_max'), 1, 2)} | "
                             f"{_fmt(s.get('rotation_effector_deg_p95'), 1, 2)} | {_fmt(s.get('rotation_effector_deg_max'), 1, 2)} | "
                             f"{_fmt(s.get('look_at_deg_p95'), 1, 2)} | {_fmt(s.get('look_at_deg_max'), 1, 2)} |")
    if paper:
        lines.append("")
    lines.extend(render_scenarios(results))
    lines.append(f"### Cost (per-solve time at batch 1, this CPU, {threads} thread(s); methods timed in turns)")
    lines.append("")
    lines.append("| Dataset | Method | parameters | ms / solve | timed on | training budget (steps × batch) |")
    lines.append("|---|---|---|---|---|---|")
    for d in datasets:
        for label, m in results["datasets"][d]["methods"].items():
            params = "—" if not m["parameters"] else f"{m['parameters'] / 1e6:.2f} M"
            lines.append(f"| {d} | {label} | {params} | {_fmt(m['ms_per_solve_batch1'], 1, 1)} | {m['timing_file']} | {m['budget']} |")
    lines.append("")
    lines.append("L_gpd: root-position MSE (m²); L_ikd: FK joint-position MSE over all joints (m²); "
                 "L_loc-geo: mean local geodesic angle (rad). Lower is better everywhere.")
    return "\n".join(lines) + "\n"


def render_chart(results: Dict, path: Path) -> None:
    """Bar chart of L_ikd per eval-set group, one panel per dataset (PNG); a dataset of
    editing scenarios gets a panel of the worst strict position error per scenario file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    datasets = list(results["datasets"])
    # One colour per method across all panels (in order of first appearance).
    labels = list(dict.fromkeys(label for d in datasets for label in results["datasets"][d]["methods"]))
    palette = plt.get_cmap("tab10")
    colours = {label: palette(i % 10) for i, label in enumerate(labels)}
    fig, axes = plt.subplots(1, max(1, len(datasets)), figsize=(6.5 * max(1, len(datasets)), 5.0), squeeze=False)
    for ax, d in zip(axes[0], datasets):
        methods = results["datasets"][d]["methods"]
        width = 0.8 / max(1, len(methods))
        if not any(m["groups"] for m in methods.values()):
            _scenario_panel(ax, d, methods, colours, width)
            continue
        for k, (label, m) in enumerate(methods.items()):
            xs, ys = [], []
            for g, group in enumerate(GROUPS):
                s = m["groups"].get(group)
                if s is not None and s.get("fk_mse") is not None:
                    xs.append(g + k * width)
                    ys.append(s["fk_mse"] * 1e3)
            ax.bar(xs, ys, width=width, label=label, color=colours[label])
        ax.set_xticks([g + 0.4 - width / 2 for g in range(len(GROUPS))])
        ax.set_xticklabels(GROUPS)
        ax.set_yscale("log")
        ax.set_ylabel("L_ikd: FK position MSE ×10⁻³ m² (log)")
        ax.set_title(d)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _scenario_panel(ax, dataset: str, methods: Dict, colours: Dict, width: float) -> None:
    files = list(dict.fromkeys(name for m in methods.values() for name in m.get("scenarios", {})))
    for k, (label, m) in enumerate(methods.items()):
        xs, ys = [], []
        for g, name in enumerate(files):
            value = m.get("scenarios", {}).get(name, {}).get("position_mm_max")
            if value is not None:
                xs.append(g + k * width)
                ys.append(max(value, 1e-3))  # a log axis: met effectors show at 0.001 mm
        ax.bar(xs, ys, width=width, label=label, color=colours[label])
    ax.set_xticks([g + 0.4 - width / 2 for g in range(len(files))])
    ax.set_xticklabels(files, rotation=30, ha="right", fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("worst strict position error, mm (log)")
    ax.set_title(dataset)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=2, frameon=False)


# ---------------------------------------------------------------- CLI
def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", nargs="*", default=[], metavar="FILE",
                        help="checkpoints to score (FILE.pt/.json); each is scored on the eval sets with its skeleton")
    parser.add_argument("--label", nargs="*", default=None, metavar="NAME",
                        help="table names for the checkpoints, in order (default: the architecture's name)")
    parser.add_argument("--eval-sets", nargs="+", required=True, metavar="DIR",
                        help="eval-set folders ('protores evalset make')")
    parser.add_argument("--dataset-name", nargs="*", default=None, metavar="NAME",
                        help="column names for the eval-set folders, in order (default: the folder's dataset name)")
    parser.add_argument("--classic-ik", action="store_true", help="also score the classic CCD IK (5-/6-point files)")
    parser.add_argument("--data", nargs="*", default=[], metavar="DIR",
                        help="dataset folders the eval sets came from (classic IK starts from their mean train pose; "
                             "editing scenarios measure naturalness against their train split); "
                             "matched to eval sets by manifest sha256")
    parser.add_argument("--ik-iterations", type=int, default=30, help="classic IK: CCD sweeps before polishing (default 30)")
    parser.add_argument("--refine-iterations", type=int, default=0, metavar="N",
                        help="also score each ProtoRes checkpoint with up to N refinement iterations "
                             "(default 0 = no refined row)")
    parser.add_argument("--posing", choices=POSING_CHOICES, default="default",
                        help="how learned methods complete a request: the default posing options, the classic "
                             "(no grounding, the classic refinement) behaviour, or both side by side (rows marked '(classic posing)')")
    parser.add_argument("--classic-posing", dest="posing", action="store_const", const="classic",
                        help="the same as --posing classic")
    parser.add_argument("--max-poses", type=int, default=None, help="score only the first N poses of each file")
    parser.add_argument("--timing-solves", type=int, default=30, help="batch-1 solves timed per method (default 30)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--out", default=None, metavar="DIR", help="write results.md, results.json and results.png here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _naturalness_references(eval_sets_loaded, data_dirs: Sequence[str]) -> Dict:
    """For each scenario eval set, the train split of the ``--data`` folder it came from
    (by manifest sha256; else one with the same skeleton, said so), as
    ``{dataset name: (NaturalnessReference, description)}``."""
    from .dataset import load_split
    from .posing_metrics import NaturalnessReference
    from .scenario_maker import rest_forward

    out: Dict = {}
    candidates = []
    for data_dir in data_dirs:
        manifest = Path(data_dir) / "manifest.json"
        if not manifest.is_file():
            raise ProtoresError(f"{manifest}: missing (is {data_dir} a dataset folder?)")
        skeleton = Skeleton.load(Path(data_dir) / "skeleton.json")
        candidates.append((data_dir, file_sha256(manifest), skeleton_sha256(skeleton)))
    loaded: Dict[str, object] = {}
    for name, index, skeleton, files in eval_sets_loaded:
        if not any(is_scenario_file(f) for f in files):
            continue
        match = next((c for c in candidates if c[1] == index.get("source_manifest_sha256")), None)
        note = ""
        if match is None:
            match = next((c for c in candidates if c[2] == index.get("skeleton_sha256")), None)
            note = " (not the dataset build the eval set was made from: its manifest differs; same skeleton)"
        if match is None:
            continue
        data_dir = match[0]
        if data_dir not in loaded:
            split = load_split(data_dir, "train")
            loaded[data_dir] = NaturalnessReference.from_split(split, rest_forward(split.skeleton))
        reference = loaded[data_dir]
        out[name] = (reference, f"the train split of {data_dir}, {reference.num_poses} poses{note}")
    return out


def run(args: argparse.Namespace) -> int:
    if args.threads < 1:
        raise ProtoresError(f"--threads must be >= 1, got {args.threads}")
    set_cpu_threads(args.threads)
    if args.label is not None and len(args.label) != len(args.checkpoint):
        raise ProtoresError(f"--label gives {len(args.label)} names for {len(args.checkpoint)} checkpoints")
    if args.dataset_name is not None and len(args.dataset_name) != len(args.eval_sets):
        raise ProtoresError(f"--dataset-name gives {len(args.dataset_name)} names for {len(args.eval_sets)} eval-set folders")
    if args.refine_iterations < 0:
        raise ProtoresError(f"--refine-iterations must be >= 0, got {args.refine_iterations}")
    if not args.checkpoint and not args.classic_ik:
        raise ProtoresError("nothing to score: give --checkpoint FILE... and/or --classic-ik")

    eval_sets_loaded = []
    for k, eval_set_dir in enumerate(args.eval_sets):
        index, skeleton, files = load_eval_set(eval_set_dir)
        if args.max_poses is not None:
            files = [f.subset(args.max_poses) for f in files]
        name = args.dataset_name[k] if args.dataset_name else index.get("dataset") or Path(eval_set_dir).name
        if not args.dataset_name and any(name == other for other, _, _, _ in eval_sets_loaded):
            name = f"{name} ({Path(eval_set_dir).name})"  # e.g. the paper files and the editing scenarios of one dataset
        eval_sets_loaded.append((name, index, skeleton, files))

    methods: List[Method] = []
    postures = {"default": ("default",), "classic": ("classic",), "both": ("default", "classic")}[args.posing]
    for k, path in enumerate(args.checkpoint):
        from protores.solver import Solver

        label = args.label[k] if args.label else None
        solver = Solver.load(path)
        for posing in postures:
            methods.append(_learned_method(path, label, 0, posing, solver))
        if args.refine_iterations > 0 and methods[-1].details["architecture"] == "protores":
            for posing in postures:
                methods.append(_learned_method(path, label, args.refine_iterations, posing, solver))
    if args.classic_ik:
        if not args.data:
            raise ProtoresError("--classic-ik needs --data DIR (the dataset the eval set was made from)")
        by_sha = {index["source_manifest_sha256"]: name for name, index, _, _ in eval_sets_loaded}
        for data_dir in args.data:
            manifest = Path(data_dir) / "manifest.json"
            if not manifest.is_file():
                raise ProtoresError(f"{manifest}: missing (is {data_dir} a dataset folder?)")
            if file_sha256(manifest) not in by_sha:
                raise ProtoresError(f"{manifest}: no eval-set folder was made from this dataset "
                                    "(its manifest sha256 matches none of --eval-sets)")
            methods.append(_classic_ik_method(data_dir, args.ik_iterations))

    unmatched = [m.label for m in methods
                 if not any(skeleton_sha256(m.skeleton) == index["skeleton_sha256"] for _, index, _, _ in eval_sets_loaded)]
    if unmatched:
        raise ProtoresError(f"no eval-set folder has the skeleton of: {', '.join(unmatched)}")

    references = _naturalness_references(eval_sets_loaded, args.data)
    results = evaluate(methods, eval_sets_loaded, timing_solves=args.timing_solves, progress=not args.no_progress,
                       references=references)
    results["threads"] = args.threads
    results["max_poses"] = args.max_poses
    markdown = render_markdown(results, args.threads)
    print(markdown)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.md").write_text(markdown)
        (out / "results.json").write_text(json.dumps(results, indent=2, sort_keys=False) + "\n")
        render_chart(results, out / "results.png")
        print(f"wrote {out / 'results.md'}, {out / 'results.json'}, {out / 'results.png'}")
    return 0
