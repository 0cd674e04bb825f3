"""The run folder is <out>/<run> and nowhere else; --fresh deletes only a run's own folder."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from tests.commands import one_error_line

runner = CliRunner()


def evaluate(world, out, *extra):
    return runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--alfred", str(world), "--out", str(out),
                               "--workers", "1", "--limit", "1", *extra])


def tree(path) -> list[str]:
    return sorted(str(p.relative_to(path)) for p in path.rglob("*"))


@pytest.mark.parametrize("name", ["..", ".", "", "   ", "../x", "a/b", "x/..", "/ABS", "a\\b", "a\nb"])
def test_a_run_name_that_is_not_a_plain_name_is_refused_and_nothing_is_touched(generated_root, tmp_path, name):
    d = tmp_path / "D"
    (d / "out").mkdir(parents=True)
    (d / "keep.txt").write_text("a week of work")
    if name == "/ABS":
        name = str(tmp_path / "abs_run")
    before = tree(tmp_path)
    line = one_error_line(evaluate(generated_root, d / "out", "--run", name, "--fresh"))
    assert line.startswith("error: --run:") and "plain name" in line
    assert tree(tmp_path) == before  # nothing deleted, nothing written, inside --out or outside it


def test_a_split_that_would_make_a_path_is_refused_when_it_names_the_run(generated_root, tmp_path):
    line = one_error_line(evaluate(generated_root, tmp_path / "out", "--split", "../valid_unseen"))
    assert line.startswith("error: --split:")
    assert not (tmp_path / "valid_unseen-expert-none-oracle").exists() and not (tmp_path / "out").exists()


def test_fresh_deletes_nothing_that_is_not_this_runs_folder(generated_root, tmp_path):
    out = tmp_path / "out"
    (out / "victim").mkdir(parents=True)
    (out / "victim" / "thesis.tex").write_text("\\section{}")
    line = one_error_line(evaluate(generated_root, out, "--run", "victim", "--fresh"))
    assert "victim" in line and "run.json" in line and "deleted nothing" in line
    assert (out / "victim" / "thesis.tex").exists()

    # A file where the run folder would be
    (out / "afile").write_text("x")
    one_error_line(evaluate(generated_root, out, "--run", "afile", "--fresh"))
    assert (out / "afile").read_text() == "x"


def test_fresh_discards_this_runs_results_but_not_another_runs(generated_root, tmp_path):
    out = tmp_path / "out"
    res = evaluate(generated_root, out, "--run", "mine")
    assert res.exit_code == 0, res.output
    mine = out / "mine"
    assert (mine / "run.json").exists() and (mine / "metrics.json").exists()
    (mine / "stale.txt").write_text("from an earlier run")
    res = evaluate(generated_root, out, "--run", "mine", "--fresh")
    assert res.exit_code == 0, res.output
    assert "resumed" not in res.output and not (mine / "stale.txt").exists() and (mine / "metrics.json").exists()

    # Another run's folder renamed to this name is not this run's: --fresh refuses it.
    other = out / "other"
    mine.rename(other)
    info = json.loads((other / "run.json").read_text())
    assert info["spec"]["run"] == "mine"
    line = one_error_line(evaluate(generated_root, out, "--run", "other", "--fresh"))
    assert "'spec.run'" in line and "deleted nothing" in line
    assert (other / "metrics.json").exists()


def test_restart_changed_resumes_the_same_run_and_starts_a_changed_one_over(generated_root, tmp_path):
    out = tmp_path / "out"
    assert evaluate(generated_root, out, "--run", "r", "--limit", "2").exit_code == 0
    mine = out / "r"
    fp = json.loads((mine / "run.json").read_text())["fingerprint"]
    (mine / "stale.txt").write_text("from an earlier run")
    # The same settings (an interrupted dvc stage run again): resumed, nothing discarded.
    res = evaluate(generated_root, out, "--run", "r", "--limit", "2", "--restart-changed")
    assert res.exit_code == 0, res.output
    assert "resumed: 2 episodes" in res.output and (mine / "stale.txt").exists()
    # Other settings under the same run name: without the flag a one-line refusal, with it a new run.
    line = one_error_line(evaluate(generated_root, out, "--run", "r", "--limit", "2", "--tracker", "gt"))
    assert "'fingerprint'" in line and (mine / "stale.txt").exists()
    res = evaluate(generated_root, out, "--run", "r", "--limit", "2", "--tracker", "gt", "--restart-changed")
    assert res.exit_code == 0, res.output
    assert "resumed" not in res.output and not (mine / "stale.txt").exists()
    assert json.loads((mine / "run.json").read_text())["fingerprint"] != fp
    # It never discards a folder that is not this run's own.
    mine.rename(out / "other")
    line = one_error_line(evaluate(generated_root, out, "--run", "other", "--limit", "2", "--restart-changed"))
    assert "'spec.run'" in line and "deleted nothing" in line
    assert (out / "other" / "metrics.json").exists()
    assert one_error_line(evaluate(generated_root, out, "--run", "x", "--fresh", "--restart-changed")).startswith(
        "error: --fresh and --restart-changed")
