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


def test_head_word_names_a_kind_of_it(g):
    # WordNet files a floor lamp under lamp, a butter knife under knife: the head word grounds
    # to every kind of it; a modifier the phrase names still picks the one it means.
    assert g.ground("lamp", ["FloorLamp", "Desk", "Sofa"]).label == "FloorLamp"
    assert g.ground_all("knife", ["Knife", "ButterKnife", "Fork"]) == {"Knife", "ButterKnife"}
    assert g.ground_all("table", ["DiningTable", "CoffeeTable", "Chair"]) == {"DiningTable", "CoffeeTable"}
    assert g.ground_all("towel", ["HandTowel", "Cloth"]) == {"HandTowel"}
    assert g.ground("salt shaker", ["SaltShaker", "PepperShaker"]).label == "SaltShaker"
    assert g.ground("floor lamp", ["FloorLamp", "DeskLamp"]).label == "FloorLamp"


def test_head_word_only_where_wordnet_says_is_a(g):
    # A garbage can is no tin can, a teddy bear no bear, a watering can no tin can.
    assert "can" not in g.label_forms("GarbageCan")
    assert "can" not in g.label_forms("WateringCan")
    assert "bear" not in g.label_forms("TeddyBear")
    assert "lamp" in g.label_forms("FloorLamp")
