"""Dynamics on ALFRED's rules in a hand-built kitchen: navigation, visibility, state changes."""

from __future__ import annotations

import numpy as np
import pytest

from stages.world.sim import Simulator
from tests.world.kitchen import kitchen, obj

APPLE = "Apple|+00.00|+00.95|+00.90"
KNIFE = "Knife|+00.30|+00.91|+00.85"
MUG = "Mug|-00.30|+00.90|+00.90"
MICRO = "Microwave|+00.55|+00.90|+01.10"
FRIDGE = "Fridge|+01.20|+00.00|+00.00"
BASIN = "Sink|-01.20|+00.90|+00.00|SinkBasin"
FAUCET = "Faucet|-01.45|+00.90|+00.00"


@pytest.fixture()
def sim():
    return Simulator(kitchen(), width=120, height=120)


def test_navigation_on_the_grid(sim):
    assert not sim.step("MoveAhead").success  # the counter row is not navigable
    assert sim.step("RotateRight").success and sim.pose.rotation == 90
    assert sim.step("MoveAhead").success and (sim.pose.x, sim.pose.z) == (0.25, 0.0)
    assert sim.step("LookDown").success and sim.step("LookDown").success and sim.pose.horizon == 60
    res = sim.step("LookDown")
    assert not res.success and sim.pose.horizon == 60
    assert sim.state.failures == 2


def test_pickup_needs_visibility_and_reach(sim):
    assert sim.object_mask(APPLE).any()
    assert sim.step("PickupObject", object_id=APPLE).success
    assert sim.held == APPLE and sim.obj(APPLE).held
    assert not sim.object_mask(APPLE).any()  # held objects are not drawn
    assert not sim.step("PickupObject", object_id=MUG).success  # hand is full
    # The fridge is behind-right, outside the view: not visible.
    res = sim.step("OpenObject", object_id=FRIDGE)
    assert not res.success and "not visible" in res.error


def test_far_objects_are_out_of_reach():
    s = kitchen()
    s.start.z = -0.75  # 1.6 m from the counter
    sim = Simulator(s, width=120, height=120)
    assert sim.object_mask(APPLE).any()
    res = sim.step("PickupObject", object_id=APPLE)
    assert not res.success and "away" in res.error


def test_mask_resolves_by_highest_iou_ignoring_the_held_object(sim):
    apple = sim.object_mask(APPLE)
    mug = sim.object_mask(MUG)
    mixed = apple.copy()
    ys, xs = np.nonzero(mug)
    mixed[ys[: len(ys) // 4], xs[: len(xs) // 4]] = True  # mostly apple, a bit of mug
    assert sim.resolve_mask(mixed) == APPLE
    assert sim.resolve_mask(mug) == MUG
    assert sim.resolve_mask(np.zeros_like(mug)) is None


def test_heat_in_microwave(sim):
    assert sim.step("PickupObject", object_id=APPLE).success
    assert not sim.step("PutObject", receptacle_id=MICRO).success  # closed
    assert sim.step("OpenObject", object_id=MICRO).success
    assert sim.step("PutObject", receptacle_id=MICRO).success
    assert sim.obj(APPLE).parent == MICRO and sim.held is None
    assert sim.object_mask(APPLE).any()  # visible inside the open microwave
    assert sim.step("CloseObject", object_id=MICRO).success
    assert sim.step("ToggleObjectOn", object_id=MICRO).success
    assert APPLE in sim.state.heated
    assert not sim.step("ToggleObjectOn", object_id=MICRO).success  # already on


def test_slice_needs_a_knife_and_makes_alfred_ids(sim):
    res = sim.step("SliceObject", object_id=APPLE)
    assert not res.success and "Knife" in res.error
    assert sim.step("PickupObject", object_id=KNIFE).success
    assert sim.step("SliceObject", object_id=APPLE).success
    assert sim.obj(APPLE).removed
    pieces = [k for k in sim.scene.objects if k.startswith(APPLE + "|AppleSliced_")]
    assert len(pieces) == 8 and f"{APPLE}|AppleSliced_0" in pieces
    assert all(sim.obj(p).parent == sim.obj(APPLE).parent for p in pieces)


def test_a_loaf_is_cut_across_its_own_length_not_across_the_view(sim):
    # a loaf turned 90 degrees lies along x; the agent looks along +z, so across the view is x as
    # well: turn the agent instead so that across the view is z, and the pieces still run along x
    bread = "Bread|+00.10|+00.95|+00.80"
    s = sim.scene
    s.objects[bread] = obj(bread, "Bread", (0.1, 0.95, 0.8), (0.251, 0.091, 0.139), yaw=90.0,
                           parent="CounterTop|+00.00|+00.90|+01.00")
    assert sim.step("PickupObject", object_id=KNIFE).success
    sim.step("RotateRight")
    assert sim.pose.rotation == 90
    assert sim._SliceObject(sim.obj(bread)) == ""  # the rule itself (the loaf is now out of view)
    xs = [sim.obj(f"{bread}|BreadSliced_{i}").center for i in range(10)]
    assert all(abs(c[2] - 0.8) < 1e-9 for c in xs)  # all at the loaf's z
    assert all(np.diff([c[0] for c in xs]) < 0)  # numbered from its pose's far (+x) end


def test_clean_under_running_faucet(sim):
    assert sim.step("PickupObject", object_id=MUG).success
    sim.obj(MUG).is_dirty = True
    sim.step("RotateLeft")
    assert sim.step("PutObject", receptacle_id=BASIN).success, sim.visible_objects()
    assert sim.obj(MUG).parent == BASIN
    assert sim.step("ToggleObjectOn", object_id=FAUCET).success
    assert MUG in sim.state.cleaned and not sim.obj(MUG).is_dirty


def test_episode_ends_after_ten_failures(sim):
    for _ in range(10):
        assert not sim.step("MoveAhead").success
    assert sim.done
    res = sim.step("RotateLeft")
    assert not res.success and res.done


def test_unknown_action_is_an_error(sim):
    with pytest.raises(ValueError, match="unknown action 'Jump'"):
        sim.step("Jump")


def test_an_opened_drawer_slides_out_towards_the_agent_with_its_contents_and_back_when_closed():
    s = kitchen()
    drawer = "Drawer|+00.00|+00.70|+00.90"
    s.objects[drawer] = obj(drawer, "Drawer", (0.0, 0.7, 0.9), (0.5, 0.18, 0.3))
    s.objects["CD|+00.00|+00.62|+00.90"] = obj("CD|+00.00|+00.62|+00.90", "CD", (0.0, 0.625, 0.9), parent=drawer)
    sim = Simulator(s, width=120, height=120)
    before = {k: sim.obj(k).center.copy() for k in (drawer, "CD|+00.00|+00.62|+00.90")}
    assert sim.step("OpenObject", object_id=drawer).success
    for k, c in before.items():
        # the agent stands at z = 0: out along -z by 0.8 of the drawer's 0.3 m depth
        np.testing.assert_allclose(sim.obj(k).center - c, [0.0, 0.0, -0.24], atol=1e-9)
    assert sim.step("CloseObject", object_id=drawer).success
    for k, c in before.items():
        np.testing.assert_allclose(sim.obj(k).center, c, atol=1e-9)


def test_a_drawer_slides_along_its_depth_even_when_the_agent_faces_its_wide_side():
    # 0.3 m deep along x, 0.5 m wide along z, in front of an agent looking down +z: the agent's
    # offset is mostly along z, but a drawer only moves along its depth (never by its width)
    s = kitchen()
    drawer = "Drawer|+00.20|+00.70|+00.90"
    s.objects[drawer] = obj(drawer, "Drawer", (0.2, 0.7, 0.9), (0.3, 0.18, 0.5))
    sim = Simulator(s, width=120, height=120)
    c = sim.obj(drawer).center.copy()
    assert sim.step("OpenObject", object_id=drawer).success
    np.testing.assert_allclose(sim.obj(drawer).center - c, [-0.24, 0.0, 0.0], atol=1e-9)
