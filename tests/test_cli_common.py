"""mtrack_cli._common: the error convention and the OpenMP wait policy set before torch loads."""

from __future__ import annotations

import os

import pytest
import typer

from mtrack_cli._common import EXIT_USER_ERROR, handle_errors
from stages.errors import MtrackError


def _policy_seen(decorated) -> str | None:
    seen = {}

    def body() -> None:
        seen["policy"] = os.environ.get("OMP_WAIT_POLICY")

    decorated(body)()
    return seen["policy"]


def test_commands_default_to_passive_openmp_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    assert _policy_seen(handle_errors) == "PASSIVE"


def test_training_keeps_libgomps_default_wait_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    assert _policy_seen(handle_errors(omp_wait_policy=None)) is None


def test_a_users_wait_policy_wins(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    assert _policy_seen(handle_errors) == "ACTIVE"


# Every detect command keeps libgomp's default: training loses steps when idle threads sleep, and
# single-process inference runs faster with it (docs/history.md).
@pytest.mark.parametrize("argv", [["detect", "train"], ["detect", "score", "--split", "x"], ["detect", "--split", "x"]])
def test_every_detect_command_keeps_libgomps_default(monkeypatch: pytest.MonkeyPatch, argv: list[str]) -> None:
    from typer.testing import CliRunner

    from mtrack_cli import detect
    from mtrack_cli.main import app

    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    seen = {}

    def params_then_stop(*args, **kwargs):
        seen["policy"] = os.environ.get("OMP_WAIT_POLICY")
        raise MtrackError("stop before torch")

    monkeypatch.setattr(detect, "_params", params_then_stop)
    res = CliRunner().invoke(app, argv)
    assert res.exit_code == EXIT_USER_ERROR, res.output
    assert "stop before torch" in res.stderr
    assert seen["policy"] is None


def test_user_errors_exit_2() -> None:
    @handle_errors
    def body() -> None:
        raise MtrackError("params.yaml: field 'x' is wrong")

    with pytest.raises(typer.Exit) as exc:
        body()
    assert exc.value.exit_code == EXIT_USER_ERROR


def test_text_a_user_controls_is_printed_literally(tmp_path) -> None:
    from typer.testing import CliRunner

    from mtrack_cli.main import app

    weird = tmp_path / "[bold red]runs[/] [link=x]"
    res = CliRunner().invoke(app, ["report", "results", "--evaluate-dir", str(weird), "--out", str(tmp_path / "o")])
    assert res.exit_code == EXIT_USER_ERROR
    assert res.stderr.strip().splitlines() == [f"error: {weird}: no evaluation runs directory (run `mtrack evaluate` first)"]


def test_os_errors_are_one_line_naming_the_path(tmp_path) -> None:
    from typer.testing import CliRunner

    from mtrack_cli.main import app
    from stages.report.synthetic import SyntheticConfig, make_run

    make_run(tmp_path / "runs" / "r", SyntheticConfig(episodes=4, max_steps=40), seed=0, split="valid_unseen",
             tracker="none")
    (tmp_path / "afile").write_text("x")
    for out, reason in ((tmp_path / "afile", "exists and is not a folder"),
                        (tmp_path / "afile" / "sub", "is a file, not a folder")):
        res = CliRunner().invoke(app, ["report", "results", "--evaluate-dir", str(tmp_path / "runs"), "--out", str(out)])
        assert res.exit_code == EXIT_USER_ERROR, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and str(tmp_path / "afile") in lines[0] and reason in lines[0], res.output
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        res = CliRunner().invoke(app, ["report", "results", "--evaluate-dir", str(tmp_path / "runs"), "--out", str(ro)])
        assert res.exit_code == EXIT_USER_ERROR and "Permission denied" in res.stderr and str(ro) in res.stderr
