"""Torch files the tag commands read are loaded weights-only: a model that carries code is refused
unexecuted, and a corrupt model, checkpoint or feature cache is one error line naming it."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import torch
from typer.testing import CliRunner

from mtrack_cli.main import app
from tests.commands import one_error_line

runner = CliRunner()


class _Payload:
    """Unpickling this calls os.mkdir(marker): what a hostile model file could do instead."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return os.mkdir, (str(self.marker),)


def test_a_model_that_carries_code_is_refused_without_running_it(tmp_path):
    model = tmp_path / "model"
    model.mkdir()
    marker = tmp_path / "code-ran"
    torch.save({"config": _Payload(marker), "head_state": {}}, model / "model.pt")
    line = one_error_line(runner.invoke(app, ["tag", "--split", "valid_seen", "--model", str(model),
                                              "--root", str(tmp_path), "--out", str(tmp_path / "out")]))
    assert "model.pt" in line and "weights-only" in line
    assert not marker.exists() and not (tmp_path / "out").exists()


def test_a_truncated_model_is_one_error_line(tmp_path):
    model = tmp_path / "model"
    model.mkdir()
    torch.save({"config": {}, "head_state": {"w": torch.zeros(100, 100)}}, model / "model.pt")
    data = (model / "model.pt").read_bytes()
    (model / "model.pt").write_bytes(data[: len(data) // 2])
    line = one_error_line(runner.invoke(app, ["tag", "score", "--split", "valid_seen", "--model", str(model),
                                              "--root", str(tmp_path), "--out", str(tmp_path / "out")]))
    assert "model.pt" in line and "milestone-builder model" in line


def test_a_corrupt_training_checkpoint_or_feature_cache_is_one_error_line(tiny_params, tiny_model, tmp_path):
    out = tmp_path / "m"
    shutil.copytree(tiny_model, out)
    good = (out / "checkpoint.pt").read_bytes()
    (out / "checkpoint.pt").write_bytes(b"\x80\x02garbage" + bytes(range(256)))
    args = ["tag", "train", "--params", str(tiny_params), "--out", str(out), "--epochs", "7"]
    line = one_error_line(runner.invoke(app, args))
    assert "checkpoint.pt" in line and "training checkpoint" in line

    (out / "checkpoint.pt").write_bytes(good)
    caches = sorted((out / "cache").glob("*.pt"))
    assert caches
    for c in caches:
        c.write_bytes(c.read_bytes()[:100])
    line = one_error_line(runner.invoke(app, args))
    assert "cache" in line and "feature cache" in line and ".pt" in line
    assert (out / "checkpoint.pt").read_bytes() == good  # nothing was trained over it
