"""Typed parameters of the milestone checker and tracker (params.yaml section ``track``)."""

from __future__ import annotations

from dataclasses import dataclass

from stages.params import AT_LEAST_1, NON_NEGATIVE, PROBABILITY, check_ranges


@dataclass
class TrackParams:
    """How targets are grounded and when a milestone counts as reached."""

    # Wu-Palmer similarity a detected class must reach to ground a target word.
    wup_threshold: float = 0.85
    # A detection counts as reachable when its reachability score is at least this.
    reachable_threshold: float = 0.5
    # Detections below this confidence are ignored.
    min_score: float = 0.3
    # The agent's interaction mask matches the grounded instance at this IoU (the paper: 0.5).
    iou_threshold: float = 0.5
    # Proactive checking walks the agent's top-N candidates (the paper: 5).
    top_n: int = 5
    # Navigation milestones with several targets: "any" one grounded and reachable, or "all".
    nav_require: str = "any"
    # A navigation milestone counts only once the agent has moved during it: a target already in
    # reach where the last subtask ended (the cabinet under the sink) does not skip the walk.
    nav_needs_move: bool = True
    # Give a segment up after this many consecutive failed checks (the paper's supplement: 15):
    # interactions rejected with a fallback, a successful interaction that leaves the segment
    # unreached, an interaction during an unreached navigation milestone. 0 = never.
    skip_after_fails: int = 15
    # Not in the paper: a segment whose milestone an interaction completes is left only at the agent's
    # next non-interaction action or failed interaction, so a step of several interactions is fed
    # until the agent is done (the builder's one target "sink" of a rinse step is checked by the
    # PutObject, before the faucet and the pickup). While it waits nothing is rejected.
    # false = move on at once (the paper).
    settle_interactions: bool = False
    # Tracker ``binary``: move on to the next sentence once the head's probability that the
    # current one is done reaches this.
    binary_threshold: float = 0.5

    def __post_init__(self) -> None:
        if self.nav_require not in ("any", "all"):
            raise ValueError(f"nav_require must be 'any' or 'all', got {self.nav_require!r}")
        check_ranges(self, RANGES)


RANGES = {"wup_threshold": PROBABILITY, "reachable_threshold": PROBABILITY, "min_score": PROBABILITY,
          "iou_threshold": PROBABILITY, "top_n": AT_LEAST_1, "skip_after_fails": NON_NEGATIVE,
          "binary_threshold": PROBABILITY}
