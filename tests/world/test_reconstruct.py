"""Reconstruction rules that keep what AI2-THOR shows visible: furniture cut back from objects
it does not hold, faucets standing on their sinks, and holders' leaning contents."""

from __future__ import annotations

import types

import numpy as np
import pytest

from stages.alfred.records import LowAction
from stages.world.objects import CENTER, type_info
from stages.world.reconstruct import (
    _center_from_anchor,
    _clear_sight_lines,
    _fixture_sight_lines,
    _segment_interval,
    _sight_lines,
    basins_hold_what_lies_in_sinks,
    clear_furniture_from_objects,
    clear_trajectory_sight_lines,
    end_cabinets_below_basins,
    fixture_from_id,
    free_what_is_taken_from_closed,
    grow_tubs_to_what_lies_at_their_floor,
    infer_containment,
    lift_above_floor,
    lower_containers_to_contents,
    open_tables_above_what_stands_under,
    settle_unsupported,
    stand_appliances_on_surfaces,
    stand_faucets_on_sinks,
)
from tests.world.kitchen import obj


def test_furniture_is_cut_back_from_an_object_it_does_not_hold():
    # Two cabinet doors share one interior: the cup stands in the left one, and the right box
    # reaches over it; the left (its parent) keeps its box.
    left = obj("Cabinet|-00.30|+00.30|+00.00", "Cabinet", (-0.25, 0.3, 0.0), (0.5, 0.6, 0.45), is_open=True)
    right = obj("Cabinet|+00.20|+00.30|+00.00", "Cabinet", (0.2, 0.3, 0.0), (0.5, 0.6, 0.45))
    cup = obj("Cup|-00.02|+00.05|+00.00", "Cup", (-0.02, 0.12, 0.0), (0.09, 0.13, 0.09), parent=left.object_id)
    objs = {o.object_id: o for o in (left, right, cup)}
    before = left.size.copy()
    clear_furniture_from_objects(objs)
    assert np.array_equal(left.size, before)
    assert right.lo[0] >= cup.hi[0] - 1e-9  # cut from the side that costs it least
    assert right.hi[0] == 0.45 and right.size[0] > 0.35 * 0.5


def test_furniture_keeps_its_box_when_the_cut_would_leave_too_little():
    table = obj("SideTable|+00.00|+00.00|+00.00", "SideTable", (0.0, 0.35, 0.0), (0.6, 0.7, 0.5))
    ball = obj("BasketBall|+00.00|+00.35|+00.00", "BasketBall", (0.0, 0.35, 0.0), (0.5, 0.6, 0.45))
    objs = {o.object_id: o for o in (table, ball)}
    clear_furniture_from_objects(objs)
    assert np.allclose(table.size, (0.6, 0.7, 0.5))


def test_a_wall_faucet_reaches_down_to_its_sink():
    sink = obj("Sink|-01.39|+00.98|+00.44", "Sink", (-1.39, 0.855, 0.44), (0.7, 0.25, 0.56))
    faucet = obj("Faucet|-01.39|+01.37|+00.17", "Faucet", (-1.39, 1.37, 0.17), (0.2, 0.16, 0.04))
    far = obj("Faucet|+03.00|+01.37|+00.17", "Faucet", (3.0, 1.37, 0.17), (0.2, 0.16, 0.04))
    objs = {o.object_id: o for o in (sink, faucet, far)}
    stand_faucets_on_sinks(objs)
    assert faucet.lo[1] == sink.hi[1] and faucet.hi[1] == pytest.approx(1.45)
    assert far.lo[1] == pytest.approx(1.37 - 0.08)  # no sink within reach: unchanged


def test_a_spoon_leaning_in_a_cup_is_in_the_cup():
    table = obj("DiningTable|-01.35|+00.01|+00.33", "DiningTable", (-1.35, 0.45, 0.33), (1.6, 0.88, 1.0))
    cup = obj("Cup|-00.99|+00.89|+00.15", "Cup", (-0.99, 0.96, 0.15), (0.09, 0.14, 0.09))
    spoon = obj("Spoon|-00.99|+00.89|+00.26", "Spoon", (-0.99, 0.896, 0.255), (0.03, 0.012, 0.18))
    beside = obj("Fork|-00.70|+00.89|+00.15", "Fork", (-0.70, 0.896, 0.15), (0.03, 0.017, 0.2))
    cup.static = spoon.static = beside.static = False
    objs = {o.object_id: o for o in (table, cup, spoon, beside)}
    infer_containment(objs)
    assert spoon.parent == cup.object_id
    assert beside.parent == table.object_id and cup.parent == table.object_id


def test_a_counter_does_not_overhang_the_garbage_can_below_it():
    counter = obj("CounterTop|+01.59|+00.95|+00.41", "CounterTop", (1.59, 0.925, 0.41), (1.6, 0.05, 0.7))
    on_it = obj("Mug|+01.30|+00.95|+00.30", "Mug", (1.3, 1.0, 0.2), (0.1, 0.1, 0.1), parent=counter.object_id)
    can = obj("GarbageCan|+01.65|+00.00|+00.68", "GarbageCan", (1.65, 0.22, 0.68), (0.36, 0.44, 0.3))
    shelf = obj("Cabinet|+01.65|+01.80|+00.50", "Cabinet", (1.65, 1.8, 0.5), (0.45, 0.6, 0.45))
    objs = {o.object_id: o for o in (counter, on_it, can, shelf)}
    clear_furniture_from_objects(objs)
    assert counter.hi[2] <= can.lo[2] + 1e-9 and counter.lo[2] == pytest.approx(0.06)  # cut back, not moved
    assert counter.lo[2] <= on_it.center[2] <= counter.hi[2]  # what stands on it keeps its support
    assert np.allclose(shelf.size, (0.45, 0.6, 0.45))  # only counters, sinks, drawers and shelves


def test_a_cabinet_box_goes_back_from_its_door_away_from_the_agent():
    # opened from x = -1.5 facing -x (rotation 270): the door is at the id's x, the box behind it
    cab = fixture_from_id("Cabinet|-02.41|+00.37|+02.91", [(-1.5, 2.75, 270, 30)], np.zeros((0, 4)))
    np.testing.assert_allclose(cab.hi[0], -2.41, atol=1e-9)
    assert cab.lo[0] < -2.8 and cab.lo[2] < 2.91 < cab.hi[2]
    # opened from z = 1.0 facing -z: it goes back along -z
    cab = fixture_from_id("Cabinet|-01.73|+00.39|+00.73", [(-1.75, 1.0, 180, 30)], np.zeros((0, 4)))
    np.testing.assert_allclose(cab.hi[2], 0.73, atol=1e-9)


def test_a_plate_just_below_a_cabinet_floor_lies_in_the_cabinet():
    cab = obj("Cabinet|+00.00|+00.50|+00.00", "Cabinet", (0.0, 0.5, 0.0), (0.45, 0.6, 0.45))
    plate = obj("Plate|+00.05|+00.13|+00.00", "Plate", (0.05, 0.135, 0.0), (0.24, 0.03, 0.24))
    far = obj("Plate|+01.00|+00.13|+00.00", "Plate", (1.0, 0.135, 0.0), (0.24, 0.03, 0.24))
    objs = {o.object_id: o for o in (cab, plate, far)}
    lower_containers_to_contents(objs)
    assert plate.parent == cab.object_id and cab.lo[1] < plate.lo[1] and cab.hi[1] == pytest.approx(0.8)
    assert far.parent is None


def test_a_tub_is_not_cut_back_from_the_cloth_lying_in_it():
    tub = obj("Bathtub|-01.41|00.00|+00.56", "Bathtub", (-1.41, 0.275, 0.56), (0.8, 0.55, 1.6))
    cloth = obj("Cloth|-01.72|+00.07|+00.34", "Cloth", (-1.72, 0.06, 0.34), (0.21, 0.02, 0.16))
    objs = {o.object_id: o for o in (tub, cloth)}
    clear_furniture_from_objects(objs)
    assert tub.lo[1] == pytest.approx(0.0) and np.allclose(tub.size, (0.8, 0.55, 1.6))


def test_a_microwave_stands_on_the_table_top_it_was_sunk_into_and_a_cloth_on_the_floor():
    table = obj("SideTable|+01.02|+01.24|+00.87", "SideTable", (1.02, 1.215, 0.87), (0.5, 0.05, 0.6))
    micro = obj("Microwave|+01.16|+01.19|+00.85", "Microwave", (1.16, 1.19 + 0.173, 0.85), (0.32, 0.346, 0.64))
    objs = {o.object_id: o for o in (table, micro)}
    stand_appliances_on_surfaces(objs)
    assert micro.lo[1] == pytest.approx(1.24, abs=0.002)
    cloth = obj("Cloth|+00.71|00.00|-02.75", "Cloth", (0.71, 0.0, -2.75), (0.16, 0.02, 0.21))
    cloth.static = False
    lift_above_floor({cloth.object_id: cloth})
    assert 0.0 < cloth.lo[1] < 0.01


def test_what_is_picked_up_before_its_closed_cabinet_is_opened_was_not_in_it():
    cab = obj("Cabinet|-00.79|+01.53|-01.92", "Cabinet", (-0.79, 1.53, -1.92), (0.3, 0.6, 0.45))
    key = obj("KeyChain|-00.87|+01.35|-02.07", "KeyChain", (-0.87, 1.36, -2.07), parent=cab.object_id)
    cup = obj("Cup|-00.75|+01.35|-01.90", "Cup", (-0.75, 1.4, -1.9), parent=cab.object_id)
    objs = {o.object_id: o for o in (cab, key, cup)}

    def act(name, oid):
        return LowAction(high_idx=0, action=name, discrete=name, object_id=oid, receptacle_object_id=None)

    apple = obj("Apple|-00.75|+01.35|-02.00", "Apple", (-0.75, 1.4, -2.0), parent=cab.object_id)
    objs[apple.object_id] = apple
    traj = types.SimpleNamespace(low_actions=[act("PickupObject", key.object_id),
                                              act("PickupObject", apple.object_id + "|AppleSliced_2"),
                                              act("OpenObject", cab.object_id), act("PickupObject", cup.object_id)])
    free_what_is_taken_from_closed(objs, traj, {})
    assert key.parent is None and apple.parent is None  # taken (a piece of it) while the cabinet was closed
    assert cup.parent == cab.object_id  # taken after opening it


def test_a_vanity_cabinet_ends_below_the_sink_basin_above_it():
    basin = obj("Sink|-01.83|+00.69|+02.78|SinkBasin", "SinkBasin", (-1.83, 0.58, 2.6), (0.5, 0.18, 0.45))
    cab = obj("Cabinet|-01.61|+00.31|+02.49", "Cabinet", (-1.84, 0.31, 2.56), (0.45, 0.6, 0.32))
    objs = {o.object_id: o for o in (basin, cab)}
    end_cabinets_below_basins(objs)
    assert cab.hi[1] == pytest.approx(basin.lo[1]) and cab.lo[1] == pytest.approx(0.01)


def test_a_table_top_is_cut_back_from_what_stands_below_its_edge_but_not_halved():
    desk = obj("Desk|+01.58|00.00|+00.39", "Desk", (1.58, 0.69, 0.39), (0.7, 0.05, 1.4))
    ball = obj("BasketBall|+01.51|+00.12|-00.11", "BasketBall", (1.51, 0.12, -0.11), (0.21, 0.21, 0.2))
    mid = obj("Box|+01.58|+00.12|+00.39", "Box", (1.58, 0.15, 0.39), (0.3, 0.3, 0.3))
    ball.static = mid.static = False
    clear_furniture_from_objects({o.object_id: o for o in (desk, ball)})
    assert desk.lo[2] == pytest.approx(ball.hi[2]) and desk.hi[2] == pytest.approx(1.09)  # its front edge
    table = obj("SideTable|+00.00|+00.70|+00.00", "SideTable", (1.58, 0.69, 0.39), (0.7, 0.05, 1.4))
    clear_furniture_from_objects({o.object_id: o for o in (table, mid)})
    assert np.allclose(table.size, (0.7, 0.05, 1.4))  # a cut would leave less than 60% of it


def test_a_spoon_leaning_in_a_mug_sunk_into_its_table_rises_with_the_mug():
    # FloorPlan28's numbers: the mug's pose is 4 cm below our side-table top; the mug comes first
    # (raised onto the table before the spoon is looked at, the spoon would be left behind).
    table = obj("SideTable|-04.07|+00.73|-00.31", "SideTable", (-4.07, 0.38, -0.31), (0.6, 0.7, 0.5))
    mug = obj("Mug|-04.06|+00.69|-00.13", "Mug", (-4.0625, 0.732, -0.126), (0.101, 0.092, 0.09))
    spoon = obj("Spoon|-04.12|+00.69|-00.13", "Spoon", (-4.122, 0.698, -0.126), (0.18, 0.012, 0.03))
    mug.static = spoon.static = False
    objs = {o.object_id: o for o in (table, mug, spoon)}
    infer_containment(objs)
    assert spoon.parent == mug.object_id and mug.parent == table.object_id
    assert mug.lo[1] == pytest.approx(0.732, abs=1e-3)  # rests on the table top
    assert spoon.lo[1] - mug.lo[1] == pytest.approx(0.692 - 0.686, abs=1e-6)  # lifted with it


def test_a_paper_towel_roll_pose_is_its_middle_so_it_stands_on_the_counter():
    counter = obj("CounterTop|-00.33|+00.95|+04.62", "CounterTop", (-0.33, 0.875, 4.62), (1.6, 0.05, 0.7))
    info = type_info("PaperTowelRoll")
    assert info.anchor == CENTER
    centre = _center_from_anchor((-0.33, 1.03, 4.62), np.array(info.extent), info.anchor)
    roll = obj("PaperTowelRoll|-00.33|+01.03|+04.62", "PaperTowelRoll", centre)
    roll.static = False
    objs = {o.object_id: o for o in (counter, roll)}
    infer_containment(objs)
    assert roll.parent == counter.object_id and roll.lo[1] == pytest.approx(0.90, abs=0.01)


def test_what_lies_on_a_sink_lies_in_its_basin():
    sink = obj("Sink|-01.84|+00.73|+00.34", "Sink", (-1.84, 0.605, 0.34), (0.7, 0.25, 0.55))
    basin = obj("Sink|-01.84|+00.73|+00.34|SinkBasin", "SinkBasin", (-1.79, 0.61, 0.34), (0.22, 0.18, 0.45))
    potato = obj("Potato|-01.86|+00.74|+00.21", "Potato", (-1.857, 0.752, 0.21), parent=sink.object_id)
    cup = obj("Cup|+00.00|+00.90|+00.00", "Cup", (0.0, 0.97, 0.0), parent=None)
    potato.static = cup.static = False
    objs = {o.object_id: o for o in (sink, basin, potato, cup)}
    basins_hold_what_lies_in_sinks(objs)
    assert potato.parent == basin.object_id and cup.parent is None


def test_a_loose_object_just_past_a_cut_back_table_edge_lies_on_the_table():
    table = obj("SideTable|+01.02|+01.24|+00.87", "SideTable", (1.02, 1.215, 0.87), (0.5, 0.05, 0.6))
    tomato = obj("Tomato|+01.28|+01.24|+01.25", "Tomato", (1.276, 1.241, 1.254), (0.104, 0.057, 0.104))
    far = obj("Apple|+02.00|+01.24|+01.25", "Apple", (2.0, 1.28, 1.25))
    floor = obj("Cloth|+01.20|+00.00|+01.20", "Cloth", (1.2, 0.01, 1.2))
    for o in (tomato, far, floor):
        o.static = False
    objs = {o.object_id: o for o in (table, tomato, far, floor)}
    before = tomato.center.copy()
    settle_unsupported(objs)
    assert tomato.parent == table.object_id and np.array_equal(tomato.center, before)  # held, not moved
    assert far.parent is None and floor.parent is None  # too far away; on the floor



def test_a_wall_cabinet_is_cut_back_from_what_stands_on_the_counter_below_its_front_edge():
    # FloorPlan30's numbers: a wall cabinet's box, centred on its door id, reaches over the potato
    wall = obj("Cabinet|+02.82|+01.77|-01.05", "Cabinet", (2.82, 1.77, -1.05), (0.45, 0.6, 0.45))
    base = obj("Cabinet|+02.82|+00.37|-01.05", "Cabinet", (2.82, 0.37, -1.05), (0.45, 0.6, 0.45))
    counter = obj("CounterTop|+02.80|+00.95|-01.00", "CounterTop", (2.8, 0.885, -1.0), (0.7, 0.05, 1.6))
    potato = obj("Potato|+03.04|+00.94|-00.90", "Potato", (3.04, 0.94, -0.90), (0.066, 0.041, 0.102),
                 parent=counter.object_id)
    potato.static = False
    high = obj("Cabinet|+02.82|+01.95|-00.95", "Cabinet", (2.82, 1.95, -0.95), (0.45, 0.6, 0.45))
    objs = {o.object_id: o for o in (wall, base, counter, potato, high)}
    clear_furniture_from_objects(objs)
    assert wall.hi[0] <= potato.lo[0] + 1e-9 or wall.lo[2] >= potato.hi[2] - 1e-9  # no longer over it
    assert np.allclose(base.size, (0.45, 0.6, 0.45))  # a base cabinet below the counter is not cut
    assert np.allclose(high.size, (0.45, 0.6, 0.45))  # nor one hung high above the agent's view


def test_a_vanity_drawer_goes_down_below_the_sink_basin_floor():
    # FloorPlan421's numbers: the soap put in the basin lay inside the drawer's box
    basin = obj("Sink|-00.30|+00.81|+01.73|SinkBasin", "SinkBasin", (-0.30, 0.69, 1.8), (0.45, 0.18, 0.41))
    drawer = obj("Drawer|-00.32|+00.62|+01.98", "Drawer", (-0.32, 0.62, 1.98), (0.5, 0.18, 0.3))
    objs = {o.object_id: o for o in (basin, drawer)}
    end_cabinets_below_basins(objs)
    assert drawer.hi[1] == pytest.approx(basin.lo[1]) and drawer.size[1] == pytest.approx(0.18)


def test_a_desk_is_only_its_top_where_a_ball_stands_under_it():
    # FloorPlan320's numbers: the ball under the desk's front is seen between its legs
    desk = obj("Desk|+01.58|00.00|+00.39", "Desk", (1.58, 0.4925, 0.39), (0.7, 0.439, 1.4))
    ball = obj("BasketBall|+01.51|+00.12|-00.11", "BasketBall", (1.51, 0.065, -0.106), (0.209, 0.111, 0.198))
    dresser = obj("Dresser|+03.00|00.00|+00.39", "Dresser", (3.0, 0.45, 0.39), (0.7, 0.9, 0.6))
    under = obj("Box|+03.00|+00.10|+00.39", "Box", (3.0, 0.1, 0.39), (0.3, 0.2, 0.3))
    ball.static = under.static = False
    objs = {o.object_id: o for o in (desk, ball, dresser, under)}
    open_tables_above_what_stands_under(objs)
    assert desk.hi[1] == pytest.approx(0.712) and desk.size[1] == pytest.approx(0.06)
    assert np.allclose(dresser.size, (0.7, 0.9, 0.6))  # a chest of drawers is closed below


def test_a_cloth_lying_low_just_past_a_tubs_guessed_box_lies_in_the_grown_tub():
    # FloorPlan415's numbers
    tub = obj("Bathtub|-02.10|+00.53|-00.83", "Bathtub", (-2.1, 0.275, -0.83), (0.8, 0.55, 1.6))
    basin = obj("Bathtub|-02.10|+00.53|-00.83|BathtubBasin", "BathtubBasin", (-2.1, 0.25, -0.83), (0.65, 0.5, 1.4))
    cloth = obj("Cloth|-02.59|+00.09|-00.39", "Cloth", (-2.5875, 0.0775, -0.392), (0.161, 0.017, 0.212))
    far = obj("Cloth|-03.50|+00.09|-00.39", "Cloth", (-3.5, 0.0775, -0.39), (0.161, 0.017, 0.212))
    cloth.static = far.static = False
    objs = {o.object_id: o for o in (tub, basin, cloth, far)}
    grow_tubs_to_what_lies_at_their_floor(objs)
    assert cloth.parent == basin.object_id and far.parent is None
    assert basin.lo[0] <= cloth.lo[0] and tub.lo[0] <= cloth.lo[0] and basin.hi[0] == pytest.approx(-1.775)


def test_a_cabinet_hung_just_above_a_counter_is_cut_back_from_the_sponge_below_it():
    # FloorPlan414's numbers: a mirror cabinet whose box starts 3 cm above what lies under it
    cab = obj("Cabinet|-02.41|+01.26|+02.91", "Cabinet", (-2.635, 1.26, 2.91), (0.45, 0.6, 0.45))
    sponge = obj("DishSponge|-02.53|+00.93|+02.82", "DishSponge", (-2.53, 0.938, 2.82), (0.071, 0.017, 0.136))
    sponge.static = False
    objs = {o.object_id: o for o in (cab, sponge)}
    clear_furniture_from_objects(objs)
    assert cab.hi[0] <= sponge.lo[0] + 1e-9 or cab.lo[0] >= sponge.hi[0] - 1e-9 \
        or cab.hi[2] <= sponge.lo[2] + 1e-9 or cab.lo[2] >= sponge.hi[2] - 1e-9


def _crosses(o, cam, end) -> bool:
    return _segment_interval(np.asarray(cam, float), np.asarray(end, float), o.lo, o.hi) is not None


def test_a_shelf_under_a_cabinet_is_cleared_along_the_experts_line_of_sight():
    # The expert stood 0.7 m in front of a hung cabinet and picked up a candle on the shelf below
    # it: our 0.6 m cabinet box hides it; the box is cut back from its underside or its front, by
    # the least share that clears the line, and the candle is seen.
    cab = obj("Cabinet|-02.41|+01.26|+02.91", "Cabinet", (-2.635, 1.26, 2.91), (0.45, 0.6, 0.45))
    cam, candle = np.array([-1.75, 1.575, 2.9]), np.array([-2.6, 0.94, 2.85])
    objs = {cab.object_id: cab}
    assert _crosses(cab, cam, candle)
    before = cab.size.copy()
    _clear_sight_lines(objs, np.array([[*cam, *candle]]))
    assert not _crosses(cab, cam, candle - 0.02 * (candle - cam) / np.linalg.norm(candle - cam))
    lost = 1 - np.prod(cab.size) / np.prod(before)
    assert 0 < lost <= 0.5


def test_a_line_of_sight_into_a_container_or_a_cut_of_more_than_half_changes_nothing():
    # A mug inside a closed cabinet's box (its contents move when it opens) says nothing about it,
    # nor about a counter in front; a line that only clears by cutting away most of a box leaves it.
    cab = obj("Cabinet|+00.00|+00.40|+01.00", "Cabinet", (0.0, 0.4, 1.0), (0.5, 0.6, 0.5))
    counter = obj("CounterTop|+00.00|+00.90|+00.50", "CounterTop", (0.0, 0.45, 0.5), (0.6, 0.9, 0.3))
    objs = {o.object_id: o for o in (cab, counter)}
    cam = np.array([0.0, 1.575, -0.5])
    before = {k: (o.lo.copy(), o.hi.copy()) for k, o in objs.items()}
    _clear_sight_lines(objs, np.array([[*cam, 0.0, 0.3, 1.0]]))  # the mug in the cabinet
    _clear_sight_lines(objs, np.array([[*cam, 0.0, 0.05, 0.7]]))  # a ball low behind the counter's full height
    for k, o in objs.items():
        assert np.allclose(o.lo, before[k][0]) and np.allclose(o.hi, before[k][1])


def test_sight_lines_come_from_interactions_with_objects_not_yet_moved():
    # Init at (0, 0) facing +z; pick up the apple (line), put it down, pick it up again (moved: no
    # line); a put onto a fixture and navigation give none.
    def act(a, **kw):
        return {"api_action": {"action": a, **kw}}

    doc = {"scene": {"init_action": {"x": 0.0, "z": 0.0, "y": 0.9, "rotation": 0, "horizon": 30}},
           "plan": {"low_actions": [act("MoveAhead"), act("PickupObject", objectId="Apple|+00.00|+00.95|+00.90"),
                                    act("PutObject", objectId="Apple|+00.00|+00.95|+00.90",
                                        receptacleObjectId="CounterTop|+00.00|+00.90|+01.00"),
                                    act("RotateRight"), act("PickupObject", objectId="Apple|+00.00|+00.95|+00.90")]}}
    lines = list(_sight_lines(doc))
    assert len(lines) == 1
    cx, cy, cz, tx, ty, tz = lines[0]
    assert (cx, cz) == (0.0, 0.25) and cy == pytest.approx(0.9 + 0.675)
    assert (tx, tz) == (0.0, 0.9) and ty == pytest.approx(0.95)  # an apple's pivot is its centre


def test_a_fixture_an_expert_opened_is_seen_past_the_dresser_top_above_it():
    # A low drawer opened from 0.9 m away: the dresser's top slab reaches out over its front, so the
    # line to the middle of the drawer's front crosses it; the slab goes back from the expert.
    drawer = obj("Drawer|+00.00|+00.20|+00.00", "Drawer", (0.0, 0.2, 0.0), (0.5, 0.2, 0.4))
    top = obj("Dresser|+00.00|+00.00|+00.00", "Dresser", (0.0, 0.33, -0.05), (0.9, 0.06, 0.6))
    objs = {o.object_id: o for o in (drawer, top)}
    lines = _fixture_sight_lines(objs, {drawer.object_id: [(0.0, -0.9, 0, 60)]}, 0.9)
    assert lines.shape == (1, 6) and np.allclose(lines[0, 3:], (0.0, 0.2, -0.2))  # its face's middle
    assert _crosses(top, lines[0, :3], lines[0, 3:])
    _clear_sight_lines(objs, lines, skip_in_openable=False)
    assert not _crosses(top, lines[0, :3], lines[0, 3:] - 0.02 * (lines[0, 3:] - lines[0, :3]) / np.linalg.norm(lines[0, 3:] - lines[0, :3]))
    assert top.lo[2] > -0.35 and top.size[2] >= 0.3 and np.allclose(drawer.size, (0.5, 0.2, 0.4))


def _traj(*actions):
    lows = [types.SimpleNamespace(api={"action": a, **kw}, action=a, object_id=kw.get("objectId"),
                                  receptacle_object_id=kw.get("receptacleObjectId")) for a, kw in actions]
    return types.SimpleNamespace(scene=types.SimpleNamespace(
        init_action={"x": 0.0, "z": 0.0, "y": 0.9, "rotation": 0, "horizon": 45}), low_actions=lows)


def test_a_statue_in_front_of_the_keychain_the_expert_picked_up_is_cut_back():
    # The expert at (0, 0) picks up the keychain 0.7 m ahead; our typical statue box before it hides
    # it and is cut back (at most by half); once the statue was moved, it says nothing about it.
    info = type_info("KeyChain")
    key = obj("KeyChain|+00.05|+00.90|+00.70", "KeyChain",
              _center_from_anchor((0.05, 0.9, 0.7), np.array(info.extent), info.anchor))
    key.static = False
    statue = obj("Statue|+00.00|+00.90|+00.55", "Statue", (0.0, 1.045, 0.55), (0.17, 0.29, 0.15))
    statue.static = False
    objs = {o.object_id: o for o in (key, statue)}
    picks = ("PickupObject", {"objectId": key.object_id})
    cam = np.array([0.0, 0.9 + 0.675, 0.0])
    assert _crosses(statue, cam, key.center)
    before = statue.size.copy()
    moved_first = _traj(("PickupObject", {"objectId": statue.object_id}),
                        ("PutObject", {"objectId": statue.object_id, "receptacleObjectId": "Shelf|+00.00|+00.80|+01.00"}), picks)
    clear_trajectory_sight_lines(objs, moved_first, {})
    assert np.allclose(statue.size, before)
    clear_trajectory_sight_lines(objs, _traj(picks), {})
    assert not _crosses(statue, cam, key.center - 0.02 * (key.center - cam) / np.linalg.norm(key.center - cam))
    assert 0 < 1 - np.prod(statue.size) / np.prod(before) <= 0.5


def test_a_garbage_can_is_not_cut_away_from_what_stands_in_it():
    # The line to a ball behind a garbage can is cleared most cheaply by cutting the can's back; an
    # egg lying at the back of the can in some trajectory keeps it (open-topped holders keep what
    # the floor plan's objects stand in); without such a point the back goes.
    line = np.array([[0.0, 1.575, -0.3, 0.02, 0.03, 0.9]])
    egg = np.array([[0.05, 0.07, 0.65]])
    for keep, holds in ((None, False), (egg, True)):
        can = obj("GarbageCan|+00.00|+00.00|+00.50", "GarbageCan", (0.0, 0.2, 0.5), (0.35, 0.4, 0.35))
        _clear_sight_lines({can.object_id: can}, line, keep=keep)
        assert bool(np.all((egg >= can.lo) & (egg <= can.hi))) == holds


def test_what_the_trajectory_handles_itself_keeps_its_box():
    # The same statue as above, but the trajectory later picks it up: it is to be seen, not cut.
    info = type_info("KeyChain")
    key = obj("KeyChain|+00.05|+00.90|+00.70", "KeyChain",
              _center_from_anchor((0.05, 0.9, 0.7), np.array(info.extent), info.anchor))
    statue = obj("Statue|+00.00|+00.90|+00.55", "Statue", (0.0, 1.045, 0.55), (0.17, 0.29, 0.15))
    key.static = statue.static = False
    before = statue.size.copy()
    traj = _traj(("PickupObject", {"objectId": key.object_id}),
                 ("PutObject", {"objectId": key.object_id, "receptacleObjectId": "Shelf|+00.00|+00.80|+01.00"}),
                 ("PickupObject", {"objectId": statue.object_id}))
    clear_trajectory_sight_lines({o.object_id: o for o in (key, statue)}, traj, {})
    assert np.allclose(statue.size, before)


def test_a_leave_one_out_index_drops_only_that_trajectorys_lines():
    from stages.world.reconstruct import FloorPlanIndex

    a, b = np.array([[0.0, 1.5, 0.0, 1.0, 0.9, 1.0]]), np.array([[0.0, 1.5, 0.0, -1.0, 0.9, 1.0]])
    idx = FloorPlanIndex("FloorPlan1", frozenset(), (0, 1, 0, 1), {}, np.zeros((0, 4)),
                         sight_lines=np.unique(np.concatenate([a, b]), axis=0),
                         sight_lines_by_task={"trial_a": a, "trial_b": b})
    np.testing.assert_array_equal(idx.sight_lines_without("trial_a"), b)
    np.testing.assert_array_equal(idx.sight_lines_without("trial_b"), a)
    assert len(idx.sight_lines_without(None)) == 2 and len(idx.sight_lines_without("trial_other")) == 2
    lonely = FloorPlanIndex("FloorPlan1", frozenset(), (0, 1, 0, 1), {}, np.zeros((0, 4)), sight_lines=a,
                            sight_lines_by_task={"trial_a": a})
    assert lonely.sight_lines_without("trial_a").shape == (0, 6)


def test_a_leave_one_out_scene_is_cut_only_by_the_other_trajectories(alfred_root, monkeypatch):
    from stages.alfred.reader import iter_split, locate
    from stages.world import reconstruct as R

    root = locate(alfred_root)
    traj = next(iter_split(root, "valid_seen"))
    json_dir, layouts_dir = R._resolve_root(root.root, traj)
    idx = R.floor_plan_index(str(json_dir), str(layouts_dir), traj.scene.floor_plan, traj.scene.scene_num)
    own = idx.sight_lines_by_task[traj.task_id]
    assert len(own) > 0
    union = np.unique(np.concatenate(list(idx.sight_lines_by_task.values())), axis=0)
    np.testing.assert_array_equal(union, idx.sight_lines)

    seen: list[np.ndarray] = []
    real = R._clear_sight_lines

    def recording(objs, lines, *args, **kwargs):
        seen.append(np.asarray(lines))
        return real(objs, lines, *args, **kwargs)

    monkeypatch.setattr(R.sight_lines, "_clear_sight_lines", recording)  # where the rules look it up
    R._static_objects.cache_clear()
    R.load_alfred_scene(traj, root.root, own_sight_lines=False)
    others = {tuple(r) for k, v in idx.sight_lines_by_task.items() if k != traj.task_id for r in v}
    assert {tuple(r) for r in seen[0]} == others  # the floor plan's cut: every other trajectory's lines
    only_own = {tuple(r) for r in own} - others
    assert only_own  # this trajectory has lines of its own, so leaving them out is observable
    assert not any(tuple(r) in only_own for lines in seen for r in lines)
    R._static_objects.cache_clear()
