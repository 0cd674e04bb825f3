"""Tracker modes: what is fed, which candidate runs, when the tracker moves on."""

from __future__ import annotations

import numpy as np
import pytest

from stages.agents.protocol import Candidate
from stages.track.checker import MilestoneChecker
from stages.track.milestones import INTERACTION, NAVIGATION, Target, segments
from stages.track.params import TrackParams
from stages.track.tracker import Tracker
from tests.track.test_checker import FakeGrounder, box_mask, det

SENTENCES = ("Walk to the counter.", "Pick up the fork.", "Put it in the sink.")
STEPS = [[Target(NAVIGATION, "countertop")], [Target(INTERACTION, "fork")], [Target(INTERACTION, "sinkbasin")]]
FORK, SPONGE = box_mask(0, 0, 5, 5), box_mask(10, 10, 15, 15)
DETS = [det("Fork", FORK), det("DishSponge", SPONGE), det("CounterTop", box_mask(0, 15, 20, 20))]


def make(mode: str, steps=STEPS, top_n: int = 5) -> Tracker:
    checker = MilestoneChecker(TrackParams(top_n=top_n), FakeGrounder()) if mode != "none" else None
    return Tracker(mode, checker, segments(steps), "Put a fork in the sink.", SENTENCES, top_n=top_n)


def test_none_feeds_everything_and_runs_the_top_candidate():
    t = make("none")
    assert t.instruction().steps == SENTENCES
    c = [Candidate("PickupObject", SPONGE, 0.9), Candidate("PickupObject", FORK, 0.1)]
    assert t.choose(c, DETS).rank == 0
    assert t.after(c[0], True, DETS, DETS) == ""


def test_passive_feeds_one_step_and_advances_on_the_milestone():
    t = make("passive")
    assert t.instruction().steps == (SENTENCES[0],)
    assert t.after(Candidate("MoveAhead"), True, [], []).startswith("pending")
    assert t.after(Candidate("MoveAhead"), True, [], DETS) == "reached"
    assert t.instruction().steps == (SENTENCES[1],)
    # passive does not stop a wrong interaction
    c = [Candidate("PickupObject", SPONGE, 0.9), Candidate("PickupObject", FORK, 0.1)]
    ch = t.choose(c, DETS)
    assert ch.rank == 0 and ch.rejected == []
    assert t.after(ch.candidate, True, DETS, DETS).startswith("pending")
    assert t.index == 1


def test_proactive_rejects_the_wrong_object_and_takes_the_next():
    t = make("proactive")
    t.after(Candidate("MoveAhead"), True, [], DETS)
    c = [Candidate("PickupObject", SPONGE, 0.9), Candidate("PickupObject", FORK, 0.1), Candidate("RotateLeft")]
    ch = t.choose(c, DETS)
    assert ch.rank == 1 and ch.rejected == ["0:PickupObject"]
    assert t.after(ch.candidate, True, DETS, DETS) == "reached"
    assert t.instruction().steps == (SENTENCES[2],)


def test_proactive_takes_a_navigation_action_when_it_comes_first():
    t = make("proactive")
    t.after(Candidate("MoveAhead"), True, [], DETS)
    c = [Candidate("PickupObject", SPONGE), Candidate("LookDown"), Candidate("PickupObject", FORK)]
    assert t.choose(c, DETS).candidate.action == "LookDown"


def test_proactive_falls_back_to_the_top_navigation_action():
    t = make("proactive", top_n=2)
    t.after(Candidate("MoveAhead"), True, [], DETS)
    c = [Candidate("PickupObject", SPONGE), Candidate("OpenObject", SPONGE), Candidate("RotateRight"),
         Candidate("PickupObject", FORK)]
    ch = t.choose(c, DETS)
    assert ch.candidate.action == "RotateRight" and ch.rank == 2 and len(ch.rejected) == 2


def test_interactions_pass_during_navigation_milestones():
    t = make("proactive")
    c = [Candidate("OpenObject", SPONGE)]
    assert t.choose(c, DETS).rank == 0


def test_steps_without_targets_merge_into_the_next():
    segs = segments([[], [Target(INTERACTION, "fork")], [], []])
    assert [s.steps for s in segs] == [(0, 1, 2, 3)]
    segs = segments([[Target(NAVIGATION, "counter")], [], [Target(INTERACTION, "fork")]])
    assert [s.steps for s in segs] == [(0,), (1, 2)]
    t = make("passive", steps=[[], [Target(INTERACTION, "fork")], [Target(INTERACTION, "sinkbasin")]])
    assert t.instruction().steps == SENTENCES[:2]


def test_the_last_milestone_finishes():
    t = make("gt", steps=[[Target(NAVIGATION, "countertop", "CounterTop")]])
    assert t.after(Candidate("MoveAhead"), True, [], DETS) == "reached last"
    assert t.completed == 1


def test_unknown_mode():
    with pytest.raises(ValueError, match="unknown tracker"):
        Tracker("eager", None, [], "", ())
    with pytest.raises(ValueError, match="needs a milestone checker"):
        Tracker("passive", None, [], "", ())
    assert np.asarray(FORK).any()
