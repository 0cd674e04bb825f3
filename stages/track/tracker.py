"""The tracker: what the agent is fed, which of its candidates runs, and when to move on.

Under a proactive mode (stages.track.modes) the tracker walks the agent's top-N candidates
until an interaction matches the segment's targets or a non-interaction comes up, else takes the
agent's top navigation action. The tracker sees instructions, detections and the agent's ranked
candidates only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from stages.actions import STOP, is_interaction
from stages.agents.protocol import Candidate, Instruction
from stages.detect.detection import Detection
from stages.track.checker import MilestoneChecker
from stages.track.milestones import Segment
from stages.track.modes import MODES, proactive, tracks


@dataclass
class Choice:
    """The candidate the tracker lets run, its rank (None: fallback) and what it rejected."""

    candidate: Candidate
    rank: int | None
    rejected: list[str] = field(default_factory=list)


class Tracker:
    """Feeds one segment at a time and advances when the checker says its milestone is reached."""

    def __init__(self, mode: str, checker: MilestoneChecker | None, segments: Sequence[Segment],
                 goal: str, sentences: Sequence[str], top_n: int = 5):
        if mode not in MODES:
            raise ValueError(f"unknown tracker '{mode}' (known: {', '.join(MODES)})")
        if tracks(mode) and checker is None:
            raise ValueError(f"tracker '{mode}' needs a milestone checker")
        self.mode = mode
        self.checker = checker
        self.segments = list(segments)
        self.goal = goal
        self.sentences = tuple(sentences)
        self.top_n = top_n
        self.index = 0  # current segment
        self.completed = 0  # segments reached
        if self.checker is not None and self.segments:
            self.checker.start(self.segments[0])

    @property
    def tracking(self) -> bool:
        return tracks(self.mode)

    @property
    def proactive(self) -> bool:
        return proactive(self.mode)

    @property
    def segment(self) -> Segment | None:
        return self.segments[self.index] if self.segments else None

    def instruction(self) -> Instruction:
        if not self.tracking or self.segment is None:
            return Instruction(self.goal, self.sentences)
        return Instruction(self.goal, tuple(self.sentences[i] for i in self.segment.steps if i < len(self.sentences)))

    def milestone(self) -> str:
        seg = self.segment
        if not self.tracking or seg is None:
            return ""
        return f"{self.index}:{seg.describe()}"

    def choose(self, candidates: Sequence[Candidate], detections: Sequence[Detection]) -> Choice:
        """Which candidate runs. Without proactive checking: the top one."""
        if not candidates:
            raise ValueError("the agent proposed no candidate")
        if not self.proactive or self.checker is None:
            return Choice(candidates[0], 0)
        rejected: list[str] = []
        for rank, c in enumerate(candidates[: self.top_n]):
            if not is_interaction(c.action):
                return Choice(c, rank, rejected)
            if self.checker.interaction_allowed(c.mask, detections):
                return Choice(c, rank, rejected)
            rejected.append(f"{rank}:{c.action}")
        for rank, c in enumerate(candidates):
            if not is_interaction(c.action) and c.action != STOP:
                return Choice(c, rank, rejected)
        # The agent offered no navigation action at all: run its top candidate regardless.
        return Choice(candidates[0], 0, rejected)

    def after(self, candidate: Candidate, success: bool, before: Sequence[Detection],
              after: Sequence[Detection]) -> str:
        """Check the milestone after an action; returns the verdict: "reached" (moved on to the next
        segment), "reached last" (the last segment's milestone), "pending <checked>/<targets>", "done"
        (every segment was already reached) or "" (nothing is tracked)."""
        if not self.tracking or self.checker is None or self.segment is None:
            return ""
        if self.completed >= len(self.segments):
            return "done"
        reached = self.checker.update(candidate.action, candidate.mask, success, before, after,
                                      is_interaction(candidate.action))
        if not reached:
            return f"pending {self.checker.status()}"
        self.completed = max(self.completed, self.index + 1)
        if self.index + 1 < len(self.segments):
            self.index += 1
            self.checker.start(self.segments[self.index])
            return "reached"
        return "reached last"
