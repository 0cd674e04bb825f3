"""The paper's merge rule: a step without targets merges into the next."""

from __future__ import annotations

from stages.tag import Milestone, merge_steps, words


def m(t, a, b, target):
    return Milestone(t, target, (a, b), 0.9)


def test_merge_rule_shifts_spans_and_keeps_trailing_step():
    sents = ["Turn around.", "Walk to the sink.", "Hmm.", "Wash the cup.", "Wait here."]
    tagged = [([], "no target found"), ([m("nav", 3, 4, "sink")], ""), ([], "no target found"),
              ([m("inter", 2, 3, "cup")], ""), ([], "no target found")]
    steps = merge_steps(sents, tagged)
    assert [s.high_idxs for s in steps] == [[0, 1], [2, 3], [4]]
    assert steps[0].sentence == "Turn around. Walk to the sink."
    (ms,) = steps[0].milestones
    assert ms.span == (6, 7) and words(steps[0].sentence)[6:7] == ["sink"]
    assert words(steps[1].sentence)[slice(*steps[1].milestones[0].span)] == ["cup"]
    assert steps[2].milestones == [] and steps[2].reason == "no target found"


def test_empty_sentences_merge_too():
    steps = merge_steps(["", "Go to the bed."], [([], "empty sentence"), ([m("nav", 3, 4, "bed")], "")])
    assert len(steps) == 1 and steps[0].high_idxs == [0, 1] and steps[0].sentence == "Go to the bed."
    assert steps[0].milestones[0].span == (3, 4)
