"""No half-written run: inputs that do not belong together are refused before the first episode,
and the merge writes episodes.parquet, steps.parquet and metrics.json all together or not at all."""

from __future__ import annotations

import shutil

import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.artifacts import read_json, read_table
from stages.evaluate.schemas import EPISODES, METRICS, STEPS
from tests.commands import one_error_line
from tests.track.test_milestones import write_milestones

runner = CliRunner()
ARTIFACTS = ("episodes.parquet", "steps.parquet", "metrics.json")


def evaluate(world, out, *extra):
    return runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--alfred", str(world), "--out", str(out),
                               "--workers", "1", "--run", "r", *extra])


@pytest.mark.parametrize(("yaml", "key", "extra"), [
    ("world:\n  fov: -60\n", "fov", ()), ("world:\n  fov: 180\n", "fov", ()), ("world:\n  width: 0\n", "width", ()),
    ("world:\n  max_steps: 0\n", "max_steps", ()),
    ("world:\n  visibility_distance: .nan\n", "visibility_distance", ()), ("evaluate:\n  chunk: -3\n", "chunk", ()),
    # Detector perception reads the detector's inference settings from the detect section.
    ("detect:\n  score_thresh: 2\n", "score_thresh", ("--tracker", "gt", "--perception", "detector")),
])
def test_parameters_out_of_range_are_refused_before_any_episode(generated_root, tmp_path, yaml, key, extra):
    params = tmp_path / "params.yaml"
    params.write_text(yaml)
    line = one_error_line(evaluate(generated_root, tmp_path / "out", "--params", str(params), "--limit", "1", *extra))
    assert "params.yaml" in line and key in line and "must be" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("flag", ["--limit", "--sample"])
def test_a_limit_below_one_is_refused(generated_root, tmp_path, flag):
    line = one_error_line(evaluate(generated_root, tmp_path / "out", flag, "-1"))
    assert flag in line and not (tmp_path / "out").exists()


def test_milestones_of_another_world_are_refused_before_any_episode(generated_root, tmp_path):
    ms = write_milestones(tmp_path / "m.parquet", split="valid_unseen", task="some/other_world_task")
    line = one_error_line(evaluate(generated_root, tmp_path / "out", "--tracker", "passive", "--milestones", str(ms)))
    assert "m.parquet" in line and "no milestones for 18 of the 18 episodes" in line
    assert not (tmp_path / "out").exists()


def test_a_trajectory_the_splits_file_names_but_the_root_lacks(generated_root, tmp_path):
    world = tmp_path / "world"
    shutil.copytree(generated_root, world)
    victim = next((world / "json_2.1.0" / "valid_unseen").glob("*/*/traj_data.json"))
    victim.unlink()
    line = one_error_line(evaluate(world, tmp_path / "out"))
    assert "oct21.json" in line and "1 trajectories" in line and victim.parent.name in line
    assert not (tmp_path / "out").exists()


def test_every_episode_crashing_before_its_first_step_still_merges(generated_root, tmp_path, monkeypatch):
    from stages.evaluate import runner as rmod

    def crash(self, task, repeat_idx, ep, rows):
        raise RuntimeError("the scene cannot be built")

    monkeypatch.setattr(rmod.Worker, "_run", crash)
    res = evaluate(generated_root, tmp_path / "out", "--limit", "4")
    assert res.exit_code == 0, res.output
    run = tmp_path / "out" / "r"
    m = read_json(run / "metrics.json", METRICS)
    assert m["n"] == 4 and m["crashed"] == 4 and m["SR"]["value"] == 0 and m["GC"]["value"] == 0
    assert len(read_table(run / "episodes.parquet", EPISODES)) == 4
    assert read_table(run / "steps.parquet", STEPS).empty


def test_a_merge_that_fails_leaves_the_earlier_set_whole(generated_root, tmp_path, monkeypatch):
    from stages.evaluate import runner as rmod

    out = tmp_path / "out"
    assert evaluate(generated_root, out, "--limit", "1").exit_code == 0
    run = out / "r"
    before = {name: (run / name).read_bytes() for name in ARTIFACTS}

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rmod, "write_json", full_disk)
    res = evaluate(generated_root, out, "--limit", "2")
    assert res.exit_code == 2 and "No space left on device" in res.output, res.output
    assert {name: (run / name).read_bytes() for name in ARTIFACTS} == before
    assert not [p.name for p in run.iterdir() if p.name.startswith(".")]  # no temporary file left

    # A fresh run whose first merge fails leaves none of the three.
    res = evaluate(generated_root, out, "--limit", "1", "--run", "s")
    assert res.exit_code == 2
    assert not any((out / "s" / name).exists() for name in ARTIFACTS)


def test_report_refuses_a_run_without_metrics_json(generated_root, tmp_path):
    out = tmp_path / "out"
    assert evaluate(generated_root, out, "--limit", "1").exit_code == 0
    (out / "r" / "metrics.json").unlink()
    line = one_error_line(runner.invoke(app, ["report", "results", "--evaluate-dir", str(out),
                                              "--out", str(tmp_path / "rep")]))
    assert "incomplete run" in line and str(out / "r") in line
    assert not (tmp_path / "rep").exists()
