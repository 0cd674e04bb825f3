"""Fixtures for the tag tests: a tiny trained model on the generated world (no ALFRED needed)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml


@pytest.fixture(scope="session")
def tiny_root(generated_root: Path) -> Path:
    """The generated world: its train split to learn from, valid_seen to select on."""
    return generated_root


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
