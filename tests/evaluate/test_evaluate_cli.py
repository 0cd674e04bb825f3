"""`mtrack evaluate` on the generated world: artifacts, resume, crashes, and one-line errors on bad input."""

from __future__ import annotations

import pandas as pd
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.artifacts import read_json, read_table
from stages.evaluate.schemas import EPISODES, METRICS, STEPS
from tests.commands import one_error_line
from tests.track.test_milestones import write_milestones

runner = CliRunner()


def evaluate(tmp_path, root, *extra):
    args = ["evaluate", "--split", "valid_unseen", "--alfred", str(root), "--out", str(tmp_path / "ev"),
            "--workers", "1", *extra]
    return runner.invoke(app, args)


def test_unknown_agent_and_tracker(tmp_path):
    assert "unknown agent 'robot'" in one_error_line(
        runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--agent", "robot"]))
    assert "unknown tracker 'eager'" in one_error_line(
        runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--tracker", "eager"]))
    assert "unknown perception 'xray'" in one_error_line(
        runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--perception", "xray"]))


def test_milestones_of_another_split(tmp_path, generated_root):
    ms = write_milestones(tmp_path / "m.parquet", split="valid_seen")
    line = one_error_line(evaluate(tmp_path, generated_root, "--tracker", "passive", "--milestones", str(ms)))
    assert "m.parquet" in line and "'split'" in line and "valid_unseen" in line


def test_bad_detector_checkpoint(tmp_path, generated_root):
    bad = tmp_path / "checkpoint.pt"
    bad.write_bytes(b"not a checkpoint")
    line = one_error_line(evaluate(tmp_path, generated_root, "--tracker", "gt", "--perception", "detector",
                                   "--detector-checkpoint", str(bad)))
    assert "checkpoint.pt" in line


def test_run_resume_and_crash(tmp_path, generated_root, monkeypatch):
    res = evaluate(tmp_path, generated_root, "--limit", "2", "--tracker", "gt")
    assert res.exit_code == 0, res.output
    run = tmp_path / "ev" / "valid_unseen-expert-gt-oracle"
    eps = read_table(run / "episodes.parquet", EPISODES)
    steps = read_table(run / "steps.parquet", STEPS)
    m = read_json(run / "metrics.json", METRICS)
    assert len(eps) == 2 and m["n"] == 2 and set(m) >= {"SR", "GC", "PLWSR", "PLWGC"}
    assert m["SR"]["lo"] <= m["SR"]["value"] <= m["SR"]["hi"]
    assert (eps["steps"] > 0).all() and not eps["crashed"].any()
    assert set(steps.groupby(["task", "repeat_idx"]).size().index) == set(zip(eps["task"], eps["repeat_idx"], strict=True))
    assert steps["milestone"].str.contains("navigation:|interaction:").all()
    assert steps["target_distance"].notna().any()

    # Two more episodes: the first two are resumed, and one of the new ones crashes.
    from stages.evaluate import runner as rmod

    real = rmod.Worker._run
    calls = []

    def flaky(self, task, repeat_idx, ep, rows):
        calls.append((task, repeat_idx))
        if len(calls) == 1:
            raise RuntimeError("boom")
        return real(self, task, repeat_idx, ep, rows)

    monkeypatch.setattr(rmod.Worker, "_run", flaky)
    res = evaluate(tmp_path, generated_root, "--limit", "4", "--tracker", "gt")
    assert res.exit_code == 0, res.output
    assert "resumed: 2" in res.output
    assert len(calls) == 2
    eps2 = read_table(run / "episodes.parquet", EPISODES)
    assert len(eps2) == 4 and eps2["crashed"].sum() == 1
    crashed = eps2[eps2["crashed"]].iloc[0]
    assert "boom" in crashed["error"] and not crashed["success"]
    pd.testing.assert_frame_equal(eps2.iloc[:2].reset_index(drop=True), eps.reset_index(drop=True))

    # Other settings into the same folder: refused, unless --fresh.
    line = one_error_line(evaluate(tmp_path, generated_root, "--limit", "4", "--tracker", "gt", "--agent", "perturbed",
                                   "--run", "valid_unseen-expert-gt-oracle"))
    assert "fingerprint" in line


@pytest.mark.parametrize("tracker", ["none", "passive", "proactive"])
def test_trackers_run(tmp_path, generated_root, tracker):
    from stages.alfred.reader import locate, read_splits

    task, r = read_splits(locate(generated_root).splits_file, ["valid_unseen"])["valid_unseen"][0]
    ms = tmp_path / "m.parquet"
    from stages.artifacts import write_table
    from stages.track.milestones import MILESTONES_SCHEMA

    # Builder-style milestones in words: the desk, the clock, the lamp.
    df = pd.DataFrame({"task": [task] * 4, "split": ["valid_unseen"] * 4, "repeat_idx": [r] * 4, "step": [0, 1, 2, 3],
                       "high_idxs": [[0], [1], [2], [3]],
                       "targets": [["desk"], ["clock"], ["desk"], ["lamp"]],
                       "types": [["nav"], ["inter"], ["nav"], ["inter"]]})
    write_table(df, ms, MILESTONES_SCHEMA)
    res = evaluate(tmp_path, generated_root, "--limit", "1", "--tracker", tracker, "--milestones", str(ms))
    assert res.exit_code == 0, res.output
    eps = read_table(tmp_path / "ev" / f"valid_unseen-expert-{tracker}-oracle" / "episodes.parquet", EPISODES)
    assert len(eps) == 1 and not eps["crashed"].any(), eps["error"].tolist()


def test_a_full_run_resumed_over_a_sample_keeps_every_sampled_episode(tmp_path, generated_root):
    # One episode a part: the sample's parts are numbered by their place in the sample and the full
    # run's by their place in the split, so one number can name two different episodes.
    from stages.evaluate.runner import episode_list, locate, select

    params = tmp_path / "params.yaml"
    params.write_text("evaluate:\n  chunk: 1\n")
    split = episode_list(locate(generated_root), "valid_unseen")
    sample = select(split, sample=2)
    n = split.index(sample[1]) + 1  # the first n episodes hold both sampled ones
    assert n > 2
    res = evaluate(tmp_path, generated_root, "--tracker", "gt", "--params", str(params), "--sample", "2")
    assert res.exit_code == 0, res.output
    res = evaluate(tmp_path, generated_root, "--tracker", "gt", "--params", str(params), "--limit", str(n))
    assert res.exit_code == 0, res.output
    assert "resumed: 2" in res.output
    eps = read_table(tmp_path / "ev" / "valid_unseen-expert-gt-oracle" / "episodes.parquet", EPISODES)
    assert list(zip(eps["task"], eps["repeat_idx"], strict=True)) == split[:n]
