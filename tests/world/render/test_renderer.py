"""The renderer against geometry worked out by hand: occlusion, ids, depth, conventions, state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stages.world.render import Renderer, overlay
from stages.world.render.camera import CAMERA_HEIGHT
from stages.world.scene import AgentPose, Scene, WorldObject

W, H = 64, 48


def box(oid: str, center, size, **kw) -> WorldObject:
    return WorldObject(oid, oid.split("|")[0], np.array(center, float), np.array(size, float), **kw)


def scene_of(*objs: WorldObject, bounds=(-5.0, 5.0, -5.0, 5.0)) -> Scene:
    return Scene("FloorPlanTest", set(), {o.object_id: o for o in objs}, bounds, ceiling=3.0)


@pytest.fixture(scope="module")
def r() -> Renderer:
    return Renderer(width=W, height=H, fov=60.0)


# The camera sits at (x, y + CAMERA_HEIGHT, z): with pose y = AGENT_Y it is at height 1.5.
AGENT_Y = 1.5 - CAMERA_HEIGHT
POSE = AgentPose(0.0, 0.0, 0, 0, y=AGENT_Y)
EYE = np.array([0.0, 1.5, 0.0])


def reference(scene: Scene, right, up, fwd, eye, w=W, h=H, fov=60.0, near=1e-3):
    """Instance and z-depth by brute force: every box slab-tested for every pixel (front faces);
    an entry nearer than ``near`` (the renderer's: the camera is at or in the box) is no hit."""
    f = (w / 2) / math.tan(math.radians(fov) / 2)
    u = (np.arange(w) + 0.5 - w / 2) / f
    v = (np.arange(h) + 0.5 - h / 2) / f
    d = fwd + u[None, :, None] * right - v[:, None, None] * up  # (H, W, 3)
    best = np.full((h, w), np.inf)
    ids = np.full((h, w), -1)
    objs = list(scene.objects.values())
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, o in enumerate(objs):
            t1 = (o.lo - eye) / d
            t2 = (o.hi - eye) / d
            tn = np.nanmax(np.minimum(t1, t2), axis=-1)
            tf = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (tf >= tn) & (tn > near) & (tn < best)
            best[hit] = tn[hit]
            ids[hit] = i
    return ids, best, [o.object_id for o in objs]


def thor_basis(rotation: int, horizon: int):
    """right, up, forward of AI2-THOR's camera (yaw clockwise from +z seen from above, pitch down)."""
    th, h = math.radians(rotation), math.radians(horizon)
    fwd = np.array([math.sin(th) * math.cos(h), -math.sin(h), math.cos(th) * math.cos(h)])
    up = np.array([math.sin(th) * math.sin(h), math.cos(h), math.cos(th) * math.sin(h)])
    right = np.array([math.cos(th), 0.0, -math.sin(th)])
    return right, up, fwd


@pytest.mark.parametrize(("rotation", "horizon"), [(0, 0), (0, 30), (90, -30), (180, 60), (270, 15), (45, 30)])
def test_instances_and_depth_match_brute_force(r, rotation, horizon):
    s = scene_of(
        box("Apple|a", (0.1, 1.4, 1.5), (0.2, 0.2, 0.2)),
        box("CounterTop|c", (0.0, 0.45, 2.0), (3.0, 0.9, 0.6)),
        box("Fridge|f", (-1.2, 0.9, 3.0), (0.8, 1.8, 0.8)),
        box("Vase|v", (0.6, 1.0, 1.9), (0.1, 0.2, 0.1)),
        box("Shelf|s", (1.5, 1.0, -1.0), (0.4, 2.0, 2.0)),
        box("Chair|h", (-1.0, 0.5, -2.0), (0.5, 1.0, 0.5)),
        # A long counter beside the camera, reaching behind it: it straddles the image plane.
        box("DiningTable|d", (0.7, 0.5, 0.0), (0.5, 1.0, 6.0)),
    )
    f = r.render(s, AgentPose(0.0, 0.0, rotation, horizon, y=AGENT_Y))
    ids, best, order = reference(s, *thor_basis(rotation, horizon), EYE)
    got = np.array([order.index(f.object_ids[i]) if i >= 0 else -1 for i in f.instance.ravel()]).reshape(H, W)
    obj = ids >= 0
    # Pixels whose ray grazes an edge may go either way; everything else must agree exactly.
    assert (got == ids).mean() > 0.995
    agree = obj & (got == ids)
    np.testing.assert_allclose(f.depth[agree], best[agree], rtol=1e-5)
    assert set(f.object_ids) == {order[i] for i in np.unique(ids[obj])}


def test_nearer_box_occludes_farther_and_depth_is_z_depth(r):
    near = box("Book|near", (0.0, 1.5, 2.0), (0.4, 0.4, 0.2))  # front face at z = 1.9
    far = box("Painting|far", (0.0, 1.5, 4.0), (4.0, 3.0, 0.2))  # front face at z = 3.9
    f = r.render(scene_of(near, far), POSE)
    c = f.instance[H // 2, W // 2]
    assert f.object_ids[c] == "Book|near"
    assert f.depth[H // 2, W // 2] == pytest.approx(1.9, abs=1e-5)
    # A pixel off to the side sees the far box; z-depth is 3.9 there too (not the ray length).
    assert f.instance[H // 2, 8] >= 0 and f.object_ids[f.instance[H // 2, 8]] == "Painting|far"
    assert f.depth[H // 2, 8] == pytest.approx(3.9, abs=1e-5)
    # Removing the near box shows the far one behind it.
    near.removed = True
    f2 = r.render(scene_of(near, far), POSE)
    assert f2.object_ids == ["Painting|far"]
    assert f2.depth[H // 2, W // 2] == pytest.approx(3.9, abs=1e-5)


def test_room_is_minus_one_with_wall_floor_and_ceiling_depths(r):
    s = scene_of(bounds=(-2.0, 2.0, -2.0, 3.0))
    f = r.render(s, POSE)
    assert (f.instance == -1).all() and f.object_ids == []
    # (The room is drawn 1 mm outside its bounds, so that boxes lying on it win ties.)
    assert f.depth[H // 2, W // 2] == pytest.approx(3.0, abs=2e-3)  # the wall at z = 3
    down = r.render(s, AgentPose(0.0, 0.0, 0, 90, y=AGENT_Y))
    assert down.depth[H // 2, W // 2] == pytest.approx(1.5, abs=2e-3)  # the floor, 1.5 m below
    up = r.render(s, AgentPose(0.0, 0.0, 0, -90, y=AGENT_Y))
    assert up.depth[H // 2, W // 2] == pytest.approx(1.5, abs=2e-3)  # the ceiling at 3.0
    # Floor, wall and ceiling have their own colours.
    assert not np.array_equal(f.rgb[H // 2, W // 2], down.rgb[H // 2, W // 2])
    assert not np.array_equal(up.rgb[H // 2, W // 2], down.rgb[H // 2, W // 2])


@pytest.mark.parametrize(("rotation", "where"), [(0, (0, 2)), (90, (2, 0)), (180, (0, -2)), (270, (-2, 0))])
def test_rotation_faces_thor_headings(r, rotation, where):
    target = box("Apple|t", (where[0], 1.5, where[1]), (0.3, 0.3, 0.3))
    f = r.render(scene_of(target), AgentPose(0.0, 0.0, rotation, 0, y=AGENT_Y))
    assert f.object_ids == ["Apple|t"]
    assert f.instance[H // 2, W // 2] == 0


def test_right_turn_is_clockwise_from_above_and_horizon_down(r):
    # Facing +z (rotation 0), an object at +x is on the right of the image; after RotateRight
    # (rotation 90, facing +x) it is straight ahead.
    s = scene_of(box("Apple|x", (1.2, 1.5, 2.0), (0.2, 0.2, 0.2)))
    f = r.render(s, POSE)
    x0, _, x1, _ = f.boxes[0]
    assert x0 > W // 2
    # Facing +x, something at -z is on the right (clockwise seen from above, x right / z up).
    f90 = r.render(scene_of(box("Apple|z", (2.0, 1.5, -1.2), (0.2, 0.2, 0.2))), AgentPose(0.0, 0.0, 90, 0, y=AGENT_Y))
    assert f90.boxes[0][0] > W // 2
    # A positive horizon looks down: an object below eye level moves up in the image.
    low = scene_of(box("Apple|l", (0.0, 0.8, 2.0), (0.2, 0.2, 0.2)))
    level, down = r.render(low, POSE), r.render(low, AgentPose(0.0, 0.0, 0, 30, y=AGENT_Y))
    assert level.boxes[0][1] > H // 2
    assert down.boxes[0][1] < level.boxes[0][1]


def test_frame_stats_match_the_instance_image(r):
    s = scene_of(
        box("Apple|a", (0.3, 1.3, 1.5), (0.2, 0.2, 0.2)),
        box("Bread|b", (-0.4, 1.2, 2.5), (0.3, 0.2, 0.5)),
        box("Hidden|h", (0.0, 1.5, -3.0), (0.3, 0.3, 0.3)),  # behind the camera
    )
    f = r.render(s, POSE)
    assert f.object_ids == ["Apple|a", "Bread|b"]
    for i, oid in enumerate(f.object_ids):
        m = f.instance == i
        assert f.pixels[i] == m.sum() and np.array_equal(f.mask(oid), m)
        rows, cols = np.nonzero(m)
        assert tuple(f.boxes[i]) == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)
        o = s.objects[oid]
        nearest = np.clip(EYE, o.lo, o.hi)
        assert f.distances[i] == pytest.approx(np.linalg.norm(EYE - nearest), rel=1e-6)
    assert f.index("Hidden|h") is None and not f.mask("Hidden|h").any()
    vis = r.visible_objects(f, s, POSE)
    assert [(v.object_id, v.object_type, v.pixels) for v in vis] == [
        ("Apple|a", "Apple", f.pixels[0]), ("Bread|b", "Bread", f.pixels[1])]
    d = r.distances(s, POSE)
    assert set(d) == {"Apple|a", "Bread|b", "Hidden|h"} and d["Hidden|h"] == pytest.approx(2.85)


def test_open_receptacle_on_the_floor_shows_its_own_inside_bottom(r):
    fridge = box("Fridge|f", (0.0, 0.9, 2.5), (0.8, 1.8, 0.8), openable=True, is_open=True)
    f = r.render(scene_of(fridge), AgentPose(0.0, 0.0, 0, 45, y=AGENT_Y))
    # Every ray through the open fridge shows the fridge: also those leaving through its bottom,
    # which lies on the floor (they must not show the floor instead).
    ids, _, _ = reference(scene_of(fridge), *thor_basis(0, 45), EYE)
    through = ids == 0
    assert through.sum() > 200
    assert (f.instance[through] == f.index("Fridge|f")).mean() > 0.99


def test_held_and_removed_objects_are_not_drawn(r):
    s = scene_of(box("Apple|a", (0.0, 1.5, 2.0), (0.3, 0.3, 0.3), held=True),
                 box("Egg|e", (0.0, 1.5, 1.5), (0.1, 0.1, 0.1), removed=True))
    assert r.render(s, POSE).object_ids == []


def test_camera_inside_a_box_skips_that_box(r):
    s = scene_of(box("Bed|b", (0.0, 1.5, 0.0), (2.0, 2.0, 2.0)), box("Apple|a", (0.0, 1.5, 2.5), (0.3, 0.3, 0.3)))
    f = r.render(s, POSE)
    assert f.object_ids == ["Apple|a"]


def _fridge_with_egg(is_open: bool) -> Scene:
    fridge = box("Fridge|f", (0.0, 0.9, 2.5), (0.8, 1.8, 0.8), openable=True, receptacle=True, is_open=is_open)
    egg = box("Egg|e", (0.0, 1.2, 2.5), (0.1, 0.12, 0.1), parent="Fridge|f")
    return scene_of(fridge, egg)


def test_closed_openable_hides_its_contents_open_one_shows_them(r):
    closed = r.render(_fridge_with_egg(False), POSE)
    assert closed.object_ids == ["Fridge|f"]
    opened = r.render(_fridge_with_egg(True), POSE)
    assert opened.object_ids == ["Fridge|f", "Egg|e"]
    # Seen from inside, the fridge is drawn by its back wall (z = 2.9), behind the egg.
    i = opened.index("Fridge|f")
    assert opened.depth[opened.instance == i].max() == pytest.approx(2.9 / 1.0, rel=0.2)
    assert opened.depth[opened.instance == opened.index("Egg|e")].max() < 2.6
    # The open interior is shaded differently from the closed door.
    assert not np.array_equal(closed.rgb, opened.rgb)


@pytest.mark.parametrize("basin", ["Bowl", "SinkBasin", "Pot", "GarbageCan"])
def test_basin_contents_are_visible(r, basin):
    rec = box(f"{basin}|b", (0.0, 0.9, 1.2), (0.5, 0.3, 0.5), receptacle=True)
    apple = box("Apple|a", (0.0, 0.9, 1.2), (0.1, 0.1, 0.1), parent=rec.object_id)
    f = r.render(scene_of(rec, apple), AgentPose(0.0, 0.0, 0, 45, y=AGENT_Y))
    assert "Apple|a" in f.object_ids
    # Treated as a solid box, the same receptacle hides the apple.
    solid = Renderer(width=W, height=H, basins=set())
    assert "Apple|a" not in solid.render(scene_of(rec, apple), AgentPose(0.0, 0.0, 0, 45, y=AGENT_Y)).object_ids


def test_rendering_is_deterministic_and_configurable():
    s = scene_of(box("Apple|a", (0.1, 1.4, 1.5), (0.2, 0.2, 0.2), is_dirty=True),
                 box("Lamp|l", (-0.5, 1.0, 2.5), (0.3, 1.0, 0.3), is_on=True))
    a = Renderer(width=W, height=H).render(s, POSE)
    b = Renderer(width=W, height=H).render(s.copy(), POSE)
    for x, y in ((a.rgb, b.rgb), (a.instance, b.instance), (a.depth, b.depth)):
        assert x.tobytes() == y.tobytes()
    big = Renderer(width=120, height=90, fov=90.0).render(s, POSE)
    assert big.rgb.shape == (90, 120, 3) and big.rgb.dtype == np.uint8
    assert big.instance.shape == (90, 120) and big.instance.dtype == np.int32
    assert big.depth.shape == (90, 120) and big.depth.dtype == np.float32


def _pixels_of(r, obj):
    f = r.render(scene_of(obj), AgentPose(0.0, 0.0, 0, 20, y=AGENT_Y))
    return f.rgb[f.instance == 0].astype(float)


def test_types_instances_states_and_faces_look_different(r):
    def thing(t, **kw):
        return box(f"{t}|x", (0.4, 1.1, 1.6), (0.4, 0.4, 0.4), **kw)

    apple, bread = _pixels_of(r, thing("Apple")), _pixels_of(r, thing("Bread"))
    assert np.abs(apple.mean(0) - bread.mean(0)).max() > 10  # types differ
    other = _pixels_of(r, thing("Apple", appearance=7))
    assert not np.array_equal(apple, other)  # instances vary ...
    assert np.abs(apple.mean(0) - other.mean(0)).max() < np.abs(apple.mean(0) - bread.mean(0)).max()
    lit = _pixels_of(r, thing("Apple", is_on=True))
    assert lit.mean() > apple.mean() + 10  # toggled on glows
    assert not np.array_equal(_pixels_of(r, thing("Apple", is_dirty=True)), apple)
    # The top and front faces of a cube below the eye are lit differently.
    low = box("Apple|x", (0.3, 0.6, 1.6), (0.4, 0.4, 0.4))
    f = r.render(scene_of(low), AgentPose(0.0, 0.0, 0, 30, y=AGENT_Y))
    x0, y0, x1, y1 = f.boxes[0]
    top = f.rgb[y0 + 1 : y0 + 3, x0 + 2 : x1 - 2].reshape(-1, 3).mean(0)
    front = f.rgb[y1 - 4 : y1 - 1, x0 + 2 : x1 - 2].reshape(-1, 3).mean(0)
    assert abs(top.sum() - front.sum()) > 30


def test_overlay_tints_objects_and_keeps_the_room(r):
    s = scene_of(box("Apple|a", (0.0, 1.5, 2.0), (0.6, 0.6, 0.6)))
    f = r.render(s, POSE)
    o = overlay(f)
    assert o.shape == f.rgb.shape and o.dtype == np.uint8
    inner = np.zeros_like(f.instance, dtype=bool)
    inner[2:-2, 2:-2] = True
    room = (f.instance == -1) & inner
    room &= np.roll(f.instance, 1, 0) == -1
    room &= np.roll(f.instance, 1, 1) == -1
    room &= np.roll(f.instance, -1, 0) == -1
    room &= np.roll(f.instance, -1, 1) == -1
    assert np.array_equal(o[room], f.rgb[room])
    assert not np.array_equal(o[f.instance == 0], f.rgb[f.instance == 0])
    with pytest.raises(ValueError, match="alpha"):
        overlay(f, alpha=2.0)


def test_bad_sizes_are_errors():
    with pytest.raises(ValueError, match="width and height"):
        Renderer(width=0)
    with pytest.raises(ValueError, match="fov"):
        Renderer(fov=180.0)


def test_texture_store_starting_over_changes_no_pixel():
    s = scene_of(*(box(f"Apple|{i}", (-1.0 + 0.3 * i, 1.4, 2.0), (0.2, 0.2, 0.2), appearance=i) for i in range(6)))
    roomy = Renderer(width=W, height=H).render(s, POSE)
    tight = Renderer(width=W, height=H)
    tight._textures.max_slots = 12  # fewer than two frames' worth: it starts over between them
    tight.render(scene_of(*(box(f"Bread|{i}", (0.0, 1.4, 2.0), (0.2, 0.2, 0.2), appearance=i) for i in range(4))), POSE)
    again = tight.render(s, POSE)
    assert again.rgb.tobytes() == roomy.rgb.tobytes()


# A box inside the room (x, z in [-4, 4], resting at or above the floor): (centre, size).
room_boxes = st.tuples(
    st.floats(-3.0, 3.0), st.floats(0.0, 1.5), st.floats(-3.0, 3.0),  # x, height above the floor, z
    st.floats(0.05, 1.5), st.floats(0.05, 1.5), st.floats(0.05, 1.5),  # size
).map(lambda b: ((b[0], b[1] + b[4] / 2, b[2]), (b[3], b[4], b[5])))


@settings(max_examples=20, deadline=None)
@given(st.lists(room_boxes, min_size=1, max_size=10), st.sampled_from([0, 90, 180, 270]),
       st.sampled_from([-30, 0, 30, 60]))
def test_random_scenes_match_brute_force(boxes, rotation, horizon):
    s = scene_of(*(box(f"Book|{i}", c, z) for i, (c, z) in enumerate(boxes)))
    f = Renderer(width=40, height=30).render(s, AgentPose(0.0, 0.0, rotation, horizon, y=AGENT_Y))
    ids, best, order = reference(s, *thor_basis(rotation, horizon), EYE, w=40, h=30)
    got = np.array([order.index(f.object_ids[i]) if i >= 0 else -1 for i in f.instance.ravel()]).reshape(30, 40)
    # Boxes that contain the camera are skipped by both; only rays grazing an edge may differ.
    assert (got == ids).mean() >= 0.98
    agree = (ids >= 0) & (got == ids)
    np.testing.assert_allclose(f.depth[agree], best[agree], rtol=1e-4)
