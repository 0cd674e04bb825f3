"""--params on every command: a file asked for must exist and parse; unknown sections are errors."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from tests.commands import COMMANDS, argv, one_error_line

runner = CliRunner()


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_params_file_that_was_asked_for_must_exist(tmp_path, command):
    res = runner.invoke(app, [*argv(command, out=tmp_path / "out"), "--params", str(tmp_path / "missing.yaml")])
    line = one_error_line(res)
    assert "missing.yaml" in line and "no such params file" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("text", "expect"), [
    ("evalute:\n  workers: 1\n", "unknown section(s) 'evalute'"),
    ("world:\n  fov: [60\n", "not valid YAML at line 3, column 1"),
])
def test_a_typo_in_params_is_one_line_naming_the_file(tmp_path, text, expect):
    p = tmp_path / "my params.yaml"
    p.write_text(text)
    res = runner.invoke(app, [*argv("world replay", out=tmp_path / "out", world=tmp_path), "--params", str(p)])
    line = one_error_line(res)
    assert str(p) in line and expect in line
    assert not (tmp_path / "out").exists()


def test_a_params_folder_is_one_line(tmp_path):
    line = one_error_line(runner.invoke(app, [*argv("report results", out=tmp_path / "out"), "--params",
                                              str(tmp_path)]))
    assert str(tmp_path) in line and "is a folder" in line


def test_without_params_yaml_the_defaults_apply(tmp_path, monkeypatch):
    from stages.report.synthetic import SyntheticConfig, make_run

    make_run(tmp_path / "runs" / "valid_unseen-perturbed-none-oracle", SyntheticConfig(episodes=4, max_steps=40),
             seed=0, split="valid_unseen", tracker="none")
    monkeypatch.chdir(tmp_path)  # no ./params.yaml here
    res = runner.invoke(app, argv("report results", runs=tmp_path / "runs", out=tmp_path / "rep"))
    assert res.exit_code == 0, res.output
    assert (tmp_path / "rep" / "results.md").exists()
