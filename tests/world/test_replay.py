"""Expert replay on real ALFRED trajectories (one per task type) and the reconstruction of ALFRED floor
plans; the replay rules themselves are tested on the generated world (test_replay_generated.py)."""

from __future__ import annotations

import pytest

from stages.alfred import load_trajectory, locate
from stages.world import Simulator, load_alfred_scene, replay_trajectory

CASES = [
    ("valid_seen", "look_at_obj_in_light-Laptop-None-DeskLamp-328/trial_T20190908_201550_622420"),
    ("valid_seen", "pick_and_place_simple-Egg-None-Microwave-4/trial_T20190906_234406_356490"),
    ("valid_seen", "pick_and_place_with_movable_recep-Spoon-Cup-SinkBasin-6/trial_T20190907_054459_336922"),
    ("valid_seen", "pick_clean_then_place_in_recep-Ladle-None-CounterTop-14/trial_T20190909_113844_191747"),
    ("valid_seen", "pick_cool_then_place_in_recep-Tomato-None-CounterTop-12/trial_T20190909_063844_274181"),
    ("valid_seen", "pick_heat_then_place_in_recep-Apple-None-SinkBasin-25/trial_T20190909_103008_353204"),
    ("valid_seen", "pick_two_obj_and_place-SprayBottle-None-Cabinet-407/trial_T20190907_144556_144188"),
    ("train", "pick_heat_then_place_in_recep-AppleSliced-None-CounterTop-14/trial_T20190907_232147_211678"),
]


def _traj(alfred_root, split, task):
    root = locate(alfred_root)
    return load_trajectory(root.traj_path(split, task), split, task)


@pytest.mark.parametrize("split,task", CASES, ids=[c[1].split("-")[0] for c in CASES])
def test_expert_replay_succeeds(alfred_root, split, task):
    traj = _traj(alfred_root, split, task)
    res = replay_trajectory(traj, alfred_root, width=150, height=150)
    # Smaller frames keep the test quick; geometry and rules are the same at 300x300.
    assert res.success, (res.first_fail_step, res.reason)
    assert res.gc_met == res.gc_total and res.failed_actions == 0


def test_scene_reconstruction(alfred_root):
    split, task = CASES[5]
    traj = _traj(alfred_root, split, task)
    scene = load_alfred_scene(traj, alfred_root)
    ids = {a.object_id for a in traj.low_actions if a.object_id}
    assert ids <= set(scene.objects)
    assert (round(scene.start.x / 0.25), round(scene.start.z / 0.25)) in scene.reachable
    movable = [o for o in scene.objects.values() if not o.static]
    assert len(movable) == len(traj.scene.object_poses)
    # Containment: a parent is a receptacle right under (or around) its child; a fixed surface may be
    # up to 0.3 m off (what our cut-back boxes left unsupported lies on the nearest one).
    parented = [o for o in movable if o.parent is not None]
    assert parented
    for o in parented:
        r = scene.objects[o.parent]
        assert r.receptacle
        tol = 0.31 if (r.static and not r.openable) else 0.07
        assert r.lo[0] - tol <= o.center[0] <= r.hi[0] + tol and r.lo[2] - tol <= o.center[2] <= r.hi[2] + tol
        assert o.center[1] >= r.lo[1] - 0.06
    # Built once per floor plan: a second load reuses the static objects' geometry.
    again = load_alfred_scene(traj, alfred_root)
    sid = next(k for k, o in scene.objects.items() if o.static)
    assert (again.objects[sid].center == scene.objects[sid].center).all()
    assert again.objects[sid] is not scene.objects[sid]


def test_duplicate_static_ids_are_one_object(alfred_root):
    """FloorPlan208 lists its ottoman as both ...|+00.00|... and ...|+00.01|...: one object, two names."""
    path = sorted((alfred_root / "json_2.1.0" / "train").glob("*-208/*/traj_data.json"))[0]
    traj = load_trajectory(path, "train")
    scene = load_alfred_scene(traj, alfred_root)
    ids = [k for k in [*scene.objects, *scene.aliases] if k.startswith("Ottoman|-00.58|")]
    assert len(ids) == 2
    assert sum(k in scene.objects for k in ids) == 1
    sim = Simulator(scene, width=64, height=64)
    for k in ids:
        assert scene.resolve(k) in scene.objects
        assert sim.distance(k) == sim.distance(scene.resolve(k))
