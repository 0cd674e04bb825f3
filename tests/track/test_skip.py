"""The supplement's rule: a milestone is skipped after skip_after_fails consecutive failed checks."""

from __future__ import annotations

import pytest

from stages.agents.protocol import Candidate
from stages.track.checker import MilestoneChecker
from stages.track.milestones import INTERACTION, NAVIGATION, Target, segments
from stages.track.params import TrackParams
from stages.track.tracker import Tracker
from tests.track.test_checker import FakeGrounder, box_mask, det

SENTENCES = ("Walk to the counter.", "Pick up the fork.", "Put it in the sink.")
STEPS = [[Target(NAVIGATION, "countertop")], [Target(INTERACTION, "fork")], [Target(INTERACTION, "sinkbasin")]]
FORK, SPONGE, SINK = box_mask(0, 0, 5, 5), box_mask(10, 10, 15, 15), box_mask(15, 0, 20, 5)
DETS = [det("Fork", FORK), det("DishSponge", SPONGE), det("SinkBasin", SINK), det("CounterTop", box_mask(0, 15, 20, 20))]
WRONG = [Candidate("PickupObject", SPONGE, 0.9), Candidate("RotateLeft", None, 0.1)]


def make(mode: str, skip: int, steps=STEPS) -> Tracker:
    checker = MilestoneChecker(TrackParams(), FakeGrounder())
    return Tracker(mode, checker, segments(steps), "Put a fork in the sink.", SENTENCES, skip_after_fails=skip)


def at_fork(mode: str, skip: int) -> Tracker:
    t = make(mode, skip)
    assert t.after(Candidate("MoveAhead"), True, [], DETS) == "reached"
    return t


def step(t: Tracker, candidates, success=True) -> str:
    c = t.choose(candidates, DETS).candidate
    return t.after(c, success, DETS, DETS)


def test_rejections_with_a_fallback_count_once_per_step_then_the_milestone_is_skipped():
    t = at_fork("proactive", skip=3)
    two_wrong = [Candidate("PickupObject", SPONGE), Candidate("OpenObject", SPONGE), Candidate("RotateLeft")]
    assert step(t, two_wrong).startswith("pending") and t.fails == 1  # two rejections, one failed check
    assert step(t, WRONG).startswith("pending") and t.fails == 2
    assert step(t, WRONG) == "skipped"
    assert t.instruction().steps == (SENTENCES[2],) and t.index == 2 and t.fails == 0
    assert t.skipped == [1] and t.reached == [0] and t.completed == 1  # a skipped segment is not reached


def test_a_rejection_that_finds_a_matching_interaction_is_no_failed_check():
    t = at_fork("proactive", skip=2)
    assert step(t, WRONG).startswith("pending") and t.fails == 1
    # The walk passes the sponge and takes the fork (which then fails to run): the check passed.
    ch = t.choose([Candidate("PickupObject", SPONGE), Candidate("PickupObject", FORK)], DETS)
    assert ch.rank == 1 and not ch.fell_back
    assert t.after(ch.candidate, False, DETS, DETS).startswith("pending") and t.fails == 1
    assert step(t, WRONG) == "skipped"


def test_successful_wrong_interactions_fail_and_navigation_neither_counts_nor_resets():
    t = at_fork("passive", skip=3)
    sponge = [Candidate("PickupObject", SPONGE)]
    step(t, sponge)
    step(t, sponge, success=False)  # an interaction that did not run checks nothing
    for _ in range(5):
        step(t, [Candidate("MoveAhead")])
    assert t.fails == 1
    step(t, sponge)
    assert step(t, sponge) == "skipped" and t.skipped == [1]


def test_interactions_during_an_unreached_navigation_milestone_fail():
    t = make("passive", skip=2)
    assert step(t, [Candidate("OpenObject", SPONGE)], success=False).startswith("pending")
    assert step(t, [Candidate("PickupObject", FORK)]) == "skipped"
    assert t.instruction().steps == (SENTENCES[1],) and t.completed == 0


def test_a_step_that_ticks_a_target_resets_the_count():
    both = [[Target(INTERACTION, "fork"), Target(INTERACTION, "sinkbasin")]]
    t = make("passive", skip=2, steps=both)
    step(t, [Candidate("PickupObject", SPONGE)])
    assert t.fails == 1
    assert step(t, [Candidate("PickupObject", FORK)]) == "pending 1/2" and t.fails == 0
    step(t, [Candidate("PickupObject", SPONGE)])
    assert t.fails == 1 and not t.skipped
    assert step(t, [Candidate("PickupObject", SPONGE)]) == "skipped last"
    assert t.finished and step(t, [Candidate("PutObject", SINK)]) == "done" and t.completed == 0


def test_zero_never_skips():
    t = at_fork("proactive", skip=0)
    for _ in range(100):
        assert step(t, WRONG).startswith("pending")
    assert t.fails == 100 and t.index == 1 and not t.skipped


def test_the_parameter_is_validated():
    assert TrackParams().skip_after_fails == 15
    with pytest.raises(ValueError, match="skip_after_fails"):
        TrackParams(skip_after_fails=-1)
    with pytest.raises(ValueError, match="skip_after_fails"):
        Tracker("passive", MilestoneChecker(TrackParams(), FakeGrounder()), [], "", (), skip_after_fails=-1)
