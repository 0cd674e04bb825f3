"""What each tracker mode implies, asked of one definition."""

from __future__ import annotations

import pytest

from stages.track.modes import MODES, checks, proactive, reads_state, tracks, uses_builder
from stages.track.tracker import Tracker


def test_each_mode_implies_the_paper_s_components():
    assert MODES == ("none", "binary", "passive", "proactive", "gt")
    assert [m for m in MODES if tracks(m)] == ["binary", "passive", "proactive", "gt"]
    assert [m for m in MODES if checks(m)] == ["passive", "proactive", "gt"]
    assert [m for m in MODES if reads_state(m)] == ["binary"]
    assert [m for m in MODES if uses_builder(m)] == ["passive", "proactive"]
    assert [m for m in MODES if proactive(m)] == ["proactive", "gt"]


@pytest.mark.parametrize("mode", MODES)
def test_tracker_properties_follow_the_predicates(mode):
    t = Tracker(mode, object() if checks(mode) else None, [], "goal", ["a"])
    assert (t.tracking, t.proactive) == (tracks(mode), proactive(mode))

