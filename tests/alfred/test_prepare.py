"""The prepare stage and ``mtrack prepare``: row counts, atomicity, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.alfred.params import PrepareParams
from stages.alfred.prepare import ANNOTATIONS, STEPS, TASKS, run
from stages.artifacts import read_metadata, read_table
from stages.errors import MtrackError
from tests.alfred.factory import TASK, trajectory, write_root

runner = CliRunner()


def _second_task(doc):
    return TASK.replace("000001", "000002"), doc


def test_tables_from_a_small_root(tmp_path):
    root = write_root(tmp_path / "root", dict([(TASK, trajectory()), _second_task(trajectory(n_anns=4))]))
    res = run(PrepareParams(splits=["train"]), root, tmp_path / "out")
    tasks = read_table(res.tables["tasks"], TASKS)
    anns = read_table(res.tables["annotations"], ANNOTATIONS)
    steps = read_table(res.tables["steps"], STEPS)
    assert len(tasks) == 2 and len(anns) == 7 and len(steps) == 28
    assert set(tasks["expert_length"]) == {4}
    row = steps[(steps.repeat_idx == 0) & (steps.high_idx == 3)].iloc[0]
    assert row.action == "PutObject" and list(row.args) == ["mug", "sinkbasin"]
    assert row.receptacle_object_id.endswith("SinkBasin")
    meta = read_metadata(res.tables["steps"])
    assert meta["schema"] == {"name": "prepare.steps", "version": 1}
    assert meta["params"]["splits"] == ["train"]


def test_splits_file_selects_repeat_idx(tmp_path):
    root = write_root(tmp_path / "root")
    (root / "splits" / "oct21.json").write_text(json.dumps({"train": [{"task": TASK, "repeat_idx": 2}]}))
    res = run(PrepareParams(splits=["train"]), root, tmp_path / "out")
    anns = read_table(res.tables["annotations"], ANNOTATIONS)
    assert list(anns.repeat_idx) == [2] and anns.task_desc[0].endswith("(2).")


def test_repeat_idx_out_of_range_is_an_error(tmp_path):
    root = write_root(tmp_path / "root")
    (root / "splits" / "oct21.json").write_text(json.dumps({"train": [{"task": TASK, "repeat_idx": 7}]}))
    with pytest.raises(MtrackError, match=r"turk_annotations.anns\[7\]"):
        run(PrepareParams(splits=["train"]), root, tmp_path / "out")


def test_short_annotation_policy(tmp_path):
    doc = trajectory()
    doc["turk_annotations"]["anns"][1]["high_descs"].pop()
    root = write_root(tmp_path / "root", {TASK: doc})
    with pytest.raises(MtrackError, match=r"anns\[1\].high_descs.*3 step sentences for 4 subgoals"):
        run(PrepareParams(splits=["train"], short_annotations="error"), root, tmp_path / "out")
    res = run(PrepareParams(splits=["train"], short_annotations="warn"), root, tmp_path / "out")
    assert len(res.short_annotations) == 1
    assert len(read_table(res.tables["steps"], STEPS)) == 11


DEFAULTS = Path(__file__).with_name("defaults_params.yaml")


def _cli(*args):
    return runner.invoke(app, ["prepare", *args, "--params", str(DEFAULTS)])


def _text(result) -> str:
    # stdout and stderr separately: click's interleaved ``output`` can garble two rich streams.
    return result.stdout + result.stderr


def _one_error_line(result):
    assert result.stdout.strip() == "", result.stdout
    lines = [ln for ln in result.stderr.strip().splitlines() if ln.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    return lines[0]


@pytest.mark.parametrize("kind", ["malformed", "missing_field", "short_steps"])
def test_cli_bad_input_one_line_exit_2_and_nothing_overwritten(tmp_path, kind):
    good = trajectory()
    root = write_root(tmp_path / "root", {TASK: good})
    out = tmp_path / "out"
    assert _cli("--alfred", str(root), "--out", str(out), "--split", "train").exit_code == 0
    before = {p.name: p.read_bytes() for p in out.glob("*")}

    bad = trajectory()
    if kind == "malformed":
        bad = json.dumps(bad)[:-30]
        field = "<file>"
    elif kind == "missing_field":
        del bad["plan"]["low_actions"][0]["api_action"]
        field = "plan.low_actions[0].api_action"
    else:
        bad["turk_annotations"]["anns"][0]["high_descs"] = ["Walk."]
        field = "turk_annotations.anns[0].high_descs"
    bad_task = TASK.replace("000001", "000009")
    write_root(tmp_path / "root", {TASK: good, bad_task: bad})
    line = _one_error_line(_cli("--alfred", str(root), "--out", str(out), "--split", "train"))
    assert bad_task in line and field in line
    assert {p.name: p.read_bytes() for p in out.glob("*")} == before
    assert not list(out.glob(".prepare-*"))


def test_cli_skip_invalid_reports_and_keeps_good_files(tmp_path):
    bad = trajectory()
    bad["pddl_params"]["object_sliced"] = "maybe"
    bad_task = TASK.replace("000001", "000009")
    root = write_root(tmp_path / "root", {TASK: trajectory(), bad_task: bad})
    out = tmp_path / "out"
    res = _cli("--alfred", str(root), "--out", str(out), "--split", "train", "--skip-invalid")
    assert res.exit_code == 0, res.output
    text = _text(res).replace("\n", "")
    assert "skipped 1 invalid" in text and bad_task in text
    assert len(read_table(out / "tasks.parquet", TASKS)) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["skipped"][0]["path"].endswith(f"{bad_task}/traj_data.json")


def test_cli_unknown_split_and_not_a_root(tmp_path):
    root = write_root(tmp_path / "root")
    line = _one_error_line(_cli("--alfred", str(root), "--out", str(tmp_path / "o"), "--split", "valid_unsen"))
    assert "unknown split 'valid_unsen'" in line and "oct21.json" in line
    line = _one_error_line(_cli("--alfred", str(tmp_path / "o2"), "--out", str(tmp_path / "o")))
    assert "not a directory" in line
    (tmp_path / "empty").mkdir()
    line = _one_error_line(_cli("--alfred", str(tmp_path / "empty"), "--out", str(tmp_path / "o")))
    assert "not a json_2.1.0 root" in line


def test_help_lists_commands():
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0 and "prepare" in res.output
    assert runner.invoke(app, ["--version"]).output.startswith("mtrack ")


@pytest.mark.alfred
def test_real_alfred_row_counts_match_the_splits_file(alfred_root, tmp_path):
    splits = json.loads((alfred_root / "splits" / "oct21.json").read_text())
    res = run(PrepareParams(short_annotations="warn"), alfred_root, tmp_path / "out")
    anns = read_table(res.tables["annotations"], ANNOTATIONS)
    steps = read_table(res.tables["steps"], STEPS, columns=["split", "task", "repeat_idx"])
    for split in ("train", "valid_seen", "valid_unseen"):
        assert (anns.split == split).sum() == len(splits[split])
        # Independently of the stage: count sentences straight from the files the splits file names.
        expected = 0
        cache = {}
        for e in splits[split]:
            if e["task"] not in cache:
                p = alfred_root / "json_2.1.0" / split / e["task"] / "traj_data.json"
                cache[e["task"]] = json.loads(p.read_text())["turk_annotations"]["anns"]
            expected += len(cache[e["task"]][e["repeat_idx"]]["high_descs"])
        assert (steps.split == split).sum() == expected
    assert len(res.short_annotations) == 27
