"""Reading the inputs: contract checks on runs, defensive reading of the tagger's scores."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from stages.artifacts import write_table
from stages.errors import ArtifactError, MtrackError
from stages.report.inputs import (
    EPISODES,
    METRICS_SCHEMA,
    STEPS,
    injected_category,
    load_plan_targets,
    load_run,
    object_type,
    parse_injected,
    read_builder_scores,
    resolve_runs,
)
from stages.report.params import ReportParams
from tests.report.helpers import Walk, episode_row, write_run


def test_schemas_are_stages_evaluates():
    # The report reads evaluate's own schemas, and must do so without loading the runner (torch); so do
    # the episode replay and the page (the mask encoding they share with detect is torch-free).
    import subprocess
    import sys

    from stages.evaluate import schemas

    assert EPISODES is schemas.EPISODES and STEPS is schemas.STEPS and METRICS_SCHEMA == schemas.METRICS
    code = ("import sys, stages.report.inputs, stages.report.episode, stages.report.html, stages.evaluate.recorded; "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_load_run_reads_the_contract(tmp_path):
    d = write_run(tmp_path, [episode_row("a", True), episode_row("b")], {"b": Walk().act("MoveAhead")})
    run = load_run(d)
    assert run.name == "valid_unseen-perturbed-none-oracle" and run.split == "valid_unseen"
    assert run.field("tracker") == "none"
    assert run.metrics["SR"]["value"] == pytest.approx(0.5)


def test_a_wrongly_typed_column_names_file_and_column(tmp_path):
    d = write_run(tmp_path, [episode_row("a", True)])
    df = pd.read_parquet(d / "episodes.parquet")
    df["steps"] = df["steps"].astype("int64")
    import pyarrow as pa

    from stages.artifacts import Schema

    wrong = Schema(EPISODES.name, EPISODES.version, {**EPISODES.columns, "steps": pa.int64()})
    write_table(df, d / "episodes.parquet", wrong)
    with pytest.raises(ArtifactError, match=r"episodes\.parquet: column 'steps' has type int64"):
        load_run(d)


@pytest.mark.parametrize("row", [episode_row("a", success=True, gc_met=1, gc_total=2),
                                 episode_row("a", success=False, gc_met=2, gc_total=2)])
def test_a_run_scored_by_another_success_rule_is_refused(tmp_path, row):
    # The env once required Stop as well: such a run's SR would not compare with the runner's.
    d = write_run(tmp_path, [episode_row("b", True), row])
    with pytest.raises(ArtifactError, match=r"episodes\.parquet: field 'success' disagrees .* 1 episode\(s\) \(first: a"):
        load_run(d)


def test_metrics_json_without_a_value_is_named(tmp_path):
    d = write_run(tmp_path, [episode_row("a", True)], metrics={"run": "x", "n": 1, "SR": {"lo": 0}})
    with pytest.raises(ArtifactError, match=r"metrics\.json: field 'SR\.value'"):
        load_run(d)


def test_resolve_runs_by_name_path_or_all(tmp_path):
    d = write_run(tmp_path, [episode_row("a", True)])
    assert resolve_runs([], tmp_path) == [d]
    assert resolve_runs([d.name], tmp_path) == [d]
    assert resolve_runs([str(d)], tmp_path / "elsewhere") == [d]
    with pytest.raises(MtrackError, match="no such run"):
        resolve_runs(["nope"], tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(MtrackError, match="no run holds episodes.parquet"):
        resolve_runs([], tmp_path / "empty")
    with pytest.raises(MtrackError, match="no evaluation runs directory"):
        resolve_runs([], tmp_path / "missing")


def test_object_types_follow_alfred_ids():
    assert object_type("Apple|-1.00|+0.90|+0.30") == "Apple"
    assert object_type("Apple|-1.00|+0.90|+0.30|AppleSliced_2") == "AppleSliced"
    assert object_type(None) is None


def test_plan_targets_from_the_prepare_actions_table(tmp_path):
    from stages.alfred.prepare import ACTIONS

    rows = [
        ("t/1", 0, "MoveAhead", None, None), ("t/1", 1, "PickupObject", "Pen|1|2|3", None),
        ("t/1", 2, "PutObject", "Pen|1|2|3", "Desk|0|0|0"), ("u/1", 0, "OpenObject", "Fridge|0|0|0", None),
    ]
    df = pd.DataFrame([{"task": t, "split": "valid_unseen", "step": i, "high_idx": h, "action": a,
                        "discrete": a, "object_id": o, "receptacle_object_id": r}
                       for i, (t, h, a, o, r) in enumerate(rows)])
    write_table(df, tmp_path / "actions.parquet", ACTIONS)
    plan = load_plan_targets(tmp_path, tasks=["t/1"])
    assert plan == {"t/1": {0: frozenset(), 1: frozenset({("PickupObject", "Pen")}),
                            2: frozenset({("PutObject", "Pen"), ("PutObject", "Desk")})}}


def test_injected_labels():
    assert parse_injected("moved_on_early@12:3") == ("moved_on_early", 12, 3)
    assert parse_injected("wander") == ("wander", -1, -1)
    aliases = ReportParams().injected_aliases
    got = [injected_category(k, aliases) for k in ("moved_on_early", "wrong_object", "wander", "collision", "x")]
    assert got == ["next_subtask", "other_object", "wander", "collision", None]


@pytest.mark.parametrize("doc, expect", [
    ({"nav": {"f1": 0.91, "precision": 0.9}, "inter": {"f1": 0.97}}, (91.0, 97.0)),
    ({"mtrack.schema": {"name": "tag.score", "version": 1},
      "per_type": {"navigation": {"F1": 90.5}, "interaction": {"F1": 96.0}}}, (90.5, 96.0)),
    ({"goal": {"nav": {"f1": 0.5}, "inter": {"f1": 0.5}}, "step": {"nav": {"f1": 0.8}, "inter": {"f1": 0.9}}},
     (80.0, 90.0)),
    ({"entity": {"NAV": 0.9, "INTER": 1.0}}, (90.0, 100.0)),
    # stages/tag's layout (run_score): percentages, every sentence under "all", then "fully_aligned"
    ({"split": "valid_seen", "coverage": {"coverage": 0.97},
      "all": {"sentences": 10, "micro": {"f1": 93.0}, "per_type": {"inter": {"f1": 97.5}, "nav": {"f1": 91.25}}},
      "fully_aligned": {"per_type": {"inter": {"f1": 99.0}, "nav": {"f1": 98.0}}}}, (91.25, 97.5)),
])
def test_builder_scores_are_read_defensively(tmp_path, doc, expect):
    p = tmp_path / "score_valid_seen.json"
    p.write_text(json.dumps(doc))
    s = read_builder_scores(p)
    assert (s["navigation"], s["interaction"]) == pytest.approx(expect)


def test_builder_scores_missing_type_names_file_and_field(tmp_path):
    p = tmp_path / "score_valid_seen.json"
    p.write_text(json.dumps({"nav": {"f1": 0.9}, "inter": {"precision": 0.9}}))
    with pytest.raises(ArtifactError, match=r"score_valid_seen\.json: no F1 for entity type\(s\) interaction"):
        read_builder_scores(p)
    p.write_text("{not json")
    with pytest.raises(ArtifactError, match="not valid JSON"):
        read_builder_scores(p)
    p.write_text(json.dumps({"nav": {"f1": 190}, "inter": {"f1": 0.9}}))
    with pytest.raises(ArtifactError, match=r"field 'nav' is 190"):
        read_builder_scores(p)


def test_find_plan_picks_the_table_holding_the_runs_tasks(tmp_path):
    from stages.alfred.prepare import ACTIONS
    from stages.report.inputs import find_plan

    d = write_run(tmp_path / "eval", [episode_row("t/1"), episode_row("t/2")])

    def table(path, tasks):
        df = pd.DataFrame([{"task": t, "split": "valid_unseen", "step": 0, "high_idx": 0, "action": "MoveAhead",
                            "discrete": "MoveAhead", "object_id": None, "receptacle_object_id": None} for t in tasks])
        write_table(df, path, ACTIONS)
        return path

    a = table(tmp_path / "a" / "actions.parquet", ["x/1"])
    b = table(tmp_path / "b" / "actions.parquet", ["t/1"])
    assert find_plan([tmp_path / "missing.parquet", a, b], [d]) == (b, 1, 2)
    assert find_plan([a], [d]) == (None, 0, 2)
