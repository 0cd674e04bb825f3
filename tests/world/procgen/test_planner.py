"""Unit checks of the planner's grid search and the generator's geometry."""

from __future__ import annotations

import pytest

from stages.world.procgen.geometry import Box, Pose, project_bbox, view_of
from stages.world.procgen.rooms import generate_floor_plan
from stages.world.procgen.tasks import PlanError, bfs_path


def _run(cells, start, acts):
    i, j, r = start
    step = {0: (0, 1), 90: (1, 0), 180: (0, -1), 270: (-1, 0)}
    for a in acts:
        if a == "MoveAhead":
            i, j = i + step[r][0], j + step[r][1]
            assert (i, j) in cells
        else:
            r = (r + (90 if a == "RotateRight" else -90)) % 360
    return i, j, r


def test_bfs_reaches_goal_by_shortest_path():
    cells = {(i, j) for i in range(5) for j in range(5)} - {(2, 1), (2, 2), (2, 3)}
    acts = bfs_path(cells, (0, 2, 90), (4, 2, 90))
    assert _run(cells, (0, 2, 90), acts) == (4, 2, 90)
    assert acts.count("MoveAhead") == 8  # around the wall: 2 down + 4 across + 2 up
    with pytest.raises(PlanError):
        bfs_path({(0, 0)}, (0, 0, 0), (3, 3, 0))


def test_view_and_bbox_of_a_box_ahead():
    box = Box(0.0, 0.9, 0.75, 0.2, 0.1, 0.2)  # on a counter 0.75 m ahead
    v = view_of(box, 0, 0, 0)
    assert v is not None and v[0] in (30, 45)
    assert view_of(box, 0, 0, 180) is None  # behind
    assert view_of(Box(0.0, 0.9, 3.0, 0.2, 0.1, 0.2), 0, 0, 0) is None  # out of reach
    bbox, point = project_bbox(box, Pose(0, 0, 0, v[0]))
    assert 100 < point[0] < 200 and bbox[0] < bbox[2] and bbox[1] < bbox[3]


def test_floor_plans_are_reproducible_and_furnished():
    a = generate_floor_plan("kitchen", 1, 7)
    b = generate_floor_plan("kitchen", 1, 7)
    assert a.openable_json() == b.openable_json() and a.cells == b.cells
    types = {s.object_type for s in a.statics}
    assert {"CounterTop", "Fridge", "Microwave", "SinkBasin", "Faucet"} <= types
    bath = generate_floor_plan("bathroom", 1, 7)
    assert "Toilet" in {s.object_type for s in bath.statics}
    assert a.scene_num == 1001 and bath.scene_num == 1401


def test_objects_rest_where_such_objects_go():
    import random

    from stages.world.procgen.tasks import populate
    from stages.world.procgen.vocab import PARENT_ONLY, PLACES

    fp = generate_floor_plan("kitchen", 2, 5)
    objs = populate(fp, random.Random(0), [("Mug", None), ("Apple", None)], 20)
    assert len(objs) >= 15
    for m in objs:
        t = m.parent.object_type
        assert t in PLACES[m.object_type] or m.object_type in PARENT_ONLY.get(t, ()), (m.object_type, t)
        if m.parent.inside:  # inside a container: within its box
            assert all(m.parent.box.lo[k] - 1e-6 <= m.box.lo[k] and m.box.hi[k] <= m.parent.box.hi[k] + 1e-6
                       for k in range(3)), (m.object_type, t)
        else:  # resting on the top surface
            assert abs(m.box.lo[1] - m.parent.box.hi[1]) < 0.011, (m.object_type, t)
    boxes = [m.box for m in objs]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
