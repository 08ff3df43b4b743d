"""``protores eval`` on editing-scenario files: solving them as an editor would, scoring
them with :mod:`protores_training.posing_metrics`, and their markdown tables.

Files come from :mod:`protores_training.scenario_maker` (kinds ``sparse``, ``drag``,
``unreachable``, ``look_around``). Sequence files (drag, look-around) are solved step by
step in order, every sequence of a file batched per step, each step with
``current_pose`` = that sequence's previous answer (the first step: the file's
ground-truth pose, the test pose the editor was showing); the other files are solved in
chunks without a current pose. Summary keys per file (``None`` where nothing to score):

* every file: ``num_requests``; strict-effector errors of the requests' reachable
  effectors (all but the unreachable hand): ``position_mm_{mean,p95,max}``,
  ``rotation_deg_{p95,max}``, ``look_at_deg_{p95,max}``; with a naturalness reference:
  ``naturalness_rotation_deg_p95`` (every joint of every solved pose pooled),
  ``naturalness_worst_joint`` and ``naturalness_worst_joint_deg_p95`` (the joint whose
  p95 is largest), ``naturalness_pose_mm_{p50,p95}``.
* sparse: the paper's ``root_mse``, ``fk_mse``, ``local_geodesic`` (m², m², rad; against
  the test pose, which meets the request) and grounding ``grounding_mm_{p50,p95,max,min}``
  over the requests with no effector on a foot joint (``grounding_requests`` of them), and
  ``grounding_change_mm_{p95,max}``: how far that height is from the test pose's (whose
  lowest foot joint stands a few centimetres above y = 0: the joints are not the soles).
* drag: ``jump_ratio_{p50,p95,max}``, ``step_mm_{p95,max}``,
  ``final_error_mm_{p95,max}`` (the dragged effector at each sequence's last step),
  ``pins_mm_max``, ``pins_deg_max`` (the pinned feet over every step).
* unreachable: ``pins_mm_{p95,max}``, ``pins_deg_{p95,max}`` (how far the other strict
  effectors — the pinned feet — moved off), ``target_mm_{p50,p95,max}`` (hand to its
  target), ``arm_extension_{p50,min}`` (hand-to-shoulder distance ÷ the arm's reach),
  ``aim_deg_{p50,p95}`` (angle at the shoulder between the hand and the target).
* look-around: ``focus_look_at_deg_{p50,p95,max}`` (the swept look-at), ``step_mm_{p95,max}``,
  ``pins_mm_max``, ``pins_deg_max``.
"""
from __future__ import annotations

from typing import Callable, Dict, List, Optional, Sequence

import numpy as np
import torch

from protores.effectors import LOOK_AT, POSITION, ROTATION, effector_errors
from protores.rotations import matrix_to_quaternion, quaternion_to_matrix
from protores.skeleton import Skeleton

from .eval_sets import EvalFile
from .metrics import pose_metric_samples, summarize
from .posing_metrics import NaturalnessReference, jump_ratios, lowest_joint_height, percentiles, step_displacements
from .scenario_maker import SCENARIO_KINDS, chain_length, foot_joints, limb_top

__all__ = ["is_scenario_file", "solve_scenario_file", "score_scenario_file", "reference_summary",
           "render_scenarios", "SCENARIO_TITLES"]

CHUNK = 256
SCENARIO_TITLES = {
    "sparse": "Sparse requests (one or two positions): grounding and the paper's metrics",
    "drag": "Drag (feet pinned; a hand or the head moved in steps, each solved from the last answer)",
    "unreachable": ("Unreachable hand (feet pinned; unreachable: the target at 1.5 × the arm's reach from the "
                    "shoulder; unreachable-far: beyond the whole body's reach from the pinned feet)"),
    "look_around": "Look-around (feet pinned; a head look-at swept 360°, each step from the last answer)",
}


def is_scenario_file(file: EvalFile) -> bool:
    return file.header.get("kind") in SCENARIO_KINDS


def solve_scenario_file(solve: Callable, file: EvalFile) -> Dict[str, torch.Tensor]:
    """Every row of ``file`` solved, in file order, as float64 tensors ``root (P, 3)``,
    ``local (P, J, 3, 3)``, ``global_rotations (P, J, 3, 3)``, ``global_positions (P, J, 3)``.

    ``solve(batch, current_pose)`` returns a :class:`protores_training.evaluate.SolvedPoses`
    (with ``local_quaternions``); ``current_pose`` is a :class:`protores.posing.CurrentPose`
    or ``None``.
    """
    from protores.posing import CurrentPose

    p = file.num_poses
    out: Dict[str, Optional[torch.Tensor]] = {"root": None, "local": None, "global_rotations": None,
                                              "global_positions": None}

    def store(rows, solved) -> None:
        values = {"root": solved.root_positions, "local": solved.local_rotations,
                  "global_rotations": solved.global_rotations, "global_positions": solved.global_positions}
        for key, value in values.items():
            if out[key] is None:
                out[key] = torch.zeros((p,) + tuple(value.shape[1:]), dtype=torch.float64)
            out[key][rows] = value.double()

    if not file.is_sequence:
        for start in range(0, p, CHUNK):
            rows = torch.arange(start, min(start + CHUNK, p))
            store(rows, solve(file.effectors.rows(rows), None))
        return out
    sequences = torch.from_numpy(file.sequence_ids)
    steps = torch.from_numpy(file.step_indices)
    # The editor's pose before each sequence's first step: the test pose it starts from.
    first: Dict[int, int] = {}
    for row in range(p):
        s = int(sequences[row])
        if s not in first or int(steps[row]) < int(steps[first[s]]):
            first[s] = row
    current_q = {s: torch.from_numpy(file.local_rotations[r]) for s, r in first.items()}
    current_root = {s: torch.from_numpy(file.root_positions[r]) for s, r in first.items()}
    for step in torch.unique(steps).tolist():
        rows = torch.nonzero(steps == step).flatten()
        rows = rows[torch.argsort(sequences[rows])]
        seq = sequences[rows].tolist()
        current = CurrentPose(torch.stack([current_q[s] for s in seq]).float(),
                              torch.stack([current_root[s] for s in seq]).float())
        solved = solve(file.effectors.rows(rows), current)
        store(rows, solved)
        quaternions = solved.local_quaternions
        if quaternions is None:
            quaternions = matrix_to_quaternion(solved.local_rotations.double())
        for k, s in enumerate(seq):
            current_q[s] = quaternions[k].float()
            current_root[s] = solved.root_positions[k].float()
    return out


def _previous_rows(file: EvalFile) -> torch.Tensor:
    """``(P,)`` long: the row of each row's previous step in its sequence, −1 for a
    sequence's first step."""
    previous = torch.full((file.num_poses,), -1, dtype=torch.long)
    last: Dict[int, int] = {}
    for row in np.lexsort((file.step_indices, file.sequence_ids)):
        s = int(file.sequence_ids[row])
        if s in last:
            previous[row] = last[s]
        last[s] = int(row)
    return previous


def _previous_positions(file: EvalFile, positions: torch.Tensor) -> torch.Tensor:
    """``(P, J, 3)``: for each row of a sequence file, the pose before its step (the
    previous step's answer; the ground truth before a sequence's first step)."""
    previous = torch.from_numpy(file.global_positions).double().clone()
    rows = _previous_rows(file)
    later = rows >= 0
    previous[later] = positions[rows[later]]
    return previous


def _previous_targets(file: EvalFile) -> torch.Tensor:
    """``(P, 3)``: the focus effector's target before each step (its joint in the ground
    truth before a sequence's first step)."""
    e = file.effectors
    all_rows = torch.arange(file.num_poses)
    focus = torch.from_numpy(file.focus_effector)
    targets = e.data[all_rows, focus, :3].double()
    previous = torch.from_numpy(file.global_positions).double()[all_rows, e.joint_ids[all_rows, focus]].clone()
    rows = _previous_rows(file)
    later = rows >= 0
    previous[later] = targets[rows[later]]
    return previous


def _naturalness(reference: Optional[NaturalnessReference], skeleton: Skeleton, local, positions, root) -> Dict:
    if reference is None:
        return {}
    angles, distances = reference.score(local, positions, root)
    per_joint = np.percentile(np.degrees(angles.numpy()), 95, axis=0)
    worst = int(np.argmax(per_joint))
    out = {"naturalness_rotation_deg_p95": float(np.percentile(np.degrees(angles.numpy()), 95)),
           "naturalness_worst_joint": skeleton.names[worst],
           "naturalness_worst_joint_deg_p95": float(per_joint[worst])}
    out.update(percentiles(distances.numpy(), "naturalness_pose_mm", 1000.0, ("p50", "p95")))
    return out


def score_scenario_file(solve: Callable, file: EvalFile, skeleton: Skeleton,
                        reference: Optional[NaturalnessReference] = None) -> Dict:
    """Solve ``file`` (:func:`solve_scenario_file`) and reduce it to its summary dict
    (keys in the module docstring)."""
    solved = solve_scenario_file(solve, file)
    kind = file.header["kind"]
    e = file.effectors
    rows = torch.arange(file.num_poses)
    positions, rotations = solved["global_positions"], solved["global_rotations"]
    errors = effector_errors(rotations, positions, e)  # (P, N) metres / radians, NaN padding
    strict = (e.weights > 0) & (e.tolerances == 0)
    focus_mask = torch.zeros_like(strict)
    if file.focus_effector is not None:
        focus = torch.from_numpy(file.focus_effector)
        has = focus >= 0
        focus_mask[rows[has], focus[has]] = True
    reachable = strict & ~focus_mask if kind == "unreachable" else strict
    pins = strict & ~focus_mask

    def errs(mask, kind_id) -> np.ndarray:
        return errors[mask & (e.types == kind_id)].numpy()

    out: Dict = {"num_requests": file.num_poses}
    if file.is_sequence:
        out["num_sequences"] = int(np.unique(file.sequence_ids).size)
    out.update(percentiles(errs(reachable, POSITION), "position_mm", 1000.0, ("mean", "p95", "max")))
    out.update(percentiles(np.degrees(errs(reachable, ROTATION)), "rotation_deg", 1.0, ("p95", "max")))
    out.update(percentiles(np.degrees(errs(reachable, LOOK_AT)), "look_at_deg", 1.0, ("p95", "max")))

    constrained = torch.zeros(file.num_poses, skeleton.num_joints, dtype=torch.bool)
    for k in range(e.num_effectors):
        live = e.weights[:, k] > 0
        constrained[rows[live], e.joint_ids[live, k]] = True

    if kind == "sparse":
        truth_local = quaternion_to_matrix(torch.from_numpy(file.local_rotations).double())
        paper = summarize(pose_metric_samples(e, solved["root"], solved["local"], rotations, positions,
                                              torch.from_numpy(file.root_positions).double(), truth_local,
                                              torch.from_numpy(file.global_positions).double()))
        out.update({k: paper[k] for k in ("root_mse", "fk_mse", "local_geodesic")})
        feet = foot_joints(skeleton)
        free_feet = ~constrained[:, feet].any(dim=1)
        heights = lowest_joint_height(positions[free_feet], feet)
        out["grounding_requests"] = int(free_feet.sum())
        out.update(percentiles(heights.numpy(), "grounding_mm", 1000.0, ("p50", "p95", "max", "min")))
        truth = lowest_joint_height(torch.from_numpy(file.global_positions[free_feet.numpy()]), feet)
        out.update(percentiles((heights - truth).abs().numpy(), "grounding_change_mm", 1000.0, ("p95", "max")))
    elif kind in ("drag", "look_around"):
        previous = _previous_positions(file, positions)
        moved = step_displacements(previous, positions, ~constrained)
        out.update(percentiles(moved.numpy(), "step_mm", 1000.0, ("p95", "max")))
        out.update(percentiles(errs(pins, POSITION), "pins_mm", 1000.0, ("max",)))
        out.update(percentiles(np.degrees(errs(pins, ROTATION)), "pins_deg", 1.0, ("max",)))
        if kind == "drag":
            step_lengths = (e.data[rows, focus, :3].double() - _previous_targets(file)).norm(dim=-1)
            ratios = jump_ratios(previous, positions, ~constrained, step_lengths)
            out.update(percentiles(ratios.numpy(), "jump_ratio", 1.0, ("p50", "p95", "max")))
            last = {}
            for row in range(file.num_poses):
                s = int(file.sequence_ids[row])
                if s not in last or file.step_indices[row] > file.step_indices[last[s]]:
                    last[s] = row
            final = torch.tensor(sorted(last.values()))
            out.update(percentiles(errors[final, focus[final]].numpy(), "final_error_mm", 1000.0, ("p95", "max")))
        else:
            out.update(percentiles(np.degrees(errors[focus_mask].numpy()), "focus_look_at_deg", 1.0,
                                   ("p50", "p95", "max")))
    elif kind == "unreachable":
        out.update(percentiles(errs(pins, POSITION), "pins_mm", 1000.0, ("p95", "max")))
        out.update(percentiles(np.degrees(errs(pins, ROTATION)), "pins_deg", 1.0, ("p95", "max")))
        out.update(percentiles(errors[focus_mask].numpy(), "target_mm", 1000.0, ("p50", "p95", "max")))
        hands = e.joint_ids[rows, focus]
        tops = torch.tensor([limb_top(skeleton, int(h)) for h in hands])
        reach = torch.tensor([chain_length(skeleton, int(t), int(h)) for t, h in zip(tops, hands)], dtype=torch.float64)
        arm = positions[rows, hands] - positions[rows, tops]
        extension = arm.norm(dim=-1) / reach
        out.update(percentiles(extension.numpy(), "arm_extension", 1.0, ("p50", "min")))
        wanted = e.data[rows, focus, :3].double() - positions[rows, tops]
        aim = torch.atan2(torch.cross(arm, wanted, dim=-1).norm(dim=-1), (arm * wanted).sum(dim=-1))
        out.update(percentiles(np.degrees(aim.numpy()), "aim_deg", 1.0, ("p50", "p95")))
    out.update(_naturalness(reference, skeleton, solved["local"], positions, solved["root"]))
    return out


def reference_summary(files: Sequence[EvalFile], skeleton: Skeleton,
                      reference: Optional[NaturalnessReference] = None) -> Dict:
    """Grounding and naturalness of the ground-truth test poses themselves (the floor
    a solver is compared with), from the first non-sequence scenario file's poses."""
    file = next((f for f in files if is_scenario_file(f) and not f.is_sequence), None)
    if file is None:
        return {}
    local = quaternion_to_matrix(torch.from_numpy(file.local_rotations).double())
    positions = torch.from_numpy(file.global_positions).double()
    root = torch.from_numpy(file.root_positions).double()
    out = {"poses_from": file.name, "num_poses": file.num_poses}
    out.update(percentiles(lowest_joint_height(positions, foot_joints(skeleton)).numpy(), "grounding_mm", 1000.0,
                           ("p50", "p95", "max", "min")))
    out.update(_naturalness(reference, skeleton, local, positions, root))
    return out


# ---------------------------------------------------------------- rendering
def _f(value, digits: int = 1) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _g(value, scale: float = 1.0) -> str:
    return "—" if value is None else f"{value * scale:.3g}"


def render_scenarios(results: Dict) -> List[str]:
    """Markdown lines for every dataset's scenario results (empty when there are none)."""
    lines: List[str] = []
    for d, entry in results["datasets"].items():
        methods = {label: m["scenarios"] for label, m in entry["methods"].items() if m.get("scenarios")}
        if not methods:
            continue
        files = list(dict.fromkeys(name for s in methods.values() for name in s))
        kinds = {name: next(s[name]["kind"] for s in methods.values() if name in s) for name in files}

        def table(title, header, cells, kind_names):
            chosen = [n for n in files if kinds[n] in kind_names]
            if not chosen:
                return
            lines.extend([f"### {d}: {title}", "", "| Method | File | " + " | ".join(header) + " |",
                          "|---|---|" + "---|" * len(header)])
            for label, s in methods.items():
                for name in chosen:
                    if name in s:
                        lines.append(f"| {label} | {name} | " + " | ".join(cells(s[name])) + " |")
            lines.append("")

        table("strict effectors (every reachable strict effector of every request)",
              ["requests", "position mm (mean)", "position mm (p95)", "position mm (max)", "rotation ° (p95)",
               "rotation ° (max)", "look-at ° (p95)", "look-at ° (max)"],
              lambda s: [str(s["num_requests"]), _f(s["position_mm_mean"], 2), _f(s["position_mm_p95"], 2),
                         _f(s["position_mm_max"], 2), _f(s["rotation_deg_p95"], 2), _f(s["rotation_deg_max"], 2),
                         _f(s["look_at_deg_p95"], 2), _f(s["look_at_deg_max"], 2)],
              SCENARIO_KINDS)
        table(SCENARIO_TITLES["sparse"],
              ["L_gpd ×10⁻³", "L_ikd ×10⁻³", "L_loc-geo", "lowest foot mm (p50)", "(p95)", "(max)", "(min)",
               "vs test pose mm (p95)", "(max)", "requests scored"],
              lambda s: [_g(s["root_mse"], 1e3), _g(s["fk_mse"], 1e3), _f(s["local_geodesic"], 3),
                         _f(s["grounding_mm_p50"]), _f(s["grounding_mm_p95"]), _f(s["grounding_mm_max"]),
                         _f(s["grounding_mm_min"]), _f(s["grounding_change_mm_p95"]),
                         _f(s["grounding_change_mm_max"]), str(s["grounding_requests"])],
              ("sparse",))
        table(SCENARIO_TITLES["drag"],
              ["jump ratio (p50)", "(p95)", "(max)", "step mm (p95)", "(max)", "final error mm (p95)", "(max)",
               "pins mm (max)", "pins ° (max)"],
              lambda s: [_f(s["jump_ratio_p50"], 2), _f(s["jump_ratio_p95"], 2), _f(s["jump_ratio_max"], 2),
                         _f(s["step_mm_p95"]), _f(s["step_mm_max"]), _f(s["final_error_mm_p95"], 2),
                         _f(s["final_error_mm_max"], 2), _f(s["pins_mm_max"], 2), _f(s["pins_deg_max"], 2)],
              ("drag",))
        table(SCENARIO_TITLES["unreachable"],
              ["pins mm (p95)", "(max)", "pins ° (p95)", "(max)", "hand to target mm (p50)", "(p95)", "(max)",
               "arm extension (p50)", "(min)", "aim ° (p50)", "(p95)"],
              lambda s: [_f(s["pins_mm_p95"], 2), _f(s["pins_mm_max"], 2), _f(s["pins_deg_p95"], 2),
                         _f(s["pins_deg_max"], 2), _f(s["target_mm_p50"]), _f(s["target_mm_p95"]),
                         _f(s["target_mm_max"]), _f(s["arm_extension_p50"], 3), _f(s["arm_extension_min"], 3),
                         _f(s["aim_deg_p50"]), _f(s["aim_deg_p95"])],
              ("unreachable",))
        table(SCENARIO_TITLES["look_around"],
              ["look-at ° (p50)", "(p95)", "(max)", "step mm (p95)", "(max)", "pins mm (max)", "pins ° (max)"],
              lambda s: [_f(s["focus_look_at_deg_p50"], 2), _f(s["focus_look_at_deg_p95"], 2),
                         _f(s["focus_look_at_deg_max"], 2), _f(s["step_mm_p95"]), _f(s["step_mm_max"]),
                         _f(s["pins_mm_max"], 2), _f(s["pins_deg_max"], 2)],
              ("look_around",))
        reference = entry.get("scenario_reference") or {}
        natural = [n for n in files if any(s.get(n, {}).get("naturalness_rotation_deg_p95") is not None
                                           for s in methods.values())]
        if natural:
            lines.extend([f"### {d}: naturalness (nearest pose of the training split, headings removed)", "",
                          "| Method | File | local rotation ° (p95) | worst joint | its ° (p95) | pose mm (p50) | pose mm (p95) |",
                          "|---|---|---|---|---|---|---|"])
            if reference.get("naturalness_rotation_deg_p95") is not None:
                r = reference
                lines.append(f"| test poses (ground truth) | {r['poses_from']} poses | {_f(r['naturalness_rotation_deg_p95'], 2)} | "
                             f"{r['naturalness_worst_joint']} | {_f(r['naturalness_worst_joint_deg_p95'], 2)} | "
                             f"{_f(r['naturalness_pose_mm_p50'])} | {_f(r['naturalness_pose_mm_p95'])} |")
            for label, s in methods.items():
                for name in natural:
                    if name in s:
                        x = s[name]
                        lines.append(f"| {label} | {name} | {_f(x['naturalness_rotation_deg_p95'], 2)} | "
                                     f"{x['naturalness_worst_joint']} | {_f(x['naturalness_worst_joint_deg_p95'], 2)} | "
                                     f"{_f(x['naturalness_pose_mm_p50'])} | {_f(x['naturalness_pose_mm_p95'])} |")
            lines.append("")
        if reference:
            lines.append(f"Test poses themselves ({reference['poses_from']}'s {reference['num_poses']}): lowest foot joint "
                         f"{_f(reference['grounding_mm_p50'])} / {_f(reference['grounding_mm_p95'])} / "
                         f"{_f(reference['grounding_mm_max'])} mm above the floor (p50 / p95 / max; min "
                         f"{_f(reference['grounding_mm_min'])}).")
        if entry.get("naturalness_reference"):
            lines.append(f"Naturalness reference: {entry['naturalness_reference']}.")
        else:
            lines.append("Naturalness: not measured (give --data with the dataset the eval set came from).")
        lines.append("")
    if lines:
        lines.append("Scenario metrics (docs/evaluation.md, 'Editing scenarios'): strict errors over the reachable "
                     "strict effectors (the unreachable hand is scored apart); lowest foot = height of the lowest "
                     "foot joint (ankle or toe) above the floor y = 0 in requests with no foot effector (vs test pose: "
                     "|that height − the test pose's|); jump ratio = "
                     "per step, the largest move of a joint no effector is on ÷ the dragged target's step; pins = "
                     "the pinned feet's position (mm) and rotation (°) errors; arm extension = hand-to-shoulder "
                     "distance ÷ the arm's reach; aim = angle at the shoulder between hand and target; naturalness = geodesic angle of each solved local rotation to the "
                     "nearest of that joint in the training split, and the root-relative RMS joint distance to the "
                     "nearest training pose.")
        lines.append("")
    return lines
