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
from stages.track.milestones import NAVIGATION, Segment
from stages.track.modes import MODES, checks, proactive, tracks


@dataclass
class Choice:
    """The candidate the tracker lets run, its rank among the agent's candidates and what it rejected.

    ``fell_back``: the tracker rejected interaction candidates and ran something the check did
    not pass (a navigation action, or the agent's top candidate when it offered no navigation).
    """

    candidate: Candidate
    rank: int | None
    rejected: list[str] = field(default_factory=list)
    fell_back: bool = False


class Tracker:
    """Feeds one segment at a time and advances when the checker says its milestone is reached.

    With ``skip_after_fails`` > 0 it also gives up on a segment, as the paper's supplement does
    ("skip the milestone if the checking fails 15 consecutive times"). A step's check fails when
    the tracker rejected interactions and fell back, when a successful interaction leaves the
    segment unreached, or when an interaction runs while a navigation-only milestone is unreached;
    a step that ticks one of the segment's targets resets the count.

    With ``settle_interactions`` a segment that an interaction completes (all but the last) stays
    fed, its verdict "pending settling", while the agent's interactions succeed; its next
    non-interaction action or failed interaction moves on. Proactive checking rejects nothing
    meanwhile (the segment's targets are all checked).
    """

    def __init__(self, mode: str, checker: MilestoneChecker | None, segments: Sequence[Segment],
                 goal: str, sentences: Sequence[str], top_n: int = 5, skip_after_fails: int = 0,
                 settle_interactions: bool = False):
        if mode not in MODES:
            raise ValueError(f"unknown tracker '{mode}' (known: {', '.join(MODES)})")
        if checks(mode) and checker is None:
            raise ValueError(f"tracker '{mode}' needs a milestone checker")
        if skip_after_fails < 0:
            raise ValueError(f"skip_after_fails must be 0 (never) or more, got {skip_after_fails}")
        self.mode = mode
        self.checker = checker
        self.segments = list(segments)
        self.goal = goal
        self.sentences = tuple(sentences)
        self.top_n = top_n
        self.skip_after_fails = skip_after_fails
        self.settle_interactions = settle_interactions
        self.settling = False  # the current segment is complete; waiting for a non-interaction action
        self.index = 0  # current segment
        self.reached: list[int] = []  # segments whose milestone was reached
        self.skipped: list[int] = []  # segments given up after skip_after_fails failed checks
        self.fails = 0  # consecutive failed checks on the current segment
        self.finished = False  # the last segment was reached or skipped: nothing left to check
        self._fell_back = False  # this step's choice rejected interactions and fell back
        if self.checker is not None and self.segments:
            self.checker.start(self.segments[0])

    @property
    def tracking(self) -> bool:
        return tracks(self.mode)

    @property
    def proactive(self) -> bool:
        return proactive(self.mode)

    @property
    def completed(self) -> int:
        """Segments whose milestone was reached (a skipped segment is not)."""
        return len(self.reached)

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
        self._fell_back = False
        if not self.proactive or self.checker is None or self.settling:
            return Choice(candidates[0], 0)
        rejected: list[str] = []
        for rank, c in enumerate(candidates[: self.top_n]):
            if not is_interaction(c.action):
                return self._fallback(c, rank, rejected)
            if self.checker.interaction_allowed(c.mask, detections):
                return Choice(c, rank, rejected)
            rejected.append(f"{rank}:{c.action}")
        for rank, c in enumerate(candidates):
            if not is_interaction(c.action) and c.action != STOP:
                return self._fallback(c, rank, rejected)
        # The agent offered no navigation action at all: run its top candidate regardless.
        return self._fallback(candidates[0], 0, rejected)

    def _fallback(self, candidate: Candidate, rank: int, rejected: list[str]) -> Choice:
        self._fell_back = bool(rejected)
        return Choice(candidate, rank, rejected, fell_back=self._fell_back)

    def after(self, candidate: Candidate, success: bool, before: Sequence[Detection],
              after: Sequence[Detection]) -> str:
        """Check the milestone after an action; returns the verdict: "reached" (moved on to the next
        segment), "reached last" (the last segment's milestone), "skipped" / "skipped last" (gave
        the segment up after ``skip_after_fails`` failed checks), "pending <checked>/<targets>",
        "done" (the last segment was already reached or skipped) or "" (nothing is tracked)."""
        if not self.tracking or self.checker is None or self.segment is None:
            return ""
        fell_back, self._fell_back = self._fell_back, False
        if self.finished:
            return "done"
        interaction = is_interaction(candidate.action)
        if self.settling:
            if interaction and success:
                return "pending settling"
            self.reached.append(self.index)
            return self._next("reached")
        ticked_before = self.checker.checked()
        if self.checker.update(candidate.action, candidate.mask, success, before, after, interaction):
            if interaction and self.settle_interactions and self.index + 1 < len(self.segments):
                self.settling = True
                return "pending settling"
            self.reached.append(self.index)
            return self._next("reached")
        if self.checker.checked() > ticked_before:
            self.fails = 0
        elif self._failed_check(fell_back, interaction, success):
            self.fails += 1
            if self.skip_after_fails and self.fails >= self.skip_after_fails:
                self.skipped.append(self.index)
                return self._next("skipped")
        return f"pending {self.checker.status()}"

    def _failed_check(self, fell_back: bool, interaction: bool, success: bool) -> bool:
        """Did a step that neither reached the milestone nor ticked a target fail the check?"""
        if fell_back:
            return True
        if not interaction:
            return False
        return success or self.segment.kind == NAVIGATION

    def _next(self, verdict: str) -> str:
        """Move on to the next segment after ``verdict`` ("reached" or "skipped")."""
        self.fails = 0
        self.settling = False
        if self.index + 1 < len(self.segments):
            self.index += 1
            if self.checker is not None:
                self.checker.start(self.segments[self.index])
            return verdict
        self.finished = True
        return f"{verdict} last"
