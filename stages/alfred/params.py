"""Parameters of the prepare stage (``prepare:`` in params.yaml)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class PrepareParams:
    """How ``mtrack prepare`` reads an ALFRED root."""

    splits: list[str] = field(default_factory=lambda: ["train", "valid_seen", "valid_unseen"])
    # An annotation with fewer step sentences than the plan has subgoals: "error" stops the
    # stage naming the file; "warn" keeps it (its steps table has the sentences it has) and reports it.
    short_annotations: str = "error"
    # Go on past trajectories that fail to parse, and report how many and which.
    skip_invalid: bool = False

    def __post_init__(self) -> None:
        if self.short_annotations not in ("error", "warn"):
            raise ValueError(f"short_annotations must be 'error' or 'warn', got {self.short_annotations!r}")
