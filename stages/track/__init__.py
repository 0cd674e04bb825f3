"""M-Track's milestone checker (WordNet grounding, IoU matching, checklists) and tracker modes.

The modes, params and milestones import light (the report reads the modes); ``Tracker`` and
``Choice`` load the checker, and with it the detection records, on first use.
"""

from __future__ import annotations

from typing import Any

from stages.track.milestones import INTERACTION, NAVIGATION, Segment, Target, plan_targets, segments
from stages.track.modes import MODES, checks, proactive, reads_state, tracks, uses_builder
from stages.track.params import TrackParams

__all__ = ["INTERACTION", "MODES", "NAVIGATION", "Choice", "Segment", "Target", "TrackParams", "Tracker",
           "checks", "plan_targets", "proactive", "reads_state", "segments", "tracks", "uses_builder"]


def __getattr__(name: str) -> Any:
    if name in ("Choice", "Tracker"):
        from stages.track import tracker

        return getattr(tracker, name)
    raise AttributeError(f"module 'stages.track' has no attribute {name!r}")
