"""The report on real runs: `mtrack evaluate` on the generated world, then `mtrack report all` over them."""

from __future__ import annotations

import pandas as pd
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.artifacts import read_json, read_table
from stages.evaluate.schemas import EPISODES, METRICS

runner = CliRunner()
TRACKERS = ("none", "gt")


@pytest.fixture(scope="module")
def runs(generated_root, tmp_path_factory):
    """The perturbed agent, failing often enough to fill the error table, with and without tracking."""
    tmp = tmp_path_factory.mktemp("real_runs")
    params = tmp / "params.yaml"
    params.write_text("agents:\n  p_move_on: 0.5\n  p_wrong_object: 0.3\n  p_wander: 0.02\n  p_collide: 0.02\n")
    for tracker in TRACKERS:
        res = runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--agent", "perturbed", "--tracker", tracker,
                                  "--alfred", str(generated_root), "--out", str(tmp / "evaluate"), "--workers", "1",
                                  "--sample", "9", "--params", str(params)])
        assert res.exit_code == 0, res.output
    return tmp / "evaluate"


def test_report_all_on_real_runs(runs, generated_root, tmp_path):
    res = runner.invoke(app, ["report", "all", "--evaluate-dir", str(runs), "--plan", str(generated_root / "actions.parquet"),
                              "--tag-dir", str(tmp_path / "no_tag"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    for table in ("results", "errors", "ablation", "tasks"):
        assert (tmp_path / f"{table}.md").read_text().startswith("# ")
    names = [f"valid_unseen-perturbed-{t}-oracle" for t in TRACKERS]
    eps = {n: read_table(runs / n / "episodes.parquet", EPISODES) for n in names}
    n_eps = 9  # --sample 9 of the generated valid_unseen's 18 episodes
    assert all(len(e) == n_eps and not e["crashed"].any() for e in eps.values())
    # The error table accounts for every episode once, and its "No error" row is the runs' successes.
    errors = pd.read_csv(tmp_path / "errors.csv")
    top = errors[errors["next_action"].isna()].set_index("row")
    assert top[names].sum().tolist() == [n_eps, n_eps]
    assert top.loc["No error", names].tolist() == [int(eps[n]["success"].sum()) for n in names]
    assert any(eps[n]["success"].sum() < n_eps for n in names), "the perturbed agent should fail somewhere"
    # The ablation table's SR is each run's own.
    ablation = pd.read_csv(tmp_path / "ablation.csv")
    for n, tracker in zip(names, TRACKERS, strict=True):
        sr = ablation.loc[ablation["tracker"] == tracker].filter(like="SR").iloc[0, 0]
        assert sr == pytest.approx(100 * read_json(runs / n / "metrics.json", METRICS)["SR"]["value"])
