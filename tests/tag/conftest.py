"""Fixtures for the tag tests: a tiny ALFRED root (links into the real copy) and a tiny trained model."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

TINY_TRAIN = 24  # trajectories of valid_seen linked in as "train" (about 500 sentences)
TINY_VALID = 8


@pytest.fixture(scope="session")
def tiny_root(alfred_root: Path, tmp_path_factory) -> Path:
    """An ALFRED root of a few real trajectories: valid_seen's first ones as train, the next as valid_seen."""
    root = tmp_path_factory.mktemp("tiny_alfred")
    src = sorted((alfred_root / "json_2.1.0" / "valid_seen").glob("*/*/traj_data.json"))
    for split, files in (("train", src[:TINY_TRAIN]), ("valid_seen", src[TINY_TRAIN:TINY_TRAIN + TINY_VALID])):
        for f in files:
            dst = root / "json_2.1.0" / split / f.parent.parent.name / f.parent.name
            dst.mkdir(parents=True)
            os.symlink(f, dst / "traj_data.json")
    return root


@pytest.fixture(scope="session")
def tiny_params(tiny_root: Path, tmp_path_factory) -> Path:
    """params.yaml with the tiny recipe (seconds on one core)."""
    path = tmp_path_factory.mktemp("tag_params") / "params.yaml"
    path.write_text(yaml.safe_dump({"tag": {
        "root": str(tiny_root), "head": "bilstm", "lstm_hidden": 64, "proj_dim": 0, "epochs": 6, "batch_size": 16,
        "lr": 0.01, "threads": 1, "dropout": 0.0, "min_steps": 0, "encode_batch_size": 64, "seed": 3,
    }}))
    return path


@pytest.fixture(scope="session")
def tiny_model(tiny_params: Path, tmp_path_factory) -> Path:
    """A model trained with the tiny recipe through the CLI; returns its directory."""
    from typer.testing import CliRunner

    from mtrack_cli.main import app

    out = tmp_path_factory.mktemp("tag_model")
    res = CliRunner().invoke(app, ["tag", "train", "--params", str(tiny_params), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out
