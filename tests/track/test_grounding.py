"""WordNet Wu-Palmer grounding of target phrases to ALFRED class labels."""

from __future__ import annotations

import pytest

from stages.track.grounding import Grounder, split_label

KITCHEN = ["CounterTop", "Sink", "SinkBasin", "Fridge", "Microwave", "GarbageCan", "Toilet", "Knife",
           "ButterKnife", "Bread", "BreadSliced", "Apple", "DeskLamp", "FloorLamp", "Candle", "CD", "Pot"]


@pytest.fixture(scope="module")
def g() -> Grounder:
    return Grounder(threshold=0.85)


def test_split_label():
    assert split_label("CounterTop") == ["counter", "top"]
    assert split_label("TVStand") == ["tv", "stand"]
    assert split_label("AppleSliced") == ["apple"]
    assert split_label("CD") == ["cd"]


@pytest.mark.parametrize("phrase,label", [
    ("kitchen island", "CounterTop"),   # the paper's example
    ("counter", "CounterTop"),
    ("refrigerator", "Fridge"),
    ("sink", "SinkBasin"),              # the receptacle, not the Sink around it
    ("trash can", "GarbageCan"),        # a known compound: not "can" = toilet
    ("toilet", "Toilet"),
    ("desk lamp", "DeskLamp"),
    ("slice of bread", "BreadSliced"),
    ("bread", "Bread"),
    ("butter knife", "ButterKnife"),
])
def test_grounds_to_the_right_class(g, phrase, label):
    assert g.ground(phrase, KITCHEN).label == label


def test_unit_senses_do_not_count(g):
    # "cd" (candela) and "candle" share a unit sense; only physical objects may match.
    assert g.ground("candle", ["CD"]).label is None
    assert g.ground("cd", ["Candle", "CD"]).label == "CD"


def test_threshold_rejects_unrelated(g):
    res = g.ground("apple", ["Microwave", "GarbageCan"])
    assert res.label is None and res.score < 0.85
    assert Grounder(threshold=0.0).ground("apple", ["Microwave"]).label == "Microwave"


def test_only_given_labels(g):
    assert g.ground("fridge", []).label is None
    assert g.ground("fridge", ["Fridge"]).score == pytest.approx(1.0)


def test_ties_all_ground(g):
    assert g.ground_all("box", ["Box", "TissueBox", "Sofa"]) == {"Box", "TissueBox"}
    assert g.ground_all("sink", ["Sink", "SinkBasin", "Faucet"]) == {"Sink", "SinkBasin"}
    assert g.ground_all("slice of bread", ["Bread", "BreadSliced"]) == {"BreadSliced"}
    assert g.ground_all("apple", ["Microwave"]) == set()
