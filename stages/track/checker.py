"""The milestone checker: has the agent reached the current segment's milestone?

A target is *grounded* in a frame when a detection judged reachable carries the label that best
matches the target (WordNet WUP above the threshold, or the exact label for plan milestones).
A navigation target is checked when it is grounded; an interaction target when a successful
interaction's mask overlaps a grounded instance with IoU >= the threshold. The segment is reached
once its checklist is complete (navigation: any or all of its targets, per params).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from stages.actions import STOP
from stages.detect.detection import Detection
from stages.track.grounding import Grounder
from stages.track.milestones import INTERACTION, NAVIGATION, Segment, Target
from stages.track.params import TrackParams


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two (H, W) boolean masks (0 when both are empty)."""
    inter = np.count_nonzero(a & b)
    if inter == 0:
        return 0.0
    return inter / np.count_nonzero(a | b)


@dataclass
class Checklist:
    """Which targets of the current segment have been checked."""

    segment: Segment
    checked: list[bool] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.checked:
            self.checked = [False] * len(self.segment.targets)


class MilestoneChecker:
    """Grounds targets in detections and keeps the checklist of the current segment."""

    def __init__(self, params: TrackParams, grounder: Grounder | None):
        self.params = params
        self.grounder = grounder
        self.checklist: Checklist | None = None
        self.moved = False  # a navigation action ran during the current segment

    # --- grounding ----------------------------------------------------------------------
    def usable(self, detections: Sequence[Detection]) -> list[Detection]:
        """Detections confident enough and judged reachable: the only ones the paper grounds to."""
        p = self.params
        return [d for d in detections if d.score >= p.min_score and d.reachable >= p.reachable_threshold]

    def ground_labels(self, target: Target, labels: Sequence[str]) -> set[str]:
        """The labels ``target`` grounds to among ``labels`` (ties for the best all count)."""
        if target.label is not None:
            return {target.label} if target.label in labels else set()
        if self.grounder is None:
            raise ValueError("builder milestones need a Grounder")
        return self.grounder.ground_all(target.phrase, labels)

    def grounded(self, target: Target, detections: Sequence[Detection]) -> list[Detection]:
        """The reachable detections that are the grounded instance(s) of ``target``."""
        usable = self.usable(detections)
        labels = self.ground_labels(target, sorted({d.label for d in usable}))
        return [d for d in usable if d.label in labels]

    def matches(self, mask: np.ndarray | None, target: Target, detections: Sequence[Detection]) -> bool:
        """Does an interaction mask pick the grounded instance of ``target`` (IoU >= threshold)?"""
        if mask is None:
            return False
        m = np.asarray(mask, dtype=bool)
        if not m.any():
            return False
        return any(mask_iou(m, d.mask) >= self.params.iou_threshold for d in self.grounded(target, detections))

    # --- the checklist ------------------------------------------------------------------
    def start(self, segment: Segment) -> None:
        self.checklist = Checklist(segment)
        self.moved = False

    @property
    def segment(self) -> Segment:
        assert self.checklist is not None, "start() a segment first"
        return self.checklist.segment

    def interaction_allowed(self, mask: np.ndarray | None, detections: Sequence[Detection]) -> bool:
        """Proactive test: does the mask match any interaction target of the segment?"""
        targets = [t for t in self.segment.targets if t.type == INTERACTION]
        if not targets:
            return True  # proactive checking only guards interaction milestones
        return any(self.matches(mask, t, detections) for t in targets)

    def update(self, action: str, mask: np.ndarray | None, success: bool,
               before: Sequence[Detection], after: Sequence[Detection], interaction: bool) -> bool:
        """Tick what this action achieved; True when the segment's milestone is now reached.

        ``before``: detections on the frame the agent acted on (its mask refers to it);
        ``after``: detections on the frame the action produced.
        """
        cl = self.checklist
        assert cl is not None, "start() a segment first"
        if not interaction and action != STOP:
            self.moved = True
        for i, t in enumerate(cl.segment.targets):
            if cl.checked[i]:
                continue
            if t.type == NAVIGATION:
                if self.moved or not self.params.nav_needs_move:
                    cl.checked[i] = bool(self.grounded(t, after))
            elif interaction and success and self.matches(mask, t, before):
                cl.checked[i] = True
        return self.reached()

    def reached(self) -> bool:
        cl = self.checklist
        assert cl is not None
        targets = cl.segment.targets
        if not targets:
            return False  # nothing to check: only the agent's Stop ends such a segment
        inter = [c for t, c in zip(targets, cl.checked, strict=True) if t.type == INTERACTION]
        nav = [c for t, c in zip(targets, cl.checked, strict=True) if t.type == NAVIGATION]
        nav_ok = (not nav) or (any(nav) if self.params.nav_require == "any" else all(nav))
        return all(inter) and nav_ok

    def checked(self) -> int:
        """How many of the current segment's targets are checked."""
        cl = self.checklist
        return sum(cl.checked) if cl is not None else 0

    def status(self) -> str:
        cl = self.checklist
        if cl is None:
            return ""
        return f"{sum(cl.checked)}/{len(cl.checked)}"
