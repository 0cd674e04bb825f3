"""A crashed episode is a failure in every metric: SR, GC, PLWSR and PLWGC all count it."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.artifacts import read_json, read_table
from stages.evaluate.metrics import impute_unread, summarise
from stages.evaluate.params import EvaluateParams
from stages.evaluate.schemas import EPISODES, METRICS

runner = CliRunner()


def episodes(lengths, gc_totals, crashed) -> pd.DataFrame:
    """Episodes that succeed on the expert's path unless crashed (then nothing is met)."""
    ok = [not c for c in crashed]
    return pd.DataFrame({
        "success": ok, "gc_met": [g if o else 0 for g, o in zip(gc_totals, ok, strict=True)],
        "gc_total": gc_totals, "plw_sr": [float(o) for o in ok], "plw_gc": [float(o) for o in ok],
        "expert_length": lengths, "crashed": crashed, "error": ["" if o else "RuntimeError: boom" for o in ok],
    })


def test_a_crashed_episode_counts_with_its_tasks_length_and_goal_conditions():
    # Ten episodes, the last crashed: L* 10..90 then 100, goal conditions 1,2,3,... then 4.
    eps = episodes([10, 20, 30, 40, 50, 60, 70, 80, 90, 100], [1, 2, 3, 1, 2, 3, 1, 2, 3, 4], [False] * 9 + [True])
    m = summarise(eps, EvaluateParams(bootstrap=0))
    assert m["n"] == 10 and m["crashed"] == 1 and m["trajectory_unread"] == 0
    assert m["SR"]["value"] == pytest.approx(9 / 10)
    assert m["GC"]["value"] == pytest.approx(18 / 22)
    assert m["PLWSR"]["value"] == pytest.approx(450 / 550)
    assert m["PLWGC"]["value"] == pytest.approx(450 / 550)


def test_an_episode_whose_trajectory_was_never_read_is_a_failure_of_the_runs_mean_size():
    # Its length and goal conditions are unknown (0): it takes the others' means, 50 and 2.
    eps = episodes([10, 20, 30, 40, 50, 60, 70, 80, 90, 0], [1, 2, 3, 1, 2, 3, 1, 2, 3, 0], [False] * 9 + [True])
    m = summarise(eps, EvaluateParams(bootstrap=0))
    assert m["n"] == 10 and m["crashed"] == 1 and m["trajectory_unread"] == 1 and "mean" in m["note"]
    assert m["SR"]["value"] == pytest.approx(9 / 10)
    assert m["GC"]["value"] == pytest.approx(18 / 20)
    assert m["PLWSR"]["value"] == pytest.approx(450 / 500)
    filled, k = impute_unread(eps)
    assert k == 1 and filled.iloc[9][["expert_length", "gc_total"]].tolist() == [50, 2]
    assert "trajectory unread" in filled.iloc[9]["error"]


def _expected(world, split_eps):
    """L* and goal-condition totals straight from the traj_data.json files (ALFRED's counts)."""
    base = {"pick_and_place_simple": (1, 1), "pick_two_obj_and_place": (2, 2), "look_at_obj_in_light": (2, 1),
            "pick_clean_then_place_in_recep": (3, 1), "pick_heat_then_place_in_recep": (3, 1),
            "pick_cool_then_place_in_recep": (3, 1), "pick_and_place_with_movable_recep": (3, 1)}
    out = []
    for e in split_eps:
        doc = json.loads((world / "json_2.1.0" / "valid_unseen" / e["task"] / "traj_data.json").read_text())
        n, extra = base[doc["task_type"]]
        out.append((len(doc["plan"]["low_actions"]), n + (extra if doc["pddl_params"]["object_sliced"] else 0)))
    return out


@pytest.mark.parametrize("where", ["run", "trajectory"])
def test_evaluate_with_a_tenth_of_the_episodes_crashing(generated_root, tmp_path, monkeypatch, where):
    from stages.evaluate import runner as rmod

    split_eps = json.loads((generated_root / "splits" / "oct21.json").read_text())["valid_unseen"][:10]
    expected = _expected(generated_root, split_eps)
    crash = 3  # the fourth episode (a task of its own: the other annotations of it do not crash)
    real = getattr(rmod.Worker, "_run" if where == "run" else "trajectory")
    calls = []

    def run_then_crash(self, task, repeat_idx, *rest):
        calls.append((task, repeat_idx))
        if (task, repeat_idx) == (split_eps[crash]["task"], split_eps[crash]["repeat_idx"]):
            raise RuntimeError("boom")
        return real(self, task, repeat_idx, *rest)

    def read_then_crash(self, task):
        if (task, self._current) == (split_eps[crash]["task"], split_eps[crash]["repeat_idx"]):
            raise OSError(f"{task}: cannot read")
        return real(self, task)

    if where == "run":
        monkeypatch.setattr(rmod.Worker, "_run", run_then_crash)
    else:
        real_episode = rmod.Worker.episode

        def episode(self, task, repeat_idx):
            self._current = repeat_idx
            return real_episode(self, task, repeat_idx)

        monkeypatch.setattr(rmod.Worker, "episode", episode)
        monkeypatch.setattr(rmod.Worker, "trajectory", read_then_crash)
    res = runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--alfred", str(generated_root),
                              "--out", str(tmp_path), "--workers", "1", "--limit", "10", "--run", "r"])
    assert res.exit_code == 0, res.output
    m = read_json(tmp_path / "r" / "metrics.json", METRICS)
    eps = read_table(tmp_path / "r" / "episodes.parquet", EPISODES)
    assert m["n"] == 10 and m["crashed"] == 1 and eps["crashed"].tolist() == [i == crash for i in range(10)]
    assert not eps["success"].iloc[crash] and eps["success"].sum() == 9  # the expert succeeds elsewhere
    lengths = [le for le, _ in expected]
    gcs = [g for _, g in expected]
    if where == "run":  # the crashed episode carries its own task's figures
        assert m["trajectory_unread"] == 0
        assert (eps["expert_length"].iloc[crash], eps["gc_total"].iloc[crash]) == expected[crash]
    else:  # never read: the mean of the nine others
        others = [i for i in range(10) if i != crash]
        lengths[crash] = round(sum(lengths[i] for i in others) / 9)
        gcs[crash] = round(sum(gcs[i] for i in others) / 9)
        assert m["trajectory_unread"] == 1 and "note" in m
    ok_l = sum(le for i, le in enumerate(lengths) if i != crash)
    ok_g = sum(g for i, g in enumerate(gcs) if i != crash)
    assert m["SR"]["value"] == pytest.approx(0.9)
    assert m["GC"]["value"] == pytest.approx(ok_g / sum(gcs)) and m["GC"]["value"] < 1
    assert m["PLWSR"]["value"] == pytest.approx(ok_l / sum(lengths)) and m["PLWSR"]["value"] < 1
    assert m["PLWGC"]["value"] == pytest.approx(ok_l / sum(lengths))
