"""Property: corrupted copies of traj_data.json files give a clean error naming the file, never a
traceback, and the good files beside them are still read (``--skip-invalid``)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stages.alfred import load_trajectory
from stages.alfred.params import PrepareParams
from stages.alfred.prepare import TASKS, run
from stages.alfred.reader import TrajectoryError
from stages.artifacts import read_table
from tests.alfred.factory import TASK, trajectory, write_root
from tests.conftest import ALFRED


def _sources() -> list[dict]:
    docs = [trajectory()]
    split_dir = ALFRED / "json_2.1.0" / "valid_seen"
    if split_dir.is_dir():
        for p in sorted(split_dir.glob("*/*/traj_data.json"))[:3]:
            docs.append(json.loads(p.read_text()))
    return docs


SOURCES = _sources()


def _nodes(doc, prefix=()):
    """Every (container, key) in the document, for picking what to corrupt."""
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append(prefix + (k,))
            out += _nodes(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:6]):  # a few items per list keep the node count manageable
            out.append(prefix + (i,))
            out += _nodes(v, prefix + (i,))
    return out


NODES = [_nodes(d) for d in SOURCES]
WRONG = [None, 3, -1.5, "text", True, [], {}, [1, "a"], {"x": "y"}]


@st.composite
def corrupted(draw):
    i = draw(st.integers(0, len(SOURCES) - 1))
    doc = copy.deepcopy(SOURCES[i])
    kind = draw(st.sampled_from(["drop", "retype", "truncate"]))
    if kind == "truncate":
        text = json.dumps(doc)
        return text[: draw(st.integers(0, len(text) - 1))]
    path = draw(st.sampled_from(NODES[i]))
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    if kind == "drop":
        if isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent.pop(path[-1])
    else:
        parent[path[-1]] = draw(st.sampled_from(WRONG))
    return json.dumps(doc)


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=corrupted())
def test_corrupted_file_gives_clean_error_naming_it(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("c") / "task-x" / "trial_T1" / "traj_data.json"
    _write(path, text)
    try:
        traj = load_trajectory(path, "train")
    except TrajectoryError as exc:
        assert str(path) in str(exc)
        assert exc.field
    else:
        assert traj.path == str(path)  # some corruptions (an optional field) leave a valid file


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=corrupted())
def test_good_files_beside_a_bad_one_are_still_read(tmp_path_factory, text):
    root = write_root(tmp_path_factory.mktemp("r"), {TASK: trajectory()})
    bad_task = "look_at_obj_in_light-Mug-None-DeskLamp-1301/trial_T20990101_000000_000009"
    _write(root / "json_2.1.0" / "train" / bad_task / "traj_data.json", text)
    splits = json.loads((root / "splits" / "oct21.json").read_text())
    splits["train"].append({"task": bad_task, "repeat_idx": 0})
    (root / "splits" / "oct21.json").write_text(json.dumps(splits))
    res = run(PrepareParams(splits=["train"], skip_invalid=True, short_annotations="warn"), root, root / "out")
    tasks = read_table(res.tables["tasks"], TASKS)
    assert TASK in set(tasks.task)
    assert len(tasks) + len(res.skipped) == 2
    for p, err in res.skipped:
        assert bad_task in p and bad_task in err


@pytest.mark.alfred
@pytest.mark.parametrize("key", ["objectId", "receptacleObjectId"])
def test_planner_action_ids_must_be_strings(tmp_path: Path, key: str):
    """A number where a planner action's object id belongs is a clean error, not a pyarrow crash."""
    doc = trajectory()
    step = next(h for h in doc["plan"]["high_pddl"] if key in h["planner_action"])
    step["planner_action"][key] = 3
    path = tmp_path / "task-x" / "trial_T1" / "traj_data.json"
    _write(path, json.dumps(doc))
    with pytest.raises(TrajectoryError, match=f"planner_action.{key}") as exc:
        load_trajectory(path, "train")
    assert str(path) in str(exc.value)


def test_real_sources_were_used(alfred_root):
    assert len(SOURCES) == 4
