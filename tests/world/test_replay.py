"""Expert replay on real ALFRED trajectories (one per task type) and byte-identical frames."""

from __future__ import annotations

import hashlib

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


def test_broken_replay_is_reported(alfred_root):
    """An objectId no pose or layout knows is placed at its id position with a warning, and
    the replay fails there with a reason."""
    import dataclasses

    split, task = CASES[1]
    traj = _traj(alfred_root, split, task)
    i = next(k for k, a in enumerate(traj.low_actions) if a.object_id)
    bad = dataclasses.replace(traj.low_actions[i], object_id="Mug|+09.00|+09.00|+09.00")
    traj = dataclasses.replace(traj, low_actions=traj.low_actions[:i] + (bad,) + traj.low_actions[i + 1:])
    res = replay_trajectory(traj, alfred_root, width=96, height=96)
    assert not res.success and res.first_fail_step == i and "is not visible" in res.reason
    assert res.warnings == 1
    scene = load_alfred_scene(traj, alfred_root)
    assert any("Mug|+09.00|+09.00|+09.00" in w and "placed at its id position" in w for w in scene.warnings)


def _frame_digest(alfred_root, split, task) -> str:
    traj = _traj(alfred_root, split, task)
    h = hashlib.sha256()

    def on_step(sim, t, a, res):
        f = sim.render()
        h.update(f.rgb.tobytes())
        h.update(f.instance.tobytes())
        h.update(f.depth.tobytes())

    replay_trajectory(traj, alfred_root, on_step=on_step, width=120, height=120)
    return h.hexdigest()


def test_two_replays_give_byte_identical_frames(alfred_root):
    split, task = CASES[7]
    assert _frame_digest(alfred_root, split, task) == _frame_digest(alfred_root, split, task)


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


def test_missing_layout_is_a_clear_error(alfred_root, tmp_path):
    import shutil

    from stages.errors import MtrackError

    split, task = CASES[1]
    traj = _traj(alfred_root, split, task)
    fake = tmp_path / "alfred"
    (fake / "json_2.1.0").mkdir(parents=True)
    (fake / "layouts").mkdir()
    shutil.copytree(alfred_root / "json_2.1.0" / split / task, fake / "json_2.1.0" / split / task)
    with pytest.raises(MtrackError, match=r"FloorPlan4-layout\.npy: no layout for floor plan 'FloorPlan4'"):
        load_alfred_scene(traj, fake)


def test_simulator_render_is_cached_and_fresh_after_actions(alfred_root):
    split, task = CASES[1]
    sim = Simulator(load_alfred_scene(_traj(alfred_root, split, task), alfred_root), width=64, height=64)
    f1 = sim.render()
    assert sim.render() is f1
    sim.step("RotateLeft")
    assert sim.render() is not f1


def test_unknown_type_and_invalid_action_are_reported(alfred_root):
    import dataclasses

    from stages.alfred.records import ObjectPose

    split, task = CASES[1]
    traj = _traj(alfred_root, split, task)
    pose = ObjectPose("Spaceship_0badf00d", (0.5, 0.9, 0.5), (0.0, 0.0, 0.0))
    sc = dataclasses.replace(traj.scene, object_poses=traj.scene.object_poses + (pose,))
    bad = dataclasses.replace(traj.low_actions[0], action="Teleport")
    traj = dataclasses.replace(traj, scene=sc, low_actions=(bad,) + traj.low_actions[1:])
    scene = load_alfred_scene(traj, alfred_root)
    ship = scene.objects["Spaceship|+00.50|+00.90|+00.50"]
    assert tuple(ship.size) == (0.2, 0.2, 0.2)
    assert any("unknown object type 'Spaceship'" in w for w in scene.warnings)
    res = replay_trajectory(traj, alfred_root, width=64, height=64)
    assert not res.success and res.first_fail_step == 0 and res.reason == "unknown action 'Teleport'"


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


def test_replay_workers_give_the_same_table(alfred_root, tmp_path):
    from stages.artifacts import read_table
    from stages.world.params import WorldParams
    from stages.world.stage import REPLAY_SCHEMA, run_replay

    one, _ = run_replay(WorldParams(width=60, height=60), alfred_root, "valid_seen", tmp_path / "a", limit=3)
    two, _ = run_replay(WorldParams(width=60, height=60, replay_workers=2), alfred_root, "valid_seen", tmp_path / "b",
                        limit=3)
    assert read_table(one, REPLAY_SCHEMA).equals(read_table(two, REPLAY_SCHEMA))
