"""`mtrack detect train / --split / score` end to end on tiny synthetic shards."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.artifacts import read_json, read_table
from stages.detect.shards import write_shard
from stages.detect.stage import DETECTIONS
from stages.detect.synthetic import SyntheticFrames
from tests.detect.conftest import SIZE, TINY_YAML

runner = CliRunner()


@pytest.fixture
def setup(tmp_path: Path, frames_root: Path) -> tuple[Path, Path, Path]:
    params = tmp_path / "params.yaml"
    params.write_text(TINY_YAML)
    model = tmp_path / "model"
    res = runner.invoke(app, ["detect", "train", "--frames", str(frames_root), "--out", str(model),
                              "--params", str(params)])
    assert res.exit_code == 0, res.output
    return frames_root, model / "checkpoint.pt", params


def test_train_detect_score(setup, tmp_path: Path):
    frames, ckpt, params = setup
    assert ckpt.exists() and "checkpoint:" in runner.invoke(
        app, ["detect", "train", "--frames", str(frames), "--out", str(ckpt.parent), "--params", str(params)]
    ).output  # a finished run resumes and has nothing left to do
    out = tmp_path / "det.parquet"
    res = runner.invoke(app, ["detect", "--split", "valid_unseen", "--frames", str(frames), "--checkpoint", str(ckpt),
                              "--out", str(out), "--score-thresh", "0", "--params", str(params)])
    assert res.exit_code == 0, res.output
    df = read_table(out, DETECTIONS)
    assert f"wrote {len(df)} detections" in res.output
    score = tmp_path / "score.json"
    res = runner.invoke(app, ["detect", "score", "--split", "valid_unseen", "--frames", str(frames),
                              "--checkpoint", str(ckpt), "--out", str(score), "--params", str(params)])
    assert res.exit_code == 0, res.output
    assert "ALL" in res.output and "detect score: valid_unseen" in res.output
    assert read_json(score, "detect.score")["frames"] == 4


def test_corrupt_shard_is_one_line_error(setup):
    frames, ckpt, params = setup
    bad = frames / "valid_unseen" / "shard_00000.npz"
    bad.write_bytes(b"garbage")
    res = runner.invoke(app, ["detect", "--split", "valid_unseen", "--frames", str(frames), "--checkpoint", str(ckpt),
                              "--params", str(params)])
    assert res.exit_code == 2
    assert "shard_00000.npz: corrupt frame shard" in res.output


def test_class_mismatch_and_missing_checkpoint(setup, tmp_path: Path):
    frames, ckpt, params = setup
    s = SyntheticFrames(1, seed=0, size=SIZE)[0]
    s.object_types = ["Spaceship"] * len(s.object_types)
    write_shard(frames / "odd" / "shard_00000.npz", [s])
    res = runner.invoke(app, ["detect", "score", "--split", "odd", "--frames", str(frames), "--checkpoint", str(ckpt),
                              "--params", str(params)])
    assert res.exit_code == 2 and "Spaceship" in res.output and "checkpoint.pt" in res.output
    res = runner.invoke(app, ["detect", "--split", "valid_unseen", "--frames", str(frames),
                              "--checkpoint", str(tmp_path / "none.pt"), "--params", str(params)])
    assert res.exit_code == 2 and "no such checkpoint" in res.output


def test_missing_split_directory(tmp_path: Path):
    res = runner.invoke(app, ["detect", "train", "--frames", str(tmp_path), "--split", "train"])
    assert res.exit_code == 2 and "frame directory not found" in res.output


def test_precision_flag_reaches_the_checkpoint_and_bad_values_are_one_line(tmp_path: Path, frames_root: Path):
    from stages.detect.checkpoint import read_checkpoint

    params = tmp_path / "params.yaml"
    params.write_text(TINY_YAML)
    args = ["detect", "train", "--frames", str(frames_root), "--out", str(tmp_path / "m"), "--params", str(params)]
    res = runner.invoke(app, [*args, "--precision", "float16"])
    assert res.exit_code == 2 and "precision" in res.output and "Traceback" not in res.output
    res = runner.invoke(app, [*args, "--precision", "bfloat16", "--steps", "1"])
    assert res.exit_code == 0, res.output
    assert read_checkpoint(tmp_path / "m" / "checkpoint.pt")["params"]["train"]["precision"] == "bfloat16"
