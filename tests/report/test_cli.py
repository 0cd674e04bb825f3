"""`mtrack report ...` end to end on small synthetic runs: files written, tables printed, bad input."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.report.synthetic import SyntheticConfig, make_run

runner = CliRunner()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("evaluate")
    for i, (split, tracker) in enumerate([("valid_unseen", "none"), ("valid_unseen", "proactive"), ("valid_seen", "none")]):
        make_run(root / f"{split}-perturbed-{tracker}-oracle", SyntheticConfig(episodes=12, max_steps=80), seed=i,
                 split=split, tracker=tracker)
    return root


def invoke(*args):
    return runner.invoke(app, ["report", *map(str, args)], catch_exceptions=False)


@pytest.mark.parametrize("table", ["errors", "results", "ablation", "tasks"])
def test_each_table_writes_md_csv_png(runs, tmp_path, table):
    res = invoke(table, "--evaluate-dir", runs, "--out", tmp_path, "--plan", "none") if table == "errors" else \
        invoke(table, "--evaluate-dir", runs, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    for ext in ("md", "csv", "png"):
        assert (tmp_path / f"{table}.{ext}").stat().st_size > 0
    assert (tmp_path / f"{table}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    csv = pd.read_csv(tmp_path / f"{table}.csv")
    md = (tmp_path / f"{table}.md").read_text()
    assert md.startswith("# ")
    if table == "errors":
        assert csv.columns[:3].tolist() == ["row", "error_type", "next_action"]
        assert "Navigation: Wander endlessly" in csv["row"].tolist()
        # one column per run, and every episode lands in exactly one top-level row
        eps = {c: 12 for c in csv.columns[3:]}
        top = csv[csv["next_action"].isna()]
        assert top[list(eps)].sum().tolist() == [12, 12, 12]
        assert "No error" in res.output
        assert "## The paper's table" in md and "| 101 | 0 | 78 | 0 |" in md
    if table == "results":
        assert "perturbed + proactive (oracle)" in md and "unseen SR" in md


def test_runs_can_be_named_and_the_plan_given(runs, tmp_path):
    res = invoke("errors", "valid_unseen-perturbed-none-oracle", "--runs", "valid_seen-perturbed-none-oracle",
                 "--evaluate-dir", runs, "--out", tmp_path, "--plan", "auto")
    assert res.exit_code == 0, res.output
    csv = pd.read_csv(tmp_path / "errors.csv")
    assert csv.columns[3:].tolist() == ["valid_unseen-perturbed-none-oracle", "valid_seen-perturbed-none-oracle"]


def test_unknown_run_is_one_line_exit_2(runs, tmp_path):
    res = invoke("results", "nope", "--evaluate-dir", runs, "--out", tmp_path)
    assert res.exit_code == 2
    assert "no such run" in res.output and "Traceback" not in res.output


def test_missing_evaluate_dir_is_exit_2(tmp_path):
    res = invoke("results", "--evaluate-dir", tmp_path / "none", "--out", tmp_path)
    assert res.exit_code == 2 and "mtrack evaluate" in res.output


def test_builder_table_from_score_files(tmp_path):
    tag = tmp_path / "tag"
    tag.mkdir()
    (tag / "score_valid_seen.json").write_text(json.dumps({"nav": {"f1": 0.92}, "inter": {"f1": 0.975}}))
    (tag / "score_valid_unseen.json").write_text(json.dumps({"nav": {"f1": 0.9}, "inter": {"f1": 0.97}}))
    res = invoke("builder", "--tag-dir", tag, "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    csv = pd.read_csv(tmp_path / "out" / "builder.csv").set_index("target_type")
    assert csv.loc["Navigation", "valid_seen_ours"] == pytest.approx(92.0)
    assert csv.loc["Interaction", "valid_unseen_paper"] == pytest.approx(97.17)
    (tag / "score_valid_seen.json").write_text(json.dumps({"accuracy": 0.9}))
    res = invoke("builder", "--tag-dir", tag, "--out", tmp_path / "out")
    assert res.exit_code == 2 and "score_valid_seen.json" in res.output and "no F1" in res.output


def test_bad_params_section_names_the_key(runs, tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("report:\n  errors:\n    collision_run: many\n")
    res = invoke("results", "--evaluate-dir", runs, "--out", tmp_path, "--params", p)
    assert res.exit_code == 2 and "collision_run" in res.output
