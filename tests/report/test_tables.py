"""The report tables' figures on hand-built runs: formulas, grouping, ordering, counts."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from stages.report.inputs import Run
from stages.report.tables import (
    ablation_table,
    builder_table,
    episode_metrics,
    errors_table,
    results_table,
    short_names,
    split_group,
    tasks_table,
)
from tests.report.helpers import episode_row


def make_run(split, tracker, rows, agent="perturbed", perception="oracle", metrics=None):
    name = f"{split}-{agent}-{tracker}-{perception}"
    eps = pd.DataFrame([{**r, "run": name, "split": split, "agent": agent, "tracker": tracker,
                         "perception": perception} for r in rows])
    return Run(name=name, path=__import__("pathlib").Path("/nonexistent") / name, episodes=eps, metrics=metrics)


def test_episode_metrics_are_alfreds_ratios_of_sums():
    eps = pd.DataFrame([
        episode_row("a", success=True, gc_met=2, gc_total=2, expert_length=10, plw_sr=0.5, plw_gc=0.5),
        episode_row("b", success=False, gc_met=1, gc_total=4, expert_length=30, plw_sr=0.0, plw_gc=0.1),
    ])
    m = episode_metrics(eps)
    assert m["SR"] == pytest.approx(0.5)
    assert m["GC"] == pytest.approx(3 / 6)  # not the mean of 1.0 and 0.25
    assert m["PLWSR"] == pytest.approx((0.5 * 10) / 40)  # weighted by expert length
    assert m["PLWGC"] == pytest.approx((0.5 * 10 + 0.1 * 30) / 40)


def test_split_groups():
    assert [split_group(s) for s in ("valid_unseen", "valid_seen", "test_unseen", "train")] == [
        "unseen", "seen", "unseen", "train"]


def test_results_rows_per_model_columns_per_split_group():
    runs = [
        make_run("valid_unseen", "none", [episode_row("a", True), episode_row("b")]),
        make_run("valid_seen", "none", [episode_row("a", True)]),
        make_run("valid_unseen", "proactive", [episode_row("a", True), episode_row("b", True)]),
    ]
    t = results_table(runs)
    d = t.data.set_index("model")
    assert d.loc["perturbed + none (oracle)", "unseen_SR"] == pytest.approx(50.0)
    assert d.loc["perturbed + none (oracle)", "seen_SR"] == pytest.approx(100.0)
    assert d.loc["perturbed + proactive (oracle)", "unseen_SR"] == pytest.approx(100.0)
    assert math.isnan(d.loc["perturbed + proactive (oracle)", "seen_SR"])
    assert list(t.data.columns[:4]) == ["model", "unseen_SR", "unseen_SR_lo", "unseen_SR_hi"]


def test_results_flag_metrics_json_that_disagrees_and_use_its_intervals():
    metrics = {k: {"value": 0.5, "lo": 0.25, "hi": 0.75} for k in ("SR", "GC", "PLWSR", "PLWGC")}
    metrics["SR"]["value"] = 0.9
    run = make_run("valid_unseen", "none", [episode_row("a", True), episode_row("b")], metrics=metrics)
    t = results_table([run])
    assert t.data["unseen_SR"][0] == pytest.approx(50.0)
    assert t.data["unseen_SR_lo"][0] == pytest.approx(25.0) and t.data["unseen_SR_hi"][0] == pytest.approx(75.0)
    assert any("'SR.value' is 0.9" in n for n in t.notes)


def test_ablation_orders_tracker_modes_and_computes_gain():
    rows_none = [episode_row("a", True), episode_row("b"), episode_row("c"), episode_row("d")]
    rows_pro = [episode_row("a", True), episode_row("b", True), episode_row("c"), episode_row("d")]
    runs = [make_run("valid_unseen", t, r) for t, r in
            (("gt", rows_pro), ("proactive", rows_pro), ("none", rows_none), ("passive", rows_none))]
    t = ablation_table(runs)
    assert list(t.data["tracker"]) == ["none", "passive", "proactive", "gt"]
    assert list(t.data["proactive"]) == [False, False, True, False]
    assert list(t.data["unseen_SR_gain"]) == pytest.approx([0.0, 0.0, 25.0, 25.0])


def test_tasks_completion_is_a_ratio_of_subtask_sums():
    rows = [
        episode_row("a", task_type="pick_and_place_simple", subtasks_total=4, subtasks_completed=4, success=True),
        episode_row("b", task_type="pick_and_place_simple", subtasks_total=6, subtasks_completed=0),
        episode_row("c", task_type="look_at_obj_in_light", subtasks_total=4, subtasks_completed=2),
    ]
    run = make_run("valid_unseen", "none", rows)
    t = tasks_table([run])
    d = t.data.set_index("name")
    assert list(d.index) == ["Pick & Place", "Examine"]  # only types that occur, in the paper's order
    assert d.loc["Pick & Place", f"{run.name}_completion"] == pytest.approx(40.0)
    assert d.loc["Pick & Place", f"{run.name}_SR"] == pytest.approx(50.0)
    assert d.loc["Examine", f"{run.name}_n"] == 1


def test_errors_table_counts_per_run_with_no_error_row():
    a = pd.DataFrame({"failure": ["none", "interaction", "navigation", "navigation", "crashed"],
                      "next": ["", "wander", "collision", "collision", ""]})
    b = pd.DataFrame({"failure": ["none", "none"], "next": ["", ""]})
    t = errors_table({"valid_unseen-x-none-oracle": a, "valid_unseen-x-gt-oracle": b})
    d = t.data
    rows = list(zip(d["error_type"], d["next_action"], strict=True))
    assert rows[0] == ("No error", "")
    assert rows[-1] == ("Crashed (not classified)", "")
    get = dict(zip(rows, d["valid_unseen-x-none-oracle"], strict=True))
    assert get[("No error", "")] == 1
    assert get[("Navigation failure", "")] == 2
    i = rows.index(("Navigation failure", ""))
    assert rows[i + 1] == ("", "Collision") and d["valid_unseen-x-none-oracle"][i + 1] == 2
    assert d["valid_unseen-x-gt-oracle"].sum() == 2
    assert t.headers == {"valid_unseen-x-none-oracle": "none", "valid_unseen-x-gt-oracle": "gt"}


def test_name_pattern_says_what_short_names_leave_out():
    from stages.report.tables import name_pattern

    assert name_pattern(["v-a-none-o", "v-a-gt-o"]) == "runs v-a-*-o"
    assert name_pattern(["only-one"]) == ""


def test_short_names_keep_what_differs():
    assert short_names(["a-b-c", "a-x-c"]) == {"a-b-c": "b", "a-x-c": "x"}
    assert short_names(["only-one"]) == {"only-one": "only-one"}
    assert short_names(["a-b", "a-b-c"]) == {"a-b": "a-b", "a-b-c": "a-b-c"}


def test_builder_table_puts_the_paper_beside_ours():
    t = builder_table({"valid_unseen": {"navigation": 91.0, "interaction": 98.0}, "gen_valid": {"navigation": 80.0}})
    d = t.data.set_index("target_type")
    assert d.loc["Navigation", "valid_unseen_paper"] == pytest.approx(90.62)
    assert d.loc["Interaction", "valid_unseen_ours"] == pytest.approx(98.0)
    assert math.isnan(d.loc["Interaction", "gen_valid_ours"])
    assert math.isnan(d.loc["Navigation", "gen_valid_paper"])
    assert list(t.data.columns)[1:3] == ["valid_unseen_ours", "valid_unseen_paper"]
