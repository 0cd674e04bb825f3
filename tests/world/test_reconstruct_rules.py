"""The reconstruction's rule lists: their order, what each rule is given, the loop that applies them,
the fixture rules' effects on hand-made boxes, and a sample of expert replays through all of them."""

from __future__ import annotations

import dataclasses
import inspect
import types

import numpy as np
import pytest

from stages.world.objects import TYPES
from stages.world.reconstruct import (
    FIXTURE_RULES,
    PIVOT_RULES,
    SCENE_RULES,
    FloorPlanIndex,
    Rule,
    apply_rules,
    cut_sinks_out_of_counters,
    fixture_from_id,
    long_surfaces_reach_where_experts_used_them,
    merge_duplicate_ids,
    open_up_furniture_with_drawers,
    stand_burners_on_counters,
)
from stages.world.reconstruct.build import FixtureContext, SceneContext
from stages.world.reconstruct.fixtures import no_inverted_boxes
from tests.world.kitchen import obj

NO_POINTS = np.zeros((0, 4))


def _index(static_ids=None, points=NO_POINTS) -> FloorPlanIndex:
    return FloorPlanIndex("FloorPlanTest", frozenset(), (-3.0, 3.0, -3.0, 3.0), static_ids or {}, points)


def test_the_rules_run_in_this_order():
    # Each relies on the ones before it: a box is placed before it is fitted to its neighbours,
    # containment is decided before furniture is cut back from what it does not hold.
    assert [r.name for r in PIVOT_RULES] == [
        "pedestal_sinks_have_a_standard_rim", "basins_sit_below_their_rim", "tubs_stand_on_the_floor",
        "high_furniture_ids_are_their_top", "counters_are_where_objects_rest", "place_box_at_anchor",
        "base_cabinets_go_back_from_their_door", "surfaces_reach_up_to_what_rests_on_them"]
    assert [r.name for r in FIXTURE_RULES] == [
        "place_fixtures_at_their_ids", "basins_imply_their_sinks", "report_unknown_types", "merge_duplicate_ids",
        "separate_same_type_fixtures", "long_surfaces_reach_where_experts_used_them", "cut_sinks_out_of_counters",
        "end_cabinets_below_basins", "open_up_furniture_with_drawers", "stand_burners_on_counters",
        "stand_appliances_on_surfaces", "stand_faucets_on_sinks", "clear_expert_sight_lines",
        "clear_fixture_sight_lines", "no_inverted_boxes", "number_fixture_appearances"]
    assert [r.name for r in SCENE_RULES] == [
        "add_posed_objects", "add_what_the_actions_name", "open_what_starts_open", "apply_object_toggles",
        "dirty_what_can_be_dirty", "lift_above_floor", "grow_tubs_to_what_lies_at_their_floor",
        "infer_containment", "lower_containers_to_contents", "free_what_is_taken_from_closed",
        "separate_overlapping_movables", "clear_trajectory_sight_lines", "clear_furniture_from_objects",
        "open_tables_above_what_stands_under", "basins_hold_what_lies_in_sinks", "settle_unsupported"]


@pytest.mark.parametrize("rules,context", [(PIVOT_RULES, None), (FIXTURE_RULES, FixtureContext),
                                           (SCENE_RULES, SceneContext)], ids=["pivot", "fixture", "scene"])
def test_each_rule_has_a_one_line_reason_and_is_given_every_argument_it_requires(rules, context):
    fields = {f.name: f for f in dataclasses.fields(context)} if context else {}
    for rule in rules:
        doc = inspect.getdoc(rule.fn)
        assert doc and "\n" not in doc and rule.reason == doc, rule.name
        params = list(inspect.signature(rule.fn).parameters.values())[1:]
        required = [p.name for p in params if p.default is inspect.Parameter.empty]
        assert required == list(rule.needs), rule.name  # the loop passes exactly these, by name
        assert set(rule.needs) <= set(fields), rule.name
        if rule.when is not None:
            assert fields[rule.when].type in (bool, "bool"), rule.name
    assert len({r.name for r in rules}) == len(rules)


def test_apply_rules_runs_them_in_order_with_their_context_fields_and_flags():
    calls = []

    def first(subject, a):
        """First."""
        calls.append(("first", a))
        subject.append(1)

    def second(subject):
        """Second: sees what the first did."""
        calls.append(("second", list(subject)))

    def skipped(subject):
        """Runs only under its flag."""
        calls.append(("skipped",))

    ctx = types.SimpleNamespace(a="A", on=True, off=False)
    apply_rules((Rule(first, needs=("a",)), Rule(skipped, when="off"), Rule(second, when="on")), [], ctx)
    assert calls == [("first", "A"), ("second", [1])]
    assert Rule(second).reason == "Second: sees what the first did."


def test_a_leave_one_out_scene_does_not_cut_movables_along_its_own_lines():
    # The scene rule for the trajectory's own lines runs only with own_sight_lines: the statue that hides
    # the keychain the expert picks up is cut back in the full scene, kept in the leave-one-out one.
    rule = next(r for r in SCENE_RULES if r.name == "clear_trajectory_sight_lines")
    key = obj("KeyChain|+00.05|+00.90|+00.70", "KeyChain", (0.05, 0.91, 0.7))
    statue = obj("Statue|+00.00|+00.90|+00.55", "Statue", (0.0, 1.045, 0.55), (0.17, 0.29, 0.15))
    key.static = statue.static = False
    low = types.SimpleNamespace(api={"action": "PickupObject", "objectId": key.object_id}, action="PickupObject",
                                object_id=key.object_id, receptacle_object_id=None)
    traj = types.SimpleNamespace(scene=types.SimpleNamespace(
        init_action={"x": 0.0, "z": 0.0, "y": 0.9, "rotation": 0, "horizon": 45}), low_actions=[low])
    for own, cut in ((False, False), (True, True)):
        objs = {o.object_id: dataclasses.replace(o, size=o.size.copy()) for o in (key, statue)}
        apply_rules((rule,), objs, SceneContext(traj, {}, own_sight_lines=own))
        assert (not np.allclose(objs[statue.object_id].size, statue.size)) == cut


def test_sinks_basins_and_tubs_are_placed_where_ai2_thor_has_them_whatever_their_ids_say():
    # A pedestal sink's id is on the floor: its rim goes to the standard height, its basin just below.
    sink = fixture_from_id("Sink|+01.00|+00.10|+02.00", [], NO_POINTS)
    basin = fixture_from_id("Sink|+01.00|+00.10|+02.00|SinkBasin", [], NO_POINTS)
    assert sink.hi[1] == pytest.approx(0.85) and basin.center[1] == pytest.approx(0.85 - 0.12)
    wall = fixture_from_id("Sink|+01.00|+00.92|+02.00|SinkBasin", [], NO_POINTS)
    assert wall.center[1] == pytest.approx(0.92 - 0.12)
    # Tubs stand on the floor, the tub 0.55 m high and its basin 0.5 m, whatever their id's y.
    tub = fixture_from_id("Bathtub|-02.10|+00.53|-00.83", [], NO_POINTS)
    tub_basin = fixture_from_id("Bathtub|-02.10|-00.20|-00.83|BathtubBasin", [], NO_POINTS)
    assert tub.lo[1] == 0.0 and tub.size[1] == pytest.approx(0.55)
    assert tub_basin.lo[1] == 0.0 and tub_basin.size[1] == pytest.approx(0.5)


def test_a_high_furniture_id_is_its_top_and_a_floor_one_reaches_up_to_what_rests_on_it():
    high = fixture_from_id("SideTable|+00.00|+00.80|+00.00", [], NO_POINTS)
    assert high.hi[1] == pytest.approx(0.8) and high.size[1] == pytest.approx(TYPES["SideTable"].extent[1])
    resting = np.array([[0.1, 0.8, 0.0, 0.05], [-0.2, 0.8, 0.1, 0.05], [0.3, 0.81, -0.1, 0.05]])
    dresser = fixture_from_id("Dresser|+00.00|+00.00|+00.00", [], resting)
    assert dresser.lo[1] == 0.0 and dresser.hi[1] == pytest.approx(0.8, abs=0.005)
    too_high = resting + np.array([0.0, 1.2, 0.0, 0.0])  # beyond 1.3 times the type's height: not its top
    dresser = fixture_from_id("Dresser|+00.00|+00.00|+00.00", [], too_high)
    assert dresser.hi[1] == pytest.approx(TYPES["Dresser"].extent[1])


def test_a_counters_top_is_where_the_objects_over_it_rest():
    pts = np.array([[0.0, 0.90, 0.0, 0.05], [0.3, 0.91, 0.1, 0.05], [-0.4, 0.92, -0.1, 0.05], [3.0, 0.5, 0.0, 0.05]])
    counter = fixture_from_id("CounterTop|+00.00|+00.95|+00.00", [], pts)
    assert counter.hi[1] == pytest.approx(np.percentile([0.90, 0.91, 0.92], 10))
    few = fixture_from_id("CounterTop|+00.00|+00.95|+00.00", [], pts[:2])  # too few to say
    assert few.hi[1] == pytest.approx(0.95)


def test_fixtures_are_placed_their_basins_imply_their_sinks_and_unknown_types_are_said():
    ids = {"Sink|+01.00|+00.90|+02.00|SinkBasin": [], "Spaceship|+00.00|+00.00|+00.00": [], "Mirror|bad": []}
    ctx = FixtureContext(_index(ids))
    objs = {}
    apply_rules(FIXTURE_RULES[:3], objs, ctx)
    assert set(objs) == {"Sink|+01.00|+00.90|+02.00|SinkBasin", "Sink|+01.00|+00.90|+02.00",
                         "Spaceship|+00.00|+00.00|+00.00"}
    assert any("'Mirror|bad' cannot be placed" in p for p in ctx.problems)
    assert any("unknown object type 'Spaceship'" in p for p in ctx.problems)


def test_ids_a_centimetre_apart_are_one_fixture_the_most_used():
    a, b, far = "Ottoman|-00.58|+00.00|+01.05", "Ottoman|-00.58|+00.01|+01.05", "Ottoman|-00.58|+00.00|+01.10"
    objs = {k: fixture_from_id(k, [], NO_POINTS) for k in (a, b, far)}
    aliases = {}
    merge_duplicate_ids(objs, _index({a: [(0.0, 0.0, 0, 30)], b: [(0.0, 0.0, 0, 30)] * 2, far: []}), aliases)
    assert aliases == {a: b} and set(objs) == {b, far}


def test_a_counter_keeps_its_largest_part_beside_the_sink():
    counter = obj("CounterTop|+00.00|+00.90|+01.00", "CounterTop", (0.0, 0.875, 1.0), (1.6, 0.05, 0.7))
    sink = obj("Sink|+00.48|+00.90|+01.00", "Sink", (0.48, 0.8, 1.0), (0.55, 0.25, 0.6))
    cut_sinks_out_of_counters({o.object_id: o for o in (counter, sink)})
    assert counter.lo[0] == pytest.approx(-0.8) and counter.hi[0] == pytest.approx(sink.lo[0])
    assert counter.size[2] == pytest.approx(0.7) and counter.center[1] == pytest.approx(0.875)
    # A counter along a wall in z, its sink near one end: the part before the sink stays.
    along = obj("CounterTop|+02.00|+00.90|+00.00", "CounterTop", (2.0, 0.875, 0.0), (0.7, 0.05, 1.6))
    basin = obj("Sink|+02.00|+00.90|+00.45|SinkBasin", "SinkBasin", (2.0, 0.8, 0.45), (0.6, 0.18, 0.5))
    cut_sinks_out_of_counters({o.object_id: o for o in (along, basin)})
    assert along.lo[2] == pytest.approx(-0.8) and along.hi[2] == pytest.approx(0.2)
    assert along.size[0] == pytest.approx(0.7)


def test_a_long_counter_reaches_the_spot_an_expert_used_it_from():
    oid = "CounterTop|+00.00|+00.90|+01.00"
    counter = obj(oid, "CounterTop", (0.0, 0.875, 1.0), (1.6, 0.05, 0.7))
    # 2.2 m to the right of the box, facing it (-x): the counter reaches 0.55 m ahead of that pose
    long_surfaces_reach_where_experts_used_them({oid: counter}, _index({oid: [(3.0, 1.0, 270, 30)]}))
    assert counter.hi[0] == pytest.approx(2.45) and counter.lo[0] == pytest.approx(-0.8)
    near = obj(oid, "CounterTop", (0.0, 0.875, 1.0), (1.6, 0.05, 0.7))
    long_surfaces_reach_where_experts_used_them({oid: near}, _index({oid: [(1.5, 1.0, 270, 30)]}))
    assert near.hi[0] == pytest.approx(0.8)  # within a metre: our box already reaches it


def test_furniture_with_drawers_is_only_its_top_and_burners_stand_on_the_counter():
    dresser = obj("Dresser|+00.00|+00.00|+00.00", "Dresser", (0.0, 0.45, 0.0), (1.2, 0.9, 0.55))
    drawer = obj("Drawer|+00.00|+00.60|+00.10", "Drawer", (0.0, 0.6, 0.1))
    table = obj("SideTable|+03.00|+00.00|+00.00", "SideTable", (3.0, 0.35, 0.0))
    counter = obj("CounterTop|+00.00|+00.90|+02.00", "CounterTop", (0.0, 0.875, 2.0), (1.6, 0.05, 0.7))
    inner = obj("Drawer|+00.00|+00.80|+02.00", "Drawer", (0.0, 0.8, 2.0))
    burner = obj("StoveBurner|+00.20|+00.90|+02.00", "StoveBurner", (0.2, 0.885, 2.0))
    objs = {o.object_id: o for o in (dresser, drawer, table, counter, inner, burner)}
    open_up_furniture_with_drawers(objs)
    stand_burners_on_counters(objs)
    assert dresser.hi[1] == pytest.approx(0.9) and dresser.size[1] == pytest.approx(0.05)
    assert table.size[1] == pytest.approx(0.7) and counter.size[1] == pytest.approx(0.05)  # no drawer / a counter
    assert burner.lo[1] == pytest.approx(counter.hi[1] + 0.001)


def test_no_box_is_left_inverted_by_the_cuts():
    o = obj("Shelf|+00.00|+00.50|+00.00", "Shelf", (0.0, 0.5, 0.0), (0.8, -0.02, 0.3))
    no_inverted_boxes({o.object_id: o})
    assert o.size[1] == pytest.approx(0.01) and o.size[0] == pytest.approx(0.8)


# Expert replays that succeed today in their own and their leave-one-out scenes: kitchens, living rooms,
# bedrooms and bathrooms, and among them replays that fail without high_furniture_ids_are_their_top,
# cut_sinks_out_of_counters, separate_same_type_fixtures or infer_containment.
SAMPLE = [
    "pick_and_place_with_movable_recep-DishSponge-Pot-SinkBasin-1/trial_T20190908_103955_680867",
    "pick_clean_then_place_in_recep-ButterKnife-None-Drawer-2/trial_T20190908_121728_511866",
    "pick_and_place_with_movable_recep-ButterKnife-Cup-DiningTable-23/trial_T20190908_233553_192059",
    "pick_and_place_with_movable_recep-Knife-Bowl-SideTable-28/trial_T20190907_074712_870488",
    "pick_two_obj_and_place-KeyChain-None-Sofa-225/trial_T20190907_143000_904569",
    "pick_two_obj_and_place-CD-None-Drawer-304/trial_T20190907_230232_832893",
    "pick_and_place_simple-Mug-None-Dresser-311/trial_T20190909_152837_739016",
    "pick_clean_then_place_in_recep-Cloth-None-BathtubBasin-402/trial_T20190909_154521_553270",
    "pick_and_place_simple-SoapBottle-None-CounterTop-417/trial_T20190910_112922_368384",
    "pick_and_place_simple-HandTowel-None-SinkBasin-422/trial_T20190907_061934_041977",
]


@pytest.mark.parametrize("task", SAMPLE, ids=[t.split("/")[0].rsplit("-", 1)[-1] for t in SAMPLE])
def test_a_sample_of_expert_replays_succeeds_through_all_the_rules(alfred_root, task):
    from stages.alfred import load_trajectory, locate
    from stages.world import replay_trajectory

    traj = load_trajectory(locate(alfred_root).traj_path("valid_seen", task), "valid_seen", task)
    for own in (True, False):
        res = replay_trajectory(traj, alfred_root, own_sight_lines=own, width=150, height=150)
        assert res.success, (own, res.first_fail_step, res.reason)
