"""M-Track's milestone checker (WordNet grounding, IoU matching, checklists) and tracker modes."""

from __future__ import annotations

from stages.track.milestones import INTERACTION, NAVIGATION, Segment, Target, plan_targets, segments
from stages.track.params import TrackParams
from stages.track.tracker import MODES, Choice, Tracker

__all__ = ["INTERACTION", "MODES", "NAVIGATION", "Choice", "Segment", "Target", "TrackParams", "Tracker",
           "plan_targets", "segments"]
