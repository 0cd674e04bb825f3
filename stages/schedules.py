"""Learning-rate schedules, one definition for every trainer: a factor of each base rate per step.

A linear warm-up, then ``constant``, ``linear`` (down to ``floor``) or ``cosine`` (down to
``floor``). Progress is the larger of steps done over the step budget and, when a time limit is
set, time spent over that limit, so a run cut short by a wall-clock budget still ends annealed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

SCHEDULES = ("constant", "linear", "cosine")


def lr_factor(schedule: str, step: int, total: int, warmup: int = 0, floor: float = 0.0,
              progress: float = 0.0) -> float:
    """The learning rate of optimizer step ``step`` (0-based) as a fraction of the base rate.

    ``progress``: the share of a time budget already spent (0 without one).
    """
    if schedule not in SCHEDULES:
        raise ValueError(f"unknown learning-rate schedule {schedule!r} (known: {', '.join(SCHEDULES)})")
    if step < warmup:
        return (step + 1) / warmup
    frac = min(1.0, max((step - warmup) / max(1, total - warmup), progress))
    if schedule == "linear":
        return floor + (1 - floor) * (1 - frac)
    if schedule == "cosine":
        return floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * frac))
    return 1.0


class Schedule:
    """Sets every optimizer group's rate to its base rate times :func:`lr_factor` before a step."""

    def __init__(self, optimizer: Any, schedule: str, total: int, warmup: int = 0, floor: float = 0.0,
                 time_limit_s: float = 0.0, base: Sequence[float] | None = None) -> None:
        self.optimizer = optimizer
        # A resumed optimizer holds scaled rates: callers resuming one pass the configured base.
        self.base = list(base) if base is not None else [g["lr"] for g in optimizer.param_groups]
        if len(self.base) != len(optimizer.param_groups):
            raise ValueError(f"{len(self.base)} base rates for {len(optimizer.param_groups)} parameter groups")
        self.schedule, self.total, self.warmup, self.floor = schedule, total, warmup, floor
        self.time_limit_s = time_limit_s
        self.factor = 0.0
        self.update(0, 0.0)

    def update(self, step: int, elapsed_s: float = 0.0) -> float:
        """Set the rates for optimizer step ``step`` (0-based); returns the factor applied."""
        progress = elapsed_s / self.time_limit_s if self.time_limit_s > 0 else 0.0
        f = lr_factor(self.schedule, step, self.total, self.warmup, self.floor, progress)
        for g, b in zip(self.optimizer.param_groups, self.base, strict=True):
            g["lr"] = b * f
        self.factor = f
        return f

    @property
    def lr(self) -> float:
        return self.optimizer.param_groups[0]["lr"]
