"""The learned agents' tables from small run folders: results, 2x2, ablation, errors and tasks with
the paper's figures beside ours, every number traced to a named run, and bad inputs refused."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.agents.learned import checkpoint as ckpt
from stages.report import paper
from tests.commands import one_error_line
from tests.report.helpers import episode_row, write_run

runner = CliRunner()
N = 8  # episodes per run


def agent(root: Path, kind: str, tracking: bool, rl: bool = True) -> tuple[str, str]:
    """A checkpoint folder holding what the report reads of one (its training), and its digest."""
    folder = root / "agents" / f"{kind}-{tracking}-{rl}"
    if not folder.exists():
        folder.mkdir(parents=True)
        ckpt.save(folder / "model.pt", {"kind": kind, "tracking": tracking, "phase": "a2c" if rl else "imitation",
                                        "model": {}})
    return str(folder), ckpt.digest(folder / "model.pt")


def run(root: Path, split: str, kind: str, tracker: str, wins: int, checkpoint: tuple[str, str],
        perception: str = "oracle", alfred: str = "world", name: str | None = None, milestones: str | None = None,
        n: int = N, track: dict | None = None) -> str:
    name = name or f"{split}-{kind}-{tracker}-{perception}-{Path(checkpoint[0]).name}"
    types = list(paper.TASK_TYPE_NAMES)
    eps = [episode_row(f"t/{i}", success=i < wins, run=name, split=split, agent=kind, tracker=tracker,
                       perception=perception, task_type=types[i % 2]) for i in range(n)]
    write_run(root / "evaluate", eps, spec={"alfred": str(root / alfred), "checkpoint": checkpoint[0],
                                            "checkpoint_digest": checkpoint[1], "milestones": milestones,
                                            **({"track": track} if track is not None else {})})
    return name


@pytest.fixture()
def runs(tmp_path):
    """Both agents: the 2x2 on valid_unseen (oracle), imitation only, the detector rows, valid_seen."""
    names = {}
    for kind in ("lstm", "vlnbert"):
        off, on, im = agent(tmp_path, kind, False), agent(tmp_path, kind, True), agent(tmp_path, kind, False, rl=False)
        names[kind] = {
            "off/none": run(tmp_path, "valid_unseen", kind, "none", 1, off),
            "off/proactive": run(tmp_path, "valid_unseen", kind, "proactive", 2, off),
            "on/none": run(tmp_path, "valid_unseen", kind, "none", 3, on),
            "on/proactive": run(tmp_path, "valid_unseen", kind, "proactive", 5, on),
            "imitation": run(tmp_path, "valid_unseen", kind, "none", 0, im),
            "detector": run(tmp_path, "valid_unseen", kind, "none", 1 if kind == "lstm" else 0, off, "detector"),
            "binary": run(tmp_path, "valid_unseen", kind, "binary", 2, on, "detector"),
            "seen": run(tmp_path, "valid_seen", kind, "proactive", 6, on),
        }
    return tmp_path / "evaluate", names


def report(table: str, evaluate: Path, out: Path, *names: str):
    return runner.invoke(app, ["report", table, *names, "--evaluate-dir", str(evaluate), "--out", str(out),
                               *(["--plan", "none"] if table == "errors" else [])])


def test_results_name_the_training_and_stand_beside_the_paper(runs, tmp_path):
    evaluate, names = runs
    res = report("results", evaluate, tmp_path / "out")
    assert res.exit_code == 0, res.output
    d = pd.read_csv(tmp_path / "out" / "results.csv").set_index("model")
    base = "LSTM-L (trained without tracking, + RL) + none (oracle)"
    mtrack = "LSTM-L (trained with tracking, + RL) + proactive (oracle)"
    assert d.loc[base, "unseen_SR"] == pytest.approx(100 / N) and d.loc[base, "unseen_SR_paper"] == 8.70
    assert d.loc[mtrack, "unseen_SR"] == pytest.approx(500 / N) and d.loc[mtrack, "unseen_PLWSR_paper"] == 6.25
    assert d.loc[mtrack, "seen_SR"] == pytest.approx(600 / N) and d.loc[mtrack, "seen_GC_paper"] == 30.48
    assert d.loc[mtrack, "unseen_run"] == names["lstm"]["on/proactive"]
    assert d.loc[mtrack, "unseen_fingerprint"] == f"fp-{names['lstm']['on/proactive']}"
    # settings the paper has no figure for get none
    assert math.isnan(d.loc["LSTM-L (trained without tracking, + RL) + proactive (oracle)", "unseen_SR_paper"])
    assert math.isnan(d.loc["LSTM-L (trained without tracking, imitation only) + none (oracle)", "unseen_SR_paper"])
    md = (tmp_path / "out" / "results.md").read_text()
    assert "unseen SR paper" in md and "## Runs" in md
    for kind in names.values():
        for n in kind.values():
            assert f"| {n} |" in md and f"fp-{n}" in md
    assert (tmp_path / "out" / "results.png").stat().st_size > 0


def test_the_results_plot_has_a_row_per_model_and_the_paper_as_marks_on_its_settings_rows(runs):
    evaluate, names = runs
    from stages.report import stage
    from stages.report.inputs import resolve_runs

    table = stage.results_table(stage.load_runs(resolve_runs(None, evaluate)))
    unseen = next(p for p in table.plot.panels if p.title.startswith("unseen"))
    models = list(table.data["model"])
    assert unseen.categories == models and list(unseen.series) == ["SR", "PLWSR", "GC"]
    mtrack = models.index("LSTM-L (trained with tracking, + RL) + proactive (oracle)")
    untried = models.index("LSTM-L (trained without tracking, + RL) + proactive (oracle)")
    assert unseen.series["SR"][mtrack] == pytest.approx(500 / N)
    # The paper's figure is a mark on the bar of its setting's row, and no row else gets one.
    assert unseen.marks["SR"][mtrack] == 13.28 and unseen.marks["GC"][mtrack] == 20.20
    assert math.isnan(unseen.marks["SR"][untried])
    assert unseen.labels["SR"][mtrack] == f"{500 / N:.1f} n={N}"
    seen = next(p for p in table.plot.panels if p.title.startswith("seen"))
    assert seen.labels["SR"][models.index("LSTM-L (trained without tracking, + RL) + none (oracle)")] == "not run"
    assert table.plot.mark_label and table.plot.horizontal


def test_the_runs_table_counts_each_run_s_episodes_and_flags_a_sample_beside_a_whole_split(runs, tmp_path):
    evaluate, names = runs
    res = report("tasks", evaluate, tmp_path / "out")
    assert res.exit_code == 0, res.output
    md = (tmp_path / "out" / "tasks.md").read_text()
    assert f"| {names['lstm']['off/none']} | valid_unseen | {N} |" in md and "episodes: their figures" not in md
    sample = run(tmp_path, "valid_unseen", "lstm", "passive", 1, agent(tmp_path, "lstm", True), n=N // 2)
    res = report("tasks", evaluate, tmp_path / "out2")
    assert res.exit_code == 0, res.output
    md = (tmp_path / "out2" / "tasks.md").read_text()
    assert f"| {sample} | valid_unseen | {N // 2} |" in md
    assert f"- valid_unseen: runs of {N // 2}, {N} episodes: their figures are over different episodes" in md
    from stages.report import stage
    from stages.report.inputs import resolve_runs

    titles = [p.title for p in stage.results_table(stage.load_runs(resolve_runs(None, evaluate))).plot.panels]
    assert f"unseen (n = {N // 2} or {N} episodes per run)" in titles  # not the largest count alone


def test_results_show_the_whole_split_where_a_sample_of_the_same_model_exists(runs, tmp_path):
    evaluate, names = runs
    on = agent(tmp_path, "lstm", True)
    sample = run(tmp_path, "valid_unseen", "lstm", "proactive", 0, on, name="valid_unseen-lstm-proactive-s4", n=N // 2)
    res = report("results", evaluate, tmp_path / "out")
    assert res.exit_code == 0, res.output
    d = pd.read_csv(tmp_path / "out" / "results.csv").set_index("model")
    mtrack = "LSTM-L (trained with tracking, + RL) + proactive (oracle)"
    assert d.loc[mtrack, "unseen_run"] == names["lstm"]["on/proactive"]
    assert d.loc[mtrack, "unseen_SR"] == pytest.approx(500 / N)
    assert sample not in set(d.index)  # not a row named by its run either
    md = (tmp_path / "out" / "results.md").read_text()
    assert f"{names['lstm']['on/proactive']} ({N} episodes) is shown; {sample} ({N // 2})" in md
    # Two runs of one model with as many episodes each: neither is preferred, each row is named by its run.
    twin = run(tmp_path, "valid_unseen", "lstm", "proactive", 1, on, name="valid_unseen-lstm-proactive-twin")
    res = report("results", evaluate, tmp_path / "out2")
    assert res.exit_code == 0, res.output
    d = pd.read_csv(tmp_path / "out2" / "results.csv").set_index("model")
    assert {twin, names["lstm"]["on/proactive"], sample} <= set(d.index)
    assert d.loc[twin, "unseen_SR"] == pytest.approx(100 / N)


def test_the_2x2_is_tracking_at_training_by_test(runs, tmp_path):
    evaluate, names = runs
    res = report("2x2", evaluate, tmp_path / "out")
    assert res.exit_code == 0, res.output
    d = pd.read_csv(tmp_path / "out" / "2x2.csv")
    row = d[(d["split"] == "unseen") & (d["perception"] == "oracle")].set_index("train")
    assert [row.loc["−", "lstm_test_off"], row.loc["−", "lstm_test_on"], row.loc["+", "lstm_test_off"],
            row.loc["+", "lstm_test_on"]] == pytest.approx([100 / N, 200 / N, 300 / N, 500 / N])
    assert row.loc["+", "vlnbert_test_on_paper"] == 17.29 and row.loc["−", "lstm_test_on_paper"] == 10.48
    assert row.loc["+", "lstm_test_on_run"] == names["lstm"]["on/proactive"]
    # the imitation-only run fills no cell while an RL run of the same setting exists
    assert names["lstm"]["imitation"] not in set(d.filter(like="_run").stack())
    seen = d[(d["split"] == "seen") & (d["perception"] == "oracle")].set_index("train")
    assert seen.loc["+", "lstm_test_on"] == pytest.approx(600 / N) and seen.loc["−", "lstm_test_off_run"] == "not run"
    assert math.isnan(seen.loc["+", "lstm_test_on_paper"])  # the paper's Table 3 is unseen only
    md = (tmp_path / "out" / "2x2.md").read_text()
    assert "unseen oracle LSTM-L: both (62.50) > either alone (37.50 training, 25.00 test): the paper's order holds" in md


def test_a_2x2_cell_takes_the_whole_split_over_a_sample_whatever_their_names(runs, tmp_path):
    evaluate, names = runs
    off = agent(tmp_path, "lstm", False)
    run(tmp_path, "valid_unseen", "lstm", "none", 0, off, name="a-sample-named-first", n=N // 2)
    res = report("2x2", evaluate, tmp_path / "out")
    assert res.exit_code == 0, res.output
    d = pd.read_csv(tmp_path / "out" / "2x2.csv")
    assert (d.astype(str) == names["lstm"]["off/none"]).any().any()
    assert not (d.astype(str) == "a-sample-named-first").any().any()


def test_the_ablation_has_the_paper_s_rows_and_says_which_were_not_run(runs, tmp_path):
    evaluate, names = runs
    res = report("ablation", evaluate, tmp_path / "out")
    assert res.exit_code == 0, res.output
    d = pd.read_csv(tmp_path / "out" / "ablation.csv")
    lstm = d[d["agent"] == "LSTM-L"].set_index("row")
    assert list(lstm.index[:7]) == ["imitation only", "+ RL", "+ RL + detector", "+ binary", "+ passive",
                                    "+ proactive (M-Track)", "gt milestones"]
    assert lstm.loc["imitation only", "unseen_SR"] == 0.0 and lstm.loc["imitation only", "unseen_SR_paper"] == 1.82
    assert lstm.loc["+ RL", "unseen_SR"] == pytest.approx(100 / N) and lstm.loc["+ RL", "seen_GC_paper"] == 17.75
    assert lstm.loc["+ binary", "unseen_SR"] == pytest.approx(200 / N)
    assert lstm.loc["+ binary", "unseen_run"] == names["lstm"]["binary"]
    assert lstm.loc["+ passive", "status"] == "not run" and math.isnan(lstm.loc["+ passive", "unseen_SR"])
    assert lstm.loc["+ passive", "unseen_SR_paper"] == 15.22  # the paper's figure stays, ours is not invented
    vb = d[d["agent"] == "VLN-BERT-L"].set_index("row")
    assert vb.loc["+ RL + detector", "unseen_SR_detector_drop"] == pytest.approx(100 / N)  # oracle 1/8, detector 0
    md = (tmp_path / "out" / "ablation.md").read_text()
    assert "not run: LSTM-L + passive, LSTM-L + proactive (M-Track), LSTM-L gt milestones" in md


def _table(name: str, evaluate: Path, *names: str):
    from stages.report import stage
    from stages.report.inputs import resolve_runs

    runs = stage.load_runs(resolve_runs(list(names) or None, evaluate))
    return stage.train_test_table(runs) if name == "2x2" else stage.ablation_table(runs)


def test_the_2x2_plot_gives_each_bar_its_interval_and_episode_count_and_names_a_missing_one(runs):
    evaluate, names = runs
    # VLN-BERT-L's train + / test − run, rewritten with 4 episodes
    run(evaluate.parent, "valid_unseen", "vlnbert", "none", 1, agent(evaluate.parent, "vlnbert", True), n=4,
        name=names["vlnbert"]["on/none"])
    panels = {p.title: p for p in _table("2x2", evaluate).plot.panels}
    unseen, seen = panels["unseen, oracle perception"], panels["seen, oracle perception (the paper gives unseen only)"]
    assert unseen.categories[3] == "train + / test +"
    assert unseen.labels["LSTM-L"][3] == f"{500 / N:.1f}\nn={N}"
    assert unseen.labels["VLN-BERT-L"][2] == f"{100 / 4:.1f}\nn=4"  # the 4-episode run fills train + / test −
    lo, hi = unseen.intervals["LSTM-L"]
    assert lo[3] == pytest.approx(500 / N - 10) and hi[3] == pytest.approx(500 / N + 10)
    # The seen panel's title says the paper gives no figure there: its paper bars carry no label each.
    assert seen.labels["LSTM-L"][0] == "not run" and seen.labels["LSTM-L: paper"] == [""] * 4
    assert unseen.labels["LSTM-L: paper"][3] == "15.8"


def test_the_ablation_plot_puts_the_oracle_counterpart_on_the_paper_row_s_line(runs, tmp_path):
    evaluate, names = runs
    kept = tmp_path / "agents" / "kept"  # A2C ran, but selection kept an imitation epoch's model
    kept.mkdir()
    ckpt.save(kept / "model.pt", {"kind": "lstm", "tracking": False, "phase": "imitation", "model": {}})
    (kept / "metrics.json").write_text('{"updates": 6}')
    rl = run(tmp_path, "valid_unseen", "lstm", "none", 2, (str(kept), ckpt.digest(kept / "model.pt")), n=4)
    pick = [n for k, n in names["lstm"].items() if k not in ("off/none",)] + [rl]
    table = _table("ablation", evaluate, *pick)
    (panel,) = (p for p in table.plot.panels if p.title == "unseen")
    rows = [c.split(": ", 1)[1] for c in panel.categories]
    # the paper's rows only (no ', oracle' lines of their own); * where the row's run or its oracle twin
    # is an A2C recipe whose selection kept an imitation model
    assert rows == ["imitation only", "+ RL*", "+ RL + detector*", "+ binary", "+ passive", "+ proactive (M-Track)",
                    "gt milestones"]
    detector = rows.index("+ RL + detector*")
    assert panel.series["ours"][detector] == pytest.approx(100 / N)  # the detector run
    assert panel.series["ours, oracle perception in place of the detector"][detector] == pytest.approx(50.0)
    assert panel.labels["ours, oracle perception in place of the detector"][detector] == "50.0 n=4"
    assert panel.labels["ours, oracle perception in place of the detector"][0] == ""  # an oracle row has no twin
    assert panel.labels["ours"][rows.index("+ passive")] == "not run"
    assert panel.series["paper"][rows.index("+ passive")] == 15.22
    status = table.data.set_index("row").loc["+ RL", "status"]
    assert status == "ran; A2C ran, selection kept an imitation model"


def test_a_measured_zero_is_a_visible_line_and_a_missing_bar_is_not(tmp_path):
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    from stages.report.render import _bars
    from stages.report.tables import Panel, PlotSpec

    panel = Panel("t", ["a", "b", "c"], {"ours": [0.0, float("nan"), 5.0]},
                  {"ours": ([0.0, float("nan"), 3.0], [1.0, float("nan"), 8.0])}, {"ours": ["0.0", "not run", "5.0"]})
    fig, ax = plt.subplots()
    _bars(ax, panel, PlotSpec("t", "SR", [panel]))
    widths = [bar.get_linewidth() for bar in ax.patches]
    assert widths[0] > 0 and widths[1] == 0 and widths[2] > 0
    assert ax.patches[0].get_edgecolor()[3] > 0  # drawn, not a transparent outline
    texts = {t.get_text(): t.xy for t in ax.texts}
    assert texts["5.0"][1] == pytest.approx(8.0) and texts["not run"][1] == pytest.approx(0.0)  # above the whisker
    plt.close(fig)


def test_a_heatmap_with_more_series_than_categories_puts_the_series_down_the_rows():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    from stages.report.render import _heatmap
    from stages.report.tables import Panel, PlotSpec

    runs = {"run-a": [10.0, 20.0], "run-b": [30.0, 40.0], "run-c": [50.0, float("nan")]}
    panel = Panel("", ["Pick & Place", "Examine"], runs)
    fig, ax = plt.subplots()
    _heatmap(fig, ax, panel, PlotSpec("t", "%", [panel], heatmap=True))
    assert [t.get_text() for t in ax.get_yticklabels()] == list(runs)
    assert [t.get_text() for t in ax.get_xticklabels()] == panel.categories
    cells = {tuple(round(v) for v in t.get_position()): t.get_text() for t in ax.texts}
    assert cells[(1, 0)] == "20.0" and cells[(1, 2)] == "–"  # (column: Examine, row: run-a / run-c)
    plt.close(fig)


def test_errors_and_tasks_put_the_paper_beside_its_setting(runs, tmp_path):
    evaluate, names = runs
    pick = [names["lstm"]["off/none"], names["lstm"]["on/proactive"], names["vlnbert"]["on/proactive"],
            names["vlnbert"]["seen"]]
    res = report("errors", evaluate, tmp_path / "out", *pick[:3])
    assert res.exit_code == 0, res.output
    e = pd.read_csv(tmp_path / "out" / "errors.csv").set_index("row")
    assert e.loc["No error", f"{pick[0]}_paper"] == 76 and e.loc["No error", f"{pick[1]}_paper"] == 129
    assert e.loc["Navigation: Navigate to next subtask location", f"{pick[0]}_paper"] == 101
    assert e.loc["No error", pick[1]] == 5
    res = report("tasks", evaluate, tmp_path / "out", pick[0], pick[2], pick[3])
    assert res.exit_code == 0, res.output
    t = pd.read_csv(tmp_path / "out" / "tasks.csv").set_index("task_type")
    assert t.loc["pick_and_place_simple", f"{pick[2]}_completion_paper"] == 48
    assert t.loc["pick_and_place_simple", f"{pick[3]}_completion_paper"] == 63
    assert f"{pick[0]}_completion_paper" not in t.columns


def test_the_errors_plot_draws_each_paper_column_once_however_many_runs_stand_beside_it():
    from stages.report.tables import errors_table

    frame = pd.DataFrame({"failure": ["none", "interaction"], "next": ["", "collision"]})
    table = errors_table({"a": frame, "b": frame, "c": frame}, {"a": "L", "b": "L", "c": "V+M-Track"})
    (panel,) = table.plot.panels
    assert panel.categories[3:] == ["paper L (ALFRED valid_unseen)", "paper V+M-Track (ALFRED valid_unseen)"]
    # Shares of the episodes the paper's column counts (its 76 with no error).
    assert sum(v[3] for v in panel.series.values()) == pytest.approx(100.0)
    assert panel.series["No error"][3] == pytest.approx(9.27, abs=0.01)
    assert {"a_paper", "b_paper", "c_paper"} <= set(table.data.columns)  # the CSV keeps one column per run


def test_errors_md_counts_a_tracked_run_s_next_subtask_errors_by_what_the_tracker_fed():
    from stages.report.tables import fed_markdown

    frame = pd.DataFrame({"next": ["next_subtask"] * 3 + ["collision"],
                          "fed": ["failing", "later_checked", "later_checked", ""]})
    untracked = frame.assign(fed=["failing"] * 3 + [""])
    md = fed_markdown({"run-proactive": frame, "run-none": untracked}, ["run-proactive"])
    (row,) = [line for line in md.splitlines() if line.startswith("| run-proactive |")]
    assert row == "| run-proactive | 3 | 1 | 2 | 0 | 0 | 0 |"
    assert "run-none" not in md  # untracked runs are not listed
    assert fed_markdown({"run-none": untracked}, []) == ""


def test_errors_and_tasks_leave_out_a_sample_beside_its_whole_split_as_results_do(runs, tmp_path):
    evaluate, names = runs
    on = agent(tmp_path, "lstm", True)
    sample = run(tmp_path, "valid_unseen", "lstm", "proactive", 0, on, name="valid_unseen-lstm-proactive-s4", n=N // 2)
    whole = names["lstm"]["on/proactive"]
    for table in ("errors", "tasks"):
        res = report(table, evaluate, tmp_path / table)
        assert res.exit_code == 0, res.output
        csv = pd.read_csv(tmp_path / table / f"{table}.csv")
        assert not any(c.startswith(sample) for c in csv.columns)
        assert any(c.startswith(whole) for c in csv.columns)
        md = (tmp_path / table / f"{table}.md").read_text()
        assert f"{whole} ({N} episodes) is shown; {sample} ({N // 2}) of the same model is left out" in md


def test_bad_inputs_are_one_line_naming_the_runs(runs, tmp_path):
    evaluate, names = runs
    line = one_error_line(report("results", evaluate, tmp_path / "out", names["lstm"]["seen"], "gone-1", "gone-2"))
    assert "gone-1" in line and "gone-2" in line and "no such run" in line
    on = agent(tmp_path, "lstm", True)
    other = run(tmp_path, "valid_unseen", "lstm", "gt", 1, on, alfred="elsewhere")
    line = one_error_line(report("results", evaluate, tmp_path / "out", names["lstm"]["off/none"], other))
    assert "different worlds" in line and other in line and names["lstm"]["off/none"] in line
    test = run(tmp_path, "test_unseen", "lstm", "gt", 1, on)
    line = one_error_line(report("2x2", evaluate, tmp_path / "out", names["lstm"]["off/none"], test))
    assert "different splits" in line and "test_unseen: " + test in line
    a = run(tmp_path, "valid_unseen", "lstm", "passive", 1, on, milestones="m1.parquet", name="p1")
    b = run(tmp_path, "valid_unseen", "vlnbert", "passive", 1, on, milestones="m2.parquet", name="p2")
    line = one_error_line(report("ablation", evaluate, tmp_path / "out", a, b))
    assert "different builder milestones" in line and "m1.parquet: p1" in line and "m2.parquet: p2" in line
    settled = run(tmp_path, "valid_unseen", "lstm", "proactive", 4, on, name="settled",
                  track={"settle_interactions": True})
    line = one_error_line(report("ablation", evaluate, tmp_path / "out", names["lstm"]["on/proactive"], settled))
    assert "settled" in line and "settle_interactions" in line
    assert report("ablation", evaluate, tmp_path / "alone", settled).exit_code == 0  # alone it is one rule
    res = runner.invoke(app, ["report", "compare", names["lstm"]["on/proactive"], settled, "--evaluate-dir",
                              str(evaluate), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output  # a paired comparison may set the two rules against each other
    paper_rule = run(tmp_path, "valid_unseen", "lstm", "gt", 4, on, name="unsettled", track={"settle_interactions": False})
    assert report("ablation", evaluate, tmp_path / "same", names["lstm"]["on/proactive"], paper_rule).exit_code == 0
    scripted = write_run(evaluate, [episode_row("t/0")]).name
    line = one_error_line(report("2x2", evaluate, tmp_path / "out", scripted))
    assert "learned agent" in line and scripted in line


def test_gains_pair_every_run_with_its_agent_s_untracked_run(runs, tmp_path):
    evaluate, names = runs
    res = report("gains", evaluate, tmp_path / "out")
    assert res.exit_code == 0, res.output
    g = pd.read_csv(tmp_path / "out" / "gains.csv")
    lstm = g[(g["agent"] == "LSTM-L") & (g["split"] == "valid_unseen")].set_index("run")
    mine = names["lstm"]
    # the base is the RL agent trained and run without tracking with oracle perception, never the
    # imitation-only or the detector run, which are rows like any other
    assert set(lstm["base"]) == {mine["off/none"]}
    assert set(lstm.index) == {mine[k] for k in ("off/proactive", "on/none", "on/proactive", "imitation", "detector",
                                                  "binary")}
    row = lstm.loc[mine["on/proactive"]]
    assert (row["n"], row["SR_base"], row["SR_run"]) == (N, 100 / N, 500 / N)
    assert row["SR_diff"] == pytest.approx(400 / N) and row["SR_diff_lo"] > 0 and row["SR_verdict"] == "above 0"
    assert lstm.loc[mine["imitation"], "SR_diff"] == pytest.approx(-100 / N)
    assert lstm.loc[mine["imitation"], "training"] == "trained without tracking, imitation only"
    md = (tmp_path / "out" / "gains.md").read_text()
    assert "no untracked run of the agent trained without tracking" in md  # valid_seen has only a tracked run
    assert "paired percentile-bootstrap interval" in md and "## Runs" in md
    # `report all` writes it too
    res = runner.invoke(app, ["report", "all", "--evaluate-dir", str(evaluate), "--out", str(tmp_path / "all"),
                              "--plan", "none", "--tag-dir", str(tmp_path / "no-tag")])
    assert res.exit_code == 0, res.output
    assert pd.read_csv(tmp_path / "all" / "gains.csv").equals(g)


def test_gains_without_an_untracked_base_say_so_and_write_no_rows(runs, tmp_path):
    evaluate, names = runs
    res = report("gains", evaluate, tmp_path / "out", names["lstm"]["on/proactive"], names["vlnbert"]["seen"])
    assert res.exit_code == 0, res.output
    assert len(pd.read_csv(tmp_path / "out" / "gains.csv")) == 0
    md = (tmp_path / "out" / "gains.md").read_text()
    assert "No learned run to compare with its agent's untracked run." in md
    assert (tmp_path / "out" / "gains.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_detector_drop_compares_a_sample_with_the_oracle_run_on_the_sample_s_episodes(tmp_path):
    off = agent(tmp_path, "lstm", False)
    # the oracle run wins t/0 only, of 8; the detector ran a sample of 2 (t/0 and t/4) and won none
    oracle = run(tmp_path, "valid_unseen", "lstm", "none", 1, off)
    name = "valid_unseen-lstm-none-detector-sample"
    eps = [episode_row(f"t/{i}", success=False, run=name, agent="lstm", perception="detector") for i in (0, 4)]
    write_run(tmp_path / "evaluate", eps, spec={"alfred": str(tmp_path / "world"), "checkpoint": off[0],
                                                "checkpoint_digest": off[1], "milestones": None})
    res = report("ablation", tmp_path / "evaluate", tmp_path / "out", oracle, name)
    assert res.exit_code == 0, res.output
    d = pd.read_csv(tmp_path / "out" / "ablation.csv").set_index("row")
    # 1 of the 2 shared episodes against 0 of them: 50 points, not 1/8 - 0 over different episodes
    assert d.loc["+ RL + detector", "unseen_SR_detector_drop"] == pytest.approx(50.0)
    assert "oracle − detector (shared episodes)" in (tmp_path / "out" / "ablation.md").read_text()
