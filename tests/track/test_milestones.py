"""Milestones from the builder's table and from the plan."""

from __future__ import annotations

import pandas as pd
import pytest

from stages.alfred.reader import iter_split, locate
from stages.artifacts import write_table
from stages.errors import MtrackError
from stages.track.milestones import (
    INTERACTION,
    MILESTONES_SCHEMA,
    NAVIGATION,
    BuilderMilestones,
    plan_targets,
)


def write_milestones(path, split="valid_unseen", task="t/1"):
    df = pd.DataFrame({
        "task": [task, task], "split": [split, split], "repeat_idx": [0, 0], "step": [0, 1],
        "high_idxs": [[0], [1]],
        "targets": [["counter"], ["fork", "drawer"]], "types": [["nav"], ["inter", "INTERACTION"]],
    })
    write_table(df, path, MILESTONES_SCHEMA, params={"split": split})
    return path


def test_builder_milestones(tmp_path):
    m = BuilderMilestones(write_milestones(tmp_path / "m.parquet"), "valid_unseen")
    steps = m.get("t/1", 0, 3)
    assert [[(t.type, t.phrase) for t in s] for s in steps] == [
        [(NAVIGATION, "counter")], [(INTERACTION, "fork"), (INTERACTION, "drawer")], []]
    with pytest.raises(MtrackError, match="no milestones for task t/2"):
        m.get("t/2", 0, 3)


def test_milestones_from_another_split(tmp_path):
    p = write_milestones(tmp_path / "m.parquet", split="valid_seen")
    with pytest.raises(MtrackError, match="field 'split' holds valid_seen, not 'valid_unseen'.*mtrack tag --split"):
        BuilderMilestones(p, "valid_unseen")


def test_merged_steps_and_several_splits(tmp_path):
    """The tag stage's merged rows: sentence 0 had no target and merged into 1 (step 0 = high_idxs [0, 1])."""
    df = pd.DataFrame({
        "task": ["t/1"] * 3, "split": ["valid_unseen", "valid_unseen", "valid_seen"], "repeat_idx": [0, 0, 0],
        "step": [0, 1, 0], "high_idxs": [[0, 1], [2], [0]],
        "targets": [["sink"], ["mug"], ["bed"]], "types": [["nav"], ["inter"], ["nav"]],
    })
    p = tmp_path / "m.parquet"
    write_table(df, p, MILESTONES_SCHEMA)
    steps = BuilderMilestones(p, "valid_unseen").get("t/1", 0, 3)
    assert [[t.phrase for t in s] for s in steps] == [[], ["sink"], ["mug"]]
    assert [[t.phrase for t in s] for s in BuilderMilestones(p, "valid_seen").get("t/1", 0, 1)] == [["bed"]]


def test_plan_targets(generated_root):
    from stages.world import load_alfred_scene

    for traj in iter_split(locate(generated_root), "valid_unseen"):
        types = sorted({o.object_type for o in load_alfred_scene(traj, generated_root).objects.values()})
        steps = plan_targets(traj, types)
        assert len(steps) == len(traj.real_subgoals)
        for sg, targets in zip(traj.real_subgoals, steps, strict=True):
            assert targets, sg
            if sg.action == "GotoLocation":
                # ALFRED's lower-case argument, matched to the scene's class
                assert [t.type for t in targets] == [NAVIGATION]
                assert targets[0].label.lower() == sg.args[0] and targets[0].label in types
            else:
                assert all(t.type == INTERACTION and t.label for t in targets)
