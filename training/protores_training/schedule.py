"""Learning-rate schedules for ``protores train``.

A schedule is a pure function of the step number (1-based, the step about to be taken)
and of settings recorded in the run, so a resumed run takes exactly the learning rate an
uninterrupted one would have, and a long run needs no hand in the middle.

* ``constant`` — ``peak`` at every step (after the warm-up, if any);
* ``cosine`` — a linear warm-up from ``peak / warmup_steps`` to ``peak`` over
  ``warmup_steps``, then half a cosine from ``peak`` down to ``final_ratio * peak`` at
  ``total_steps`` (the run's ``--steps``).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Dict

from protores.errors import ProtoresError

__all__ = ["LearningRateSchedule", "SCHEDULES"]

SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True)
class LearningRateSchedule:
    """The learning rate of each step of a run of ``total_steps`` steps."""

    kind: str = "constant"
    peak: float = 2e-4
    total_steps: int = 1
    warmup_steps: int = 0
    final_ratio: float = 0.02

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULES:
            raise ProtoresError(f"--schedule must be one of {', '.join(SCHEDULES)}, got {self.kind!r}")
        if not self.peak > 0:
            raise ProtoresError(f"--lr must be > 0, got {self.peak}")
        if self.total_steps < 1:
            raise ProtoresError(f"--steps must be >= 1, got {self.total_steps}")
        if not 0 <= self.warmup_steps < self.total_steps:
            raise ProtoresError(f"--warmup-steps must be 0..--steps - 1 ({self.total_steps - 1}), "
                                f"got {self.warmup_steps}")
        if not 0 <= self.final_ratio <= 1:
            raise ProtoresError(f"--final-lr-ratio must be in [0, 1], got {self.final_ratio}")

    def at(self, step: int) -> float:
        """The learning rate of ``step`` (1-based; steps past ``total_steps`` keep the last rate)."""
        step = max(1, min(step, self.total_steps))
        if step <= self.warmup_steps:
            return self.peak * step / self.warmup_steps
        if self.kind == "constant":
            return self.peak
        span = self.total_steps - self.warmup_steps
        progress = (step - self.warmup_steps) / span  # (0, 1]
        floor = self.final_ratio * self.peak
        return floor + (self.peak - floor) * 0.5 * (1.0 + math.cos(math.pi * progress))

    def to_dict(self) -> Dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: Dict) -> "LearningRateSchedule":
        return cls(kind=str(values["kind"]), peak=float(values["peak"]), total_steps=int(values["total_steps"]),
                   warmup_steps=int(values.get("warmup_steps", 0)),
                   final_ratio=float(values.get("final_ratio", 0.02)))
