"""The validation curve of a training run, drawn from its ``log.jsonl`` as a PNG."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import List, Tuple

__all__ = ["read_validation_curve", "write_validation_plot"]


def read_validation_curve(log_path: Path) -> Tuple[List[int], List[float], List[int], List[float]]:
    """``(val_steps, val_fk_mse, lr_steps, lr)`` from a run's log (lines it cannot read are skipped)."""
    val_steps: List[int] = []
    val_fk: List[float] = []
    lr_steps: List[int] = []
    lrs: List[float] = []
    with open(log_path) as handle:
        for line in handle:
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by an interruption
            if "val" in record and "fk_mse" in record["val"]:
                val_steps.append(int(record["step"]))
                val_fk.append(float(record["val"]["fk_mse"]))
            elif "lr" in record:
                lr_steps.append(int(record["step"]))
                lrs.append(float(record["lr"]))
    return val_steps, val_fk, lr_steps, lrs


def write_validation_plot(log_path: Path, png_path: Path) -> bool:
    """Draw the validation FK error (log scale) and the learning rate against the step.

    Returns False, drawing nothing, where matplotlib is not installed (the runtime stack)
    or the log holds no validation yet. The file is replaced atomically, so a viewer never
    reads half a PNG.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    val_steps, val_fk, lr_steps, lrs = read_validation_curve(log_path)
    if not val_steps:
        return False
    figure, axis = plt.subplots(figsize=(7, 4), dpi=100)
    axis.plot(val_steps, val_fk, marker="o", markersize=2, color="tab:blue", label="validation FK MSE")
    axis.set_yscale("log")
    axis.set_xlabel("step")
    axis.set_ylabel("validation FK position MSE (m²)", color="tab:blue")
    axis.grid(True, which="both", alpha=0.3)
    axis.set_title(f"{Path(log_path).parent.name}: best {min(val_fk):.3e} m² at step "
                   f"{val_steps[val_fk.index(min(val_fk))]}")
    if lrs:
        rate_axis = axis.twinx()
        rate_axis.plot(lr_steps, lrs, color="tab:orange", linewidth=1)
        rate_axis.set_ylabel("learning rate", color="tab:orange")
    figure.tight_layout()
    tmp = Path(png_path).with_name(Path(png_path).name + ".tmp")
    figure.savefig(tmp, format="png")
    plt.close(figure)
    os.replace(tmp, png_path)
    return True
