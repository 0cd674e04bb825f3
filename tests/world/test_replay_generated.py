"""Replay in the world on the generated world: byte-identical frames, a cached render, bad input
reported where it happens, and the same table from any number of workers (no ALFRED needed; that
every generated task replays to success is tests/world/procgen's)."""

from __future__ import annotations

import dataclasses
import hashlib
import shutil

import pytest

from stages.alfred import iter_split, locate
from stages.errors import MtrackError
from stages.world import Simulator, load_alfred_scene, replay_trajectory


@pytest.fixture(scope="module")
def traj(generated_root):
    """A generated valid_seen trajectory with an interaction (every generated task has several)."""
    return next(iter_split(locate(generated_root), "valid_seen"))


def test_broken_replay_is_reported(generated_root, traj):
    """An objectId no pose or layout knows is placed at its id position with a warning, and
    the replay fails there with a reason."""
    i = next(k for k, a in enumerate(traj.low_actions) if a.object_id)
    bad = dataclasses.replace(traj.low_actions[i], object_id="Mug|+09.00|+09.00|+09.00")
    broken = dataclasses.replace(traj, low_actions=traj.low_actions[:i] + (bad,) + traj.low_actions[i + 1:])
    res = replay_trajectory(broken, generated_root, width=96, height=96)
    assert not res.success and res.first_fail_step == i and "is not visible" in res.reason
    assert res.warnings == 1
    scene = load_alfred_scene(broken, generated_root)
    assert any("Mug|+09.00|+09.00|+09.00" in w and "placed at its id position" in w for w in scene.warnings)


def _frame_digest(root, traj) -> str:
    h = hashlib.sha256()

    def on_step(sim, t, a, res):
        f = sim.render()
        h.update(f.rgb.tobytes())
        h.update(f.instance.tobytes())
        h.update(f.depth.tobytes())

    replay_trajectory(traj, root, on_step=on_step, width=120, height=120)
    return h.hexdigest()


def test_two_replays_give_byte_identical_frames(generated_root, traj):
    assert _frame_digest(generated_root, traj) == _frame_digest(generated_root, traj)


def test_missing_layout_is_a_clear_error(generated_root, traj, tmp_path):
    fake = tmp_path / "alfred"
    (fake / "json_2.1.0").mkdir(parents=True)
    (fake / "layouts").mkdir()
    task_dir = traj.task.split("/")[0]
    shutil.copytree(generated_root / "json_2.1.0" / "valid_seen" / task_dir, fake / "json_2.1.0" / "valid_seen" / task_dir)
    plan = traj.scene.floor_plan
    with pytest.raises(MtrackError, match=rf"{plan}-layout\.npy: no layout for floor plan '{plan}'"):
        load_alfred_scene(traj, fake)


def test_simulator_render_is_cached_and_fresh_after_actions(generated_root, traj):
    sim = Simulator(load_alfred_scene(traj, generated_root), width=64, height=64)
    f1 = sim.render()
    assert sim.render() is f1
    sim.step("RotateLeft")
    assert sim.render() is not f1


def test_unknown_type_and_invalid_action_are_reported(generated_root, traj):
    from stages.alfred.records import ObjectPose

    pose = ObjectPose("Spaceship_0badf00d", (0.5, 0.9, 0.5), (0.0, 0.0, 0.0))
    sc = dataclasses.replace(traj.scene, object_poses=traj.scene.object_poses + (pose,))
    bad = dataclasses.replace(traj.low_actions[0], action="Teleport")
    odd = dataclasses.replace(traj, scene=sc, low_actions=(bad,) + traj.low_actions[1:])
    scene = load_alfred_scene(odd, generated_root)
    ship = scene.objects["Spaceship|+00.50|+00.90|+00.50"]
    assert tuple(ship.size) == (0.2, 0.2, 0.2)
    assert any("unknown object type 'Spaceship'" in w for w in scene.warnings)
    res = replay_trajectory(odd, generated_root, width=64, height=64)
    assert not res.success and res.first_fail_step == 0 and res.reason == "unknown action 'Teleport'"


def test_replay_workers_give_the_same_table(generated_root, tmp_path):
    from stages.artifacts import read_table
    from stages.world.params import WorldParams
    from stages.world.stage import REPLAY_SCHEMA, run_replay

    one, _ = run_replay(WorldParams(width=60, height=60), generated_root, "valid_seen", tmp_path / "a", limit=3)
    two, _ = run_replay(WorldParams(width=60, height=60, replay_workers=2), generated_root, "valid_seen",
                        tmp_path / "b", limit=3)
    assert read_table(one, REPLAY_SCHEMA).equals(read_table(two, REPLAY_SCHEMA))
