"""`mtrack report compare`: paired per-episode differences between runs of one split."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.errors import MtrackError
from stages.evaluate.metrics import paired_differences
from stages.report.compare import compare_table, pair, verdict
from stages.report.inputs import load_run
from stages.report.params import PairedParams, ReportParams
from stages.report.tables import episode_metrics
from tests.report.helpers import episode_row, write_run

runner = CliRunner()


def rows(run: str, wins: list[int], tracker: str = "none", split: str = "valid_unseen", gc=None) -> list[dict]:
    """One episode per entry of ``wins`` (1 = success), tasks t/0, t/1, ... in that order."""
    out = []
    for i, w in enumerate(wins):
        r = episode_row(task=f"t/{i}", success=bool(w), run=run, tracker=tracker, split=split, gc_total=2,
                        gc_met=2 if w else (gc[i] if gc else 0))
        out.append(r)
    return out


def test_identical_runs_differ_by_exactly_zero():
    # Paired resampling draws the same episodes for both runs, so equal runs have a zero-width
    # interval; two independent bootstraps of a 50% SR would spread over tens of points.
    a = pd.DataFrame(rows("a", [1, 0] * 20))
    d = paired_differences(a, a.copy(), bootstrap=500, confidence=0.95, seed=0)
    assert d["SR"] == {"a": 0.5, "b": 0.5, "diff": 0.0, "lo": 0.0, "hi": 0.0}


def test_a_run_that_wins_wherever_the_base_does_has_a_non_negative_interval():
    base = [1, 0, 0, 0, 1, 0, 0, 0, 0, 0] * 4
    better = [1, 1, 0, 0, 1, 0, 1, 0, 0, 0] * 4
    d = paired_differences(pd.DataFrame(rows("a", base)), pd.DataFrame(rows("b", better)), 2000, 0.95, 0)
    assert d["SR"]["diff"] == pytest.approx(0.2)
    assert 0.0 < d["SR"]["lo"] <= 0.2 <= d["SR"]["hi"]
    # the same runs compared the other way round
    r = paired_differences(pd.DataFrame(rows("b", better)), pd.DataFrame(rows("a", base)), 2000, 0.95, 0)
    assert r["SR"]["diff"] == pytest.approx(-0.2) and r["SR"]["hi"] < 0


def test_gc_and_plw_differences_use_the_run_metrics_definitions():
    a = pd.DataFrame(rows("a", [0, 0, 1, 0], gc=[1, 0, 2, 1]))
    b = pd.DataFrame(rows("b", [1, 0, 1, 0], gc=[0, 1, 0, 0]))
    b["expert_length"] = [10, 30, 10, 50]
    a["expert_length"] = b["expert_length"]
    d = paired_differences(a, b, 100, 0.95, 0)
    ma, mb = episode_metrics(a), episode_metrics(b)
    for k in ("SR", "GC", "PLWSR", "PLWGC"):
        assert d[k]["diff"] == pytest.approx(mb[k] - ma[k])


def test_unequal_or_empty_pairs_are_refused():
    a = pd.DataFrame(rows("a", [1, 0]))
    with pytest.raises(ValueError, match="same episodes"):
        paired_differences(a, a.iloc[:1], 10, 0.95, 0)
    with pytest.raises(ValueError, match="no episode"):
        paired_differences(a.iloc[:0], a.iloc[:0], 10, 0.95, 0)


def test_pair_aligns_episodes_by_task_and_keeps_only_shared_ones(tmp_path):
    full = load_run(write_run(tmp_path, rows("valid_unseen-perturbed-none-oracle", [0, 1, 0, 1, 0, 0])))
    # a --sample run: three of the episodes, written in another order
    sample = rows("valid_unseen-perturbed-proactive-oracle", [1, 1, 1, 1, 1, 1], tracker="proactive")
    sample = [sample[4], sample[0], sample[2]]
    part = load_run(write_run(tmp_path, sample))
    a, b = pair(full, part)
    assert a["task"].tolist() == b["task"].tolist() == ["t/0", "t/2", "t/4"]
    assert a["success"].tolist() == [False, False, False]
    table = compare_table(full, [part], PairedParams(bootstrap=200))
    row = table.data.iloc[0]
    assert (row["n"], row["n_run"], row["n_base"]) == (3, 3, 6)
    assert row["SR_base"] == 0.0 and row["SR_run"] == 100.0 and row["SR_diff"] == 100.0
    assert row["SR_verdict"] == "above 0"
    assert any("paired over the 3 episodes" in n for n in table.notes)


def test_runs_of_other_splits_or_no_shared_episode_are_one_clear_error(tmp_path):
    unseen = load_run(write_run(tmp_path, rows("valid_unseen-perturbed-none-oracle", [0, 1])))
    seen = load_run(write_run(tmp_path, rows("valid_seen-perturbed-none-oracle", [0, 1], split="valid_seen")))
    with pytest.raises(MtrackError, match="different splits"):
        pair(unseen, seen)
    other = rows("valid_unseen-perturbed-gt-oracle", [1], tracker="gt")
    other[0]["task"] = "elsewhere/9"
    lone = load_run(write_run(tmp_path, other))
    with pytest.raises(MtrackError, match="share no episode"):
        pair(unseen, lone)
    with pytest.raises(MtrackError, match="only the base run"):
        compare_table(unseen, [], PairedParams())


def test_verdict():
    assert verdict(0.1, 2.0) == "above 0"
    assert verdict(-2.0, -0.1) == "below 0"
    assert verdict(0.0, 1.0) == verdict(-1.0, 1.0) == "overlaps 0"


@pytest.fixture
def evaluate_dir(tmp_path):
    root = tmp_path / "evaluate"
    rng = np.random.default_rng(0)
    base = (rng.random(60) < 0.1).astype(int)
    write_run(root, rows("valid_unseen-perturbed-none-oracle", list(base)))
    write_run(root, rows("valid_unseen-perturbed-proactive-oracle", list(base | (rng.random(60) < 0.4)),
                         tracker="proactive"))
    write_run(root, rows("valid_unseen-perturbed-passive-oracle", list(base), tracker="passive"))
    write_run(root, rows("valid_seen-perturbed-none-oracle", [0, 1], split="valid_seen"))
    return root


def invoke(*args):
    return runner.invoke(app, ["report", "compare", *map(str, args)], catch_exceptions=False)


def test_cli_writes_the_three_files_in_the_order_asked(evaluate_dir, tmp_path):
    out = tmp_path / "report"
    res = invoke("valid_unseen-perturbed-none-oracle", "valid_unseen-perturbed-proactive-oracle",
                 "valid_unseen-perturbed-passive-oracle", "--evaluate-dir", evaluate_dir, "--out", out)
    assert res.exit_code == 0, res.output
    csv = pd.read_csv(out / "compare.csv")
    assert csv["run"].tolist() == ["valid_unseen-perturbed-proactive-oracle", "valid_unseen-perturbed-passive-oracle"]
    assert csv["SR_verdict"].tolist() == ["above 0", "overlaps 0"]
    assert csv.loc[1, ["SR_diff", "SR_diff_lo", "SR_diff_hi"]].tolist() == [0.0, 0.0, 0.0]
    md = (out / "compare.md").read_text()
    assert "paired percentile-bootstrap interval (2000 resamples" in md
    assert "from the run's metrics.json" not in md  # these brackets are not the runs' own intervals
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_seed_and_resamples_come_from_params(evaluate_dir, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text("report:\n  paired:\n    bootstrap: 50\n    seed: 3\n")
    res = invoke("valid_unseen-perturbed-none-oracle", "valid_unseen-perturbed-proactive-oracle",
                 "--evaluate-dir", evaluate_dir, "--out", tmp_path / "r", "--params", params)
    assert res.exit_code == 0, res.output
    assert "(50 resamples of the shared episodes, seed 3" in (tmp_path / "r" / "compare.md").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text("report:\n  paired:\n    confidence: 1.5\n")
    res = invoke("valid_unseen-perturbed-none-oracle", "valid_unseen-perturbed-proactive-oracle",
                 "--evaluate-dir", evaluate_dir, "--out", tmp_path / "r", "--params", bad)
    assert res.exit_code == 2 and "confidence" in res.output


@pytest.mark.parametrize("args, message", [
    (("valid_unseen-perturbed-none-oracle",), "only the base run"),
    (("valid_unseen-perturbed-none-oracle", "nope"), "no such run"),
    (("valid_unseen-perturbed-none-oracle", "valid_seen-perturbed-none-oracle"), "different splits"),
])
def test_cli_bad_input_is_one_line_exit_2(evaluate_dir, tmp_path, args, message):
    out = tmp_path / "report"
    res = invoke(*args, "--evaluate-dir", evaluate_dir, "--out", out)
    assert res.exit_code == 2, res.output
    assert message in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_report_params_default_bootstrap():
    assert ReportParams().paired == PairedParams(bootstrap=2000, confidence=0.95, seed=0)
