"""Typed parameters of the report stage (section ``report`` of params.yaml)."""

from __future__ import annotations

from dataclasses import dataclass, field

from stages.params import AT_LEAST_1, NON_NEGATIVE, POSITIVE, Range, check_ranges


def _default_aliases() -> dict[str, list[str]]:
    # Substrings of the perturbed agent's injected-failure labels, per error category; matched
    # case-insensitively so that "moved_on_early", "move-on" and "MovedOn" all land in one place.
    return {
        "collision": ["collision", "collide", "obstacle", "bump", "stuck", "walk_into", "wall"],
        "other_object": ["other_object", "wrong_object", "wrong", "similar", "other"],
        "wander": ["wander", "loop", "repeat"],
        "next_subtask": ["next_subtask", "next", "moved_on", "move_on", "moveon", "skip", "early"],
    }


@dataclass
class ErrorParams:
    """Thresholds of the first-fatal-error classifier (see stages/report/fatal.py)."""

    # ALFRED's interaction distance: within it (or target_reachable) the agent "got within reach".
    reach_distance: float = 1.5
    # This many consecutive failed MoveAhead steps mean the agent is stuck against an obstacle.
    collision_run: int = 3
    # A loop is a block of 1..wander_max_period actions repeated wander_repeats times that brings
    # the agent back to the same pose each time.
    wander_max_period: int = 8
    wander_repeats: int = 3
    # Heading for the next subtask: the next target's distance falls by at least approach_m within
    # approach_window steps, and by approach_margin more than the current target's distance does.
    approach_m: float = 1.0
    approach_margin: float = 0.5
    approach_window: int = 40


ERROR_RANGES = {"reach_distance": POSITIVE, "approach_m": POSITIVE, "approach_margin": NON_NEGATIVE}


@dataclass
class PairedParams:
    """The paired bootstrap of `mtrack report compare` (per-episode differences between two runs)."""

    bootstrap: int = 2000
    confidence: float = 0.95
    seed: int = 0

    def __post_init__(self) -> None:
        check_ranges(self, {"bootstrap": AT_LEAST_1, "confidence": Range(0, 1, open_lo=True, open_hi=True)})


@dataclass
class ReportParams:
    """Everything the report tables need besides their inputs."""

    errors: ErrorParams = field(default_factory=ErrorParams)
    injected_aliases: dict[str, list[str]] = field(default_factory=_default_aliases)
    paired: PairedParams = field(default_factory=PairedParams)
    # Scores are shown as percentages with this many decimals (the paper uses 2).
    decimals: int = 2
    dpi: int = 110

    def __post_init__(self) -> None:
        check_ranges(self.errors, ERROR_RANGES)
        check_ranges(self, {"decimals": Range(0, 10), "dpi": Range(10, 1200)})
        if self.errors.collision_run < 2:
            raise ValueError("errors.collision_run must be at least 2")
        if self.errors.wander_repeats < 2 or self.errors.wander_max_period < 1:
            raise ValueError("errors.wander_repeats must be >= 2 and errors.wander_max_period >= 1")
        if self.errors.approach_window < 1:
            raise ValueError("errors.approach_window must be at least 1")
        bad = sorted(set(self.injected_aliases) - {"collision", "other_object", "wander", "next_subtask"})
        if bad:
            raise ValueError(f"injected_aliases: unknown categor(ies) {', '.join(bad)}")
