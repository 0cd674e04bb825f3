"""ALFRED's goal conditions for the 7 task types and its SR / GC / PLWSR / PLWGC formulas."""

from __future__ import annotations

import pytest

from stages.alfred.records import PddlParams
from stages.world.goals import EpisodeScore, episode_metrics, episode_success, final_score, goal_conditions
from stages.world.sim import Simulator
from tests.world.kitchen import kitchen, obj

APPLE = "Apple|+00.00|+00.95|+00.90"
KNIFE = "Knife|+00.30|+00.91|+00.85"
MUG = "Mug|-00.30|+00.90|+00.90"
MICRO = "Microwave|+00.55|+00.90|+01.10"
COUNTER = "CounterTop|+00.00|+00.90|+01.00"


def pddl(obj_="", parent="", toggle="", mrecep="", sliced=False):
    return PddlParams(obj_, parent, toggle, mrecep, sliced)


@pytest.fixture()
def sim():
    return Simulator(kitchen(), width=96, height=96)


@pytest.mark.parametrize("task_type,total,sliced_total", [
    ("pick_and_place_simple", 1, 2), ("pick_two_obj_and_place", 2, 4), ("look_at_obj_in_light", 2, 3),
    ("pick_clean_then_place_in_recep", 3, 4), ("pick_heat_then_place_in_recep", 3, 4),
    ("pick_cool_then_place_in_recep", 3, 4), ("pick_and_place_with_movable_recep", 3, 4),
])
def test_goal_condition_counts_match_alfred(sim, task_type, total, sliced_total):
    assert goal_conditions(sim, task_type, pddl("Apple", "Microwave", "DeskLamp", "Mug"))[1] == total
    assert goal_conditions(sim, task_type, pddl("Apple", "Microwave", "DeskLamp", "Mug", True))[1] == sliced_total


def test_pick_and_place_counts_direct_containment(sim):
    p = pddl("Apple", "CounterTop")
    assert goal_conditions(sim, "pick_and_place_simple", p) == (1, 1)  # already on the counter
    assert goal_conditions(sim, "pick_and_place_simple", pddl("Apple", "Microwave")) == (0, 1)
    sim.step("PickupObject", object_id=APPLE)
    assert goal_conditions(sim, "pick_and_place_simple", p) == (0, 1)


def test_heat_task_needs_heated_and_placed(sim):
    p = pddl("Apple", "CounterTop")
    t = "pick_heat_then_place_in_recep"
    assert goal_conditions(sim, t, p) == (1, 3)  # in place, not heated
    for a, kw in [("PickupObject", {"object_id": APPLE}), ("OpenObject", {"object_id": MICRO}),
                  ("PutObject", {"receptacle_id": MICRO}), ("CloseObject", {"object_id": MICRO}),
                  ("ToggleObjectOn", {"object_id": MICRO})]:
        assert sim.step(a, **kw).success, a
    assert goal_conditions(sim, t, p) == (1, 3)  # heated, not in place
    for a, kw in [("ToggleObjectOff", {"object_id": MICRO}), ("OpenObject", {"object_id": MICRO}),
                  ("PickupObject", {"object_id": APPLE}), ("PutObject", {"receptacle_id": COUNTER})]:
        assert sim.step(a, **kw).success, a
    assert goal_conditions(sim, t, p) == (3, 3)


def test_sliced_target_counts_pieces(sim):
    p = pddl("Apple", "CounterTop", sliced=True)
    assert goal_conditions(sim, "pick_and_place_simple", p) == (0, 2)
    sim.step("PickupObject", object_id=KNIFE)
    sim.step("SliceObject", object_id=APPLE)
    assert goal_conditions(sim, "pick_and_place_simple", p) == (2, 2)  # pieces lie on the counter
    assert goal_conditions(sim, "pick_two_obj_and_place", p) == (4, 4)


def test_look_at_object_in_light_needs_lamp_on_and_visible(sim):
    lamp = obj("DeskLamp|-00.60|+00.90|+01.00", "DeskLamp", (-0.6, 1.12, 1.0))
    sim.initial.objects[lamp.object_id] = lamp
    sim.reset()
    p = pddl("Mug", toggle="DeskLamp")
    t = "look_at_obj_in_light"
    assert goal_conditions(sim, t, p) == (0, 2)
    sim.step("PickupObject", object_id=MUG)
    assert goal_conditions(sim, t, p) == (1, 2)
    assert sim.step("ToggleObjectOn", object_id=lamp.object_id).success
    assert goal_conditions(sim, t, p) == (2, 2)
    sim.step("RotateRight")
    sim.step("RotateRight")  # the lamp is behind: not visible
    assert goal_conditions(sim, t, p) == (1, 2)


def test_movable_receptacle_stack(sim):
    p = pddl("Apple", "Microwave", mrecep="Mug")
    t = "pick_and_place_with_movable_recep"
    assert sim.step("PickupObject", object_id=APPLE).success
    assert sim.step("PutObject", receptacle_id=MUG).success
    assert goal_conditions(sim, t, p) == (1, 3)
    assert sim.step("PickupObject", object_id=MUG).success and sim.obj(APPLE).held
    assert sim.step("OpenObject", object_id=MICRO).success
    assert sim.step("PutObject", receptacle_id=MICRO).success
    assert sim.obj(APPLE).parent == MUG and sim.obj(MUG).parent == MICRO
    assert goal_conditions(sim, t, p) == (3, 3)


def test_metrics_are_alfreds_formulas():
    eps = [
        EpisodeScore(success=True, gc_met=2, gc_total=2, expert_length=10, steps=20),   # weight 0.5
        EpisodeScore(success=False, gc_met=1, gc_total=4, expert_length=30, steps=15),  # weight 1
        EpisodeScore(success=True, gc_met=1, gc_total=1, expert_length=5, steps=0),     # t = 0 guarded
    ]
    m = episode_metrics(eps)
    assert m["SR"] == pytest.approx(2 / 3)
    assert m["GC"] == pytest.approx((2 + 1 + 1) / (2 + 4 + 1))  # ratio of sums, not mean of ratios
    assert m["PLWSR"] == pytest.approx((1 * 0.5 * 10 + 0 + 1 * 1.0 * 5) / 45)
    assert m["PLWGC"] == pytest.approx((1.0 * 0.5 * 10 + 0.25 * 1.0 * 30 + 1.0 * 5) / 45)
    assert episode_metrics([])["n"] == 0


def test_success_is_every_goal_condition_met_at_the_end(sim):
    assert episode_success(2, 2) and not episode_success(1, 2)
    assert not episode_success(0, 0)  # never counted: the episode crashed

    class Traj:
        task_type, pddl, expert_length = "pick_and_place_simple", pddl("Apple", "CounterTop"), 12

    assert final_score(sim, Traj, 20) == EpisodeScore(True, 1, 1, 12, 20)  # already on the counter
    sim.step("PickupObject", object_id=APPLE)
    assert final_score(sim, Traj, 21) == EpisodeScore(False, 0, 1, 12, 21)
