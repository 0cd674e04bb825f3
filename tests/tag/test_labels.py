"""The labelling rules of stages/tag/labels.py on hand-built trajectories (no ALFRED needed)."""

from __future__ import annotations

from stages.alfred.records import Annotation, LowAction, PddlParams, SceneSpec, Subgoal, Trajectory
from stages.tag.labels import LabelStats, bioes, object_class, subgoal_targets, trajectory_examples
from stages.tag.lexicon import build_lexicon

FRIDGE = "Fridge|-01.00|+00.00|+00.12"
POTATO = "Potato|-00.24|+01.10|+03.60"
MICRO = "Microwave|-02.69|+01.43|+01.69"
SINK = "Sink|+03.08|+00.89|+00.09|SinkBasin"
FAUCET = "Faucet|+03.10|+01.00|+00.10"
COUNTER = "CounterTop|-01.87|+00.95|-01.21"
KNIFE = "Knife|+00.10|+00.90|+00.20"
LAMP = "DeskLamp|-01.31|+01.23|-00.99"


def _low(h, action, oid=None, rec=None):
    return LowAction(h, action, action, oid, rec)


def _traj(plan, lows, sentences, receptacles=None):
    receptacles = receptacles or {}
    subgoals = [Subgoal(i, a, tuple(args), {"action": a, **receptacles.get(i, {})}) for i, (a, args) in enumerate(plan)]
    subgoals.append(Subgoal(len(plan), "NoOp", (), {"action": "End"}))
    return Trajectory(
        task="t/trial", task_id="id", split="train", task_type="pick_heat_then_place_in_recep",
        pddl=PddlParams("Potato", "CounterTop", "", "", False),
        scene=SceneSpec("FloorPlan1", 1, {}, (), (), False, None),
        subgoals=tuple(subgoals), low_actions=tuple(lows),
        annotations=(Annotation(0, "goal", tuple(sentences)),), path="x",
    )


PLAN = [
    ("GotoLocation", ["fridge"]),
    ("PickupObject", ["potato"]),
    ("GotoLocation", ["microwave"]),
    ("HeatObject", ["potato"]),
    ("GotoLocation", ["sinkbasin"]),
    ("CleanObject", ["potato"]),
    ("GotoLocation", ["countertop"]),
    ("PutObject", ["potato", "countertop"]),
    ("PickupObject", ["knife"]),
    ("SliceObject", ["potato"]),
    ("ToggleObject", ["desklamp"]),
]
LOWS = [
    _low(0, "MoveAhead"),
    _low(1, "OpenObject", FRIDGE), _low(1, "PickupObject", POTATO), _low(1, "CloseObject", FRIDGE),
    _low(2, "RotateLeft"),
    _low(3, "OpenObject", MICRO), _low(3, "PutObject", POTATO, MICRO), _low(3, "CloseObject", MICRO),
    _low(3, "ToggleObjectOn", MICRO), _low(3, "ToggleObjectOff", MICRO), _low(3, "OpenObject", MICRO),
    _low(3, "PickupObject", POTATO), _low(3, "CloseObject", MICRO),
    _low(4, "MoveAhead"),
    _low(5, "PutObject", POTATO, SINK), _low(5, "ToggleObjectOn", FAUCET), _low(5, "ToggleObjectOff", FAUCET),
    _low(5, "PickupObject", POTATO),
    _low(6, "MoveAhead"),
    _low(7, "PutObject", POTATO, COUNTER),
    _low(8, "PickupObject", KNIFE),
    _low(9, "SliceObject", POTATO),
    _low(10, "ToggleObjectOn", LAMP),
]
SENTS = [
    "Walk to the refrigerator.", "Take the potato out of the fridge.", "Go to the microwave.",
    "Heat the potato in the microwave.", "Turn and go to the sink.", "Rinse the potato in the sink.",
    "Walk to the counter.", "Put the potato on the counter.", "Pick up the knife.", "Slice the potato.",
    "Turn on the lamp.",
]


def test_object_class():
    assert object_class(POTATO) == "Potato"
    assert object_class(SINK) == "SinkBasin"
    assert object_class("Apple|+01.17|+00.82|-01.65|AppleSliced_1") == "AppleSliced"


def test_targets_follow_the_rules():
    t = _traj(PLAN, LOWS, SENTS)
    known = build_lexicon(use_wordnet=False).phrases
    got = [subgoal_targets(t, sg, known) for sg in t.real_subgoals]
    assert got[0] == [("nav", "Fridge")]
    assert got[1] == [("inter", "Fridge"), ("inter", "Potato")]  # picking from a closed fridge
    assert got[3] == [("inter", "Microwave")]  # heat: not the held potato
    assert got[4] == [("nav", "SinkBasin")]
    assert got[5] == [("inter", "SinkBasin"), ("inter", "Faucet")]  # clean: sink and faucet
    assert got[7] == [("inter", "CounterTop")]  # put: the receptacle, not the held object
    assert got[9] == [("inter", "Potato")]  # slice: the sliced object, not the held knife
    assert got[10] == [("inter", "DeskLamp")]


def test_alignment_and_bioes():
    t = _traj(PLAN, LOWS, SENTS)
    stats = LabelStats()
    ex = list(trajectory_examples(t, build_lexicon(use_wordnet=False), stats))
    assert len(ex) == len(SENTS)
    assert ex[1].tags == ["O", "O", "S-inter", "O", "O", "O", "S-inter", "O"]
    assert ex[0].tags == ["O", "O", "O", "S-nav", "O"]
    # The faucet is implied, not named: the sentence keeps the sink and counts as partly aligned.
    assert [(e.cls, e.start) for e in ex[5].entities] == [("SinkBasin", 5)]
    assert ex[5].aligned and not ex[5].fully_aligned
    d = stats.as_dict()
    assert d["sentences"] == 11 and d["coverage"] == 1.0 and d["full_coverage"] == 10 / 11
    assert bioes(4, [type(ex[0].entities[0])("inter", 1, 4)]) == ["O", "B-inter", "I-inter", "E-inter"]


def test_nav_falls_back_to_next_receptacle_and_skips_mismatched_annotations():
    plan = [("GotoLocation", ["potato"]), ("PickupObject", ["potato"])]
    lows = [_low(0, "MoveAhead"), _low(1, "PickupObject", POTATO)]
    rec = {1: {"coordinateReceptacleObjectId": ["CounterTop", [0, 0, 0, 0, 0, 0]]}}
    t = _traj(plan, lows, ["Walk over to the counter.", "Pick up the potato."], rec)
    ex = list(trajectory_examples(t, build_lexicon(use_wordnet=False)))
    assert [(e.type, e.cls, e.start) for e in ex[0].entities] == [("nav", "CounterTop", 4)]
    bad = _traj(plan, lows, ["only one sentence"])
    stats = LabelStats()
    assert list(trajectory_examples(bad, build_lexicon(use_wordnet=False), stats)) == []
    assert stats.skipped_annotations == 1


def test_nav_falls_back_to_where_the_object_stands_elsewhere_in_the_plan():
    plan = [("PutObject", ["potato", "countertop"]), ("GotoLocation", ["potato"]), ("SliceObject", ["potato"])]
    lows = [_low(0, "PutObject", POTATO, COUNTER), _low(1, "MoveAhead"), _low(2, "SliceObject", POTATO)]
    rec = {0: {"coordinateObjectId": ["Potato", [0] * 6], "coordinateReceptacleObjectId": ["CounterTop", [0] * 6]},
           2: {"coordinateObjectId": ["Potato", [0] * 6]}}
    t = _traj(plan, lows, ["Put it down.", "Go back to the counter.", "Slice the potato."], rec)
    ex = list(trajectory_examples(t, build_lexicon(use_wordnet=False)))
    assert [(e.type, e.cls, e.start) for e in ex[1].entities] == [("nav", "CounterTop", 4)]


def test_interaction_target_falls_back_to_a_named_class_of_its_kind():
    lex = build_lexicon(use_wordnet=False)
    from stages.tag.labels import align, kin
    from stages.tag.lexicon import words

    assert "Shelf" in kin("Cart") and "Bowl" in kin("Cup") and "Cart" not in kin("Cart")
    toks = words("Set the candle down on the second shelf of the cart rack.")
    # The cart is named: no stand-in.
    assert [(e.cls, e.start) for e in align(toks, [("inter", "Cart")], lex, held="Candle")] == [("Cart", 10)]
    toks = words("Put the cup in the bowl.")
    # The pot is not named: the dish of another kind that is not the held cup stands in.
    assert [(e.cls, e.start) for e in align(toks, [("inter", "Pot")], lex, held="Cup")] == [("Pot", 5)]
    # Nothing of the target's kind is named (a knife on a plate for a cabinet): unaligned.
    assert align(words("Place the knife on the plate."), [("inter", "Cabinet")], lex, held="Knife") == []
    # Navigation targets keep rule 2's fallbacks only.
    assert align(words("Go to the shelf."), [("nav", "Cart")], lex) == []
