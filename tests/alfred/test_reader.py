"""The json_2.1.0 reader: typed records, unknown fields, repeat_idx resolution, clear errors."""

from __future__ import annotations

import json

import pytest

from stages.alfred import load_trajectory, locate, read_splits
from stages.alfred.reader import TrajectoryError
from stages.errors import MtrackError
from tests.alfred.factory import TASK, trajectory, write_root


def test_factory_trajectory_parses_to_typed_records(tmp_path):
    root = write_root(tmp_path)
    traj = load_trajectory(locate(root).traj_path("train", TASK), "train", TASK)
    assert traj.task == TASK and traj.split == "train"
    assert traj.pddl.object_target == "Mug" and traj.pddl.object_sliced is False
    assert [s.action for s in traj.subgoals] == ["GotoLocation", "PickupObject", "GotoLocation", "PutObject", "NoOp"]
    assert len(traj.real_subgoals) == 4
    assert traj.expert_length == 4
    assert traj.low_actions[1].object_id == "Mug|+00.50|+00.91|-01.25"
    assert traj.low_actions[1].bbox == (10, 20, 40, 60)
    assert traj.low_actions[3].receptacle_object_id.endswith("SinkBasin")
    assert traj.scene.object_poses[0].object_type == "Mug"
    assert traj.n_images is None and traj.low_actions[1].mask is None  # the trimmed form
    assert traj.unknown_fields == ()


def test_released_form_with_images_and_masks_is_accepted(tmp_path):
    doc = trajectory()
    doc["images"] = [{"image_name": "000000000.jpg", "high_idx": 0, "low_idx": 0}] * 4
    doc["plan"]["low_actions"][1]["discrete_action"]["args"]["mask"] = [[100, 20], [420, 20]]
    root = write_root(tmp_path, {TASK: doc})
    traj = load_trajectory(locate(root).traj_path("train", TASK))
    assert traj.n_images == 4
    assert traj.low_actions[1].mask == [[100, 20], [420, 20]]


def test_unknown_fields_are_reported_not_dropped_silently(tmp_path):
    doc = trajectory()
    doc["extra_top"] = 1
    doc["scene"]["lighting"] = "dim"
    root = write_root(tmp_path, {TASK: doc})
    traj = load_trajectory(locate(root).traj_path("train", TASK))
    assert set(traj.unknown_fields) == {"extra_top", "scene.lighting"}


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.pop("task_type"), "task_type"),
        (lambda d: d["scene"].pop("floor_plan"), "scene.floor_plan"),
        (lambda d: d["scene"]["init_action"].__setitem__("x", "left"), "scene.init_action.x"),
        (lambda d: d["plan"]["low_actions"][2].__setitem__("high_idx", 9), "plan.low_actions[2].high_idx"),
        (lambda d: d["turk_annotations"]["anns"][1]["high_descs"].__setitem__(0, 5),
         "turk_annotations.anns[1].high_descs[0]"),
        (lambda d: d["plan"]["low_actions"][1]["discrete_action"]["args"].__setitem__("bbox", [1, "a"]),
         "plan.low_actions[1].discrete_action.args.bbox"),
    ],
)
def test_bad_fields_name_the_file_and_field(tmp_path, mutate, field):
    doc = trajectory()
    mutate(doc)
    root = write_root(tmp_path, {TASK: doc})
    path = locate(root).traj_path("train", TASK)
    with pytest.raises(TrajectoryError) as exc:
        load_trajectory(path)
    assert exc.value.field == field
    assert str(path) in str(exc.value) and field in str(exc.value)


def test_malformed_json_names_the_file(tmp_path):
    root = write_root(tmp_path, {TASK: json.dumps(trajectory())[:200]})
    path = locate(root).traj_path("train", TASK)
    with pytest.raises(TrajectoryError, match="malformed JSON") as exc:
        load_trajectory(path)
    assert str(path) in str(exc.value)


def test_not_an_alfred_root(tmp_path):
    (tmp_path / "something").mkdir()
    with pytest.raises(MtrackError, match="not a json_2.1.0 root"):
        locate(tmp_path)


def test_unknown_split_in_splits_file(tmp_path):
    root = write_root(tmp_path)
    with pytest.raises(MtrackError, match="unknown split 'valid_unsen'"):
        read_splits(locate(root).splits_file, ["valid_unsen"])


@pytest.mark.alfred
def test_real_alfred_trajectories_parse_with_no_unknown_fields(alfred_root):
    root = locate(alfred_root)
    splits = read_splits(root.splits_file, ["valid_unseen"])
    tasks = sorted({t for t, _ in splits["valid_unseen"]})[:40]
    for task in tasks:
        traj = load_trajectory(root.traj_path("valid_unseen", task), "valid_unseen", task)
        assert traj.unknown_fields == ()
        assert traj.subgoals[-1].action in ("NoOp", "PutObject", "ToggleObject", "GotoLocation",
                                            "PickupObject", "SliceObject", "HeatObject", "CoolObject",
                                            "CleanObject")
        assert all(0 <= la.high_idx < len(traj.subgoals) for la in traj.low_actions)
