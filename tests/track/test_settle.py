"""track.settle_interactions: an interaction-completed milestone is left at the agent's next
non-interaction action or failed interaction (not the paper's rule, which moves on at once)."""

from __future__ import annotations

from stages.agents.protocol import Candidate
from stages.track.checker import MilestoneChecker
from stages.track.milestones import INTERACTION, NAVIGATION, Target, segments
from stages.track.params import TrackParams
from stages.track.tracker import Tracker
from tests.track.test_checker import FakeGrounder, box_mask, det

SENTENCES = ("Walk to the sink.", "Rinse the fork in the sink.", "Walk to the counter.", "Put the fork down.")
STEPS = [[Target(NAVIGATION, "sinkbasin")], [Target(INTERACTION, "sinkbasin")],
         [Target(NAVIGATION, "countertop")], [Target(INTERACTION, "countertop")]]
SINK, FAUCET, TOP = box_mask(15, 0, 20, 5), box_mask(0, 0, 5, 5), box_mask(0, 15, 20, 20)
DETS = [det("SinkBasin", SINK), det("Faucet", FAUCET), det("CounterTop", TOP)]


def make(settle: bool, mode: str = "proactive") -> Tracker:
    checker = MilestoneChecker(TrackParams(), FakeGrounder())
    t = Tracker(mode, checker, segments(STEPS), "Rinse a fork.", SENTENCES, settle_interactions=settle)
    assert t.after(Candidate("MoveAhead"), True, [], DETS) == "reached"  # at the sink
    return t


def step(t: Tracker, *candidates: Candidate, success: bool = True) -> tuple[str, str]:
    c = t.choose(list(candidates), DETS).candidate
    return c.action, t.after(c, success, DETS, DETS)


def test_the_paper_rule_moves_on_at_the_put_and_then_guards_nothing_of_the_rinse():
    t = make(settle=False)
    assert step(t, Candidate("PutObject", SINK)) == ("PutObject", "reached")
    assert t.instruction().steps == (SENTENCES[2],)


def test_settling_keeps_feeding_the_step_through_its_interactions_and_moves_on_at_the_first_move():
    t = make(settle=True)
    assert step(t, Candidate("PutObject", SINK)) == ("PutObject", "pending settling")
    assert t.instruction().steps == (SENTENCES[1],) and t.completed == 1
    # The faucet is no target of the step, yet nothing is rejected while the step settles.
    assert step(t, Candidate("ToggleObjectOn", FAUCET), Candidate("MoveAhead")) == ("ToggleObjectOn",
                                                                                     "pending settling")
    assert step(t, Candidate("PickupObject", SINK)) == ("PickupObject", "pending settling")
    assert t.index == 1
    assert step(t, Candidate("RotateLeft")) == ("RotateLeft", "reached")
    assert t.index == 2 and t.completed == 2 and not t.settling
    assert t.instruction().steps == (SENTENCES[2],)


def test_a_failed_interaction_ends_the_settling():
    t = make(settle=True)
    step(t, Candidate("PutObject", SINK))
    assert step(t, Candidate("PickupObject", SINK), success=False) == ("PickupObject", "reached")
    assert t.index == 2 and t.completed == 2


def test_proactive_guarding_resumes_on_the_next_segment():
    t = make(settle=True)
    step(t, Candidate("PutObject", SINK))
    step(t, Candidate("MoveAhead"))
    # Navigation segment: its only target is grounded after a move, so the next move reaches it.
    assert step(t, Candidate("MoveAhead")) == ("MoveAhead", "reached")
    action, _ = step(t, Candidate("PutObject", FAUCET), Candidate("RotateLeft"))
    assert action == "RotateLeft"  # the faucet is not the counter top: rejected again


def test_a_navigation_completion_and_the_last_segment_move_on_at_once():
    t = make(settle=True)
    step(t, Candidate("PutObject", SINK))
    step(t, Candidate("MoveAhead"))
    assert step(t, Candidate("MoveAhead")) == ("MoveAhead", "reached")  # completed by a navigation action
    assert step(t, Candidate("PutObject", TOP)) == ("PutObject", "reached last")
    assert t.finished


def test_the_option_is_off_by_default_and_enters_the_fingerprint_only_when_on():
    import dataclasses

    from stages.agents.params import AgentParams
    from stages.evaluate import EvaluateParams, RunSpec

    assert TrackParams().settle_interactions is False
    off = RunSpec(run="t", split="valid_unseen", agent="perturbed", tracker="proactive", perception="oracle",
                  alfred="/nowhere", milestones="m.parquet", evaluate=EvaluateParams(), track=TrackParams(),
                  agents=AgentParams())
    on = dataclasses.replace(off, track=TrackParams(settle_interactions=True))
    assert on.fingerprint() != off.fingerprint()  # a resumed run never mixes the two rules
    # Off, the spec hashes as it did before the option existed: earlier runs still resume.
    assert "settle_interactions" not in off.fingerprinted()["track"]
    assert on.fingerprinted()["track"]["settle_interactions"] is True
