"""Numeric options out of range, and inputs of another world, are one error line naming them."""

from __future__ import annotations

import hashlib

import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from tests.commands import one_error_line

runner = CliRunner()


@pytest.mark.parametrize(("args", "names"), [
    (["evaluate", "--split", "valid_unseen", "--workers", "0"], ["workers", "command-line flag"]),
    (["evaluate", "--split", "valid_unseen", "--limit", "0"], ["--limit"]),
    (["world", "replay", "--limit", "-1"], ["--limit"]),
    (["world", "replay", "--max-trajectories", "-5"], ["max_trajectories", "command-line flag"]),
    (["world", "render", "--every", "0"], ["render_every"]),
    (["world", "show", "x", "--frames", "0"], ["--frames"]),
    (["prepare", "--generate", "--n-train", "0"], ["n_train"]),
    (["tag", "train", "--epochs", "0"], ["epochs"]),
    (["detect", "--split", "valid_unseen", "--score-thresh", "1.5"], ["score_thresh"]),
    (["detect", "--split", "valid_unseen", "--max-frames", "-1"], ["--max-frames"]),
    (["detect", "train", "--steps", "0"], ["steps"]),
    (["detect", "train", "--time-limit", "-1"], ["time_limit_min"]),
])
def test_numeric_options_are_range_checked(tmp_path, monkeypatch, args, names):
    monkeypatch.chdir(tmp_path)  # no params.yaml: the defaults, and nothing written here
    line = one_error_line(runner.invoke(app, args))
    assert all(n in line for n in names), line
    assert list(tmp_path.iterdir()) == []


def test_a_plan_of_another_world_is_refused(tmp_path):
    from stages.report.synthetic import SyntheticConfig, make_run
    from tests.alfred.factory import TASK, trajectory, write_root

    make_run(tmp_path / "runs" / "r", SyntheticConfig(episodes=4, max_steps=40), seed=0, split="valid_unseen",
             tracker="none")
    other = write_root(tmp_path / "other", {TASK: trajectory()})
    (tmp_path / "none.yaml").write_text("")
    res = runner.invoke(app, ["prepare", "--alfred", str(other), "--out", str(other / "prep"), "--split", "train",
                              "--params", str(tmp_path / "none.yaml")])
    assert res.exit_code == 0, res.output
    line = one_error_line(runner.invoke(app, ["report", "errors", "--evaluate-dir", str(tmp_path / "runs"),
                                              "--plan", str(other / "prep" / "actions.parquet"),
                                              "--out", str(tmp_path / "rep")]))
    assert "actions.parquet" in line and "none of the runs' " in line
    assert not (tmp_path / "rep").exists()


def test_an_interrupted_render_leaves_the_earlier_one(tmp_path):
    from stages.world.procgen import GenerateParams, generate

    world = tmp_path / "world"
    generate(GenerateParams(seed=3, validate="geometry", workers=1, n_train=1, n_valid=2, train_floor_plans=1,
                            unseen_floor_plans=1, objects_per_task=6), world)
    args = ["world", "render", "--alfred", str(world), "--split", "valid_unseen", "--out", str(tmp_path / "r"),
            "--every", "20", "--params", str(tmp_path / "p.yaml")]
    (tmp_path / "p.yaml").write_text("")
    assert runner.invoke(app, args).exit_code == 0
    out = tmp_path / "r" / "valid_unseen"

    def digest():
        return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(tmp_path.joinpath("r").rglob("*"))
                if p.is_file()}

    before = digest()
    assert (out / "index.parquet").exists() and any(out.glob("shard_*.npz"))
    last = sorted((world / "json_2.1.0" / "valid_unseen").glob("*/*/traj_data.json"))[-1]
    last.write_text("{ truncated")
    line = one_error_line(runner.invoke(app, [*args[:-4], "--every", "1", *args[-2:]]))
    assert "traj_data.json" in line
    assert digest() == before  # the earlier render whole, no staging folder left
