"""Tracker ``binary`` (the paper's binary-classifier baseline): the head on a learned agent's state
trains, the tracker moves on when it says so, and the head is refused beside another agent."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.agents.learned import checkpoint as ckpt
from stages.agents.learned.binary import agent_states, fit, head_path, last_step_labels, load_head
from stages.agents.learned.dataset import ImitationSet
from stages.agents.learned.train import Job, model_config
from stages.agents.learned.train import run as train_run
from stages.agents.protocol import Candidate
from stages.artifacts import read_table
from stages.errors import MtrackError
from stages.evaluate.schemas import STEPS
from stages.track.binary import BinaryTracker
from stages.track.params import TrackParams
from stages.world.params import WorldParams
from tests.agents.test_learned import tiny_params
from tests.commands import one_error_line

runner = CliRunner()


def test_the_label_is_the_last_expert_action_of_each_subgoal():
    assert last_step_labels(np.array([0, 0, 1, 1, 1, 2])).tolist() == [0, 1, 0, 0, 1, 1]
    assert last_step_labels(np.array([3])).tolist() == [1]


class _Head:
    """A fake head: the probability is the state's first value."""

    def __call__(self, state: np.ndarray) -> float:
        return float(state[0])


def test_the_binary_tracker_moves_on_exactly_when_the_head_says_so():
    t = BinaryTracker(_Head(), "make coffee", ["go to the mug", "pick it up", "go to the machine"], threshold=0.6)
    move = Candidate("MoveAhead")
    assert t.instruction().steps == ("go to the mug",) and t.tracking and not t.proactive
    t.see(np.array([0.2, 9.0]))
    assert t.after(move, True, [], []) == "pending p=0.20" and t.index == 0
    t.see(np.array([0.6, 0.0]))  # at the threshold: this action ended the sentence
    assert t.after(move, False, [], []) == "reached" and t.index == 1
    assert t.instruction().steps == ("pick it up",) and t.milestone() == "1:sentence 1"
    t.see(np.array([0.9]))
    assert t.after(move, True, [], []) == "reached"
    t.see(np.array([0.99]))
    assert t.after(move, True, [], []) == "reached last" and t.finished and t.completed == 3
    t.see(np.array([0.0]))
    assert t.after(move, True, [], []) == "done" and t.instruction().steps == ("go to the machine",)
    with pytest.raises(RuntimeError, match="see"):
        BinaryTracker(_Head(), "g", ["a"]).after(move, True, [], [])
    with pytest.raises(ValueError, match="state"):
        t.see(None)


@pytest.fixture(scope="module")
def agent(generated_root, tmp_path_factory):
    """A tiny LSTM-L trained by imitation on the shared generated world, and its imitation data."""
    tmp = tmp_path_factory.mktemp("binary_agent")
    p = tiny_params(a2c=dataclasses.replace(tiny_params().a2c, updates=0))
    train_run(Job("lstm", True, str(generated_root), tmp / "agent", tmp / "imitation"), p, WorldParams(), TrackParams(),
              log=lambda s: None)
    return tmp / "agent", tmp / "imitation"


def test_the_head_learns_from_the_agent_s_state_alone(agent):
    folder, data = agent
    p = tiny_params()
    model, d = ckpt.load_model(folder / "model.pt")
    im = p.imitation
    ds = ImitationSet(data / "train", im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens)
    x, y = agent_states(model, ds, list(range(len(ds))))
    assert x.shape == (len(y), d["config"]["hidden"]) and 0 < y.mean() < 0.5
    # Unweighted, the best constant guess scores the base rate's entropy: the head must do better,
    # so it reads the state, not only how often sentences end.
    q = float(y.mean())
    prior = -(q * np.log(q) + (1 - q) * np.log(1 - q))
    head, curve = fit(x, y, x[:0], y[:0], dataclasses.replace(p.binary, epochs=60, lr=3e-3, pos_weight=1.0), 0.5,
                      log=lambda s: None)
    assert curve[-1]["train_loss"] < 0.95 * prior < curve[0]["train_loss"]
    # balanced (the default), a probability of 0.5 is an even call: it says "done" where an end is likely
    _, curve = fit(x, y, x, y, dataclasses.replace(p.binary, epochs=30), 0.5, log=lambda s: None)
    assert curve[-1]["pos_weight"] == pytest.approx((1 - q) / q) and curve[-1]["valid_recall"] > 0.3
    # VLN-BERT-L's state is its state token, unrolled through the same step() its act() calls
    vb = ckpt.build_model("vlnbert", model_config("vlnbert", p, ds.sentences[0].shape[1]))
    vx, vy = agent_states(vb, ds, [0, 1])
    assert vx.shape == (len(vy), ds.sentences[0].shape[1]) and np.isfinite(vx).all()


def test_binary_mode_end_to_end_and_refusals(agent, generated_root, tmp_path):
    folder, data = agent
    params = tmp_path / "params.yaml"
    params.write_text("train_agent:\n  threads: 1\n  imitation:\n    max_trajectories: 6\n    workers: 1\n"
                      "  binary:\n    epochs: 5\n")
    res = runner.invoke(app, ["train-agent", "--agent", "lstm", "--binary", "--alfred", str(generated_root),
                              "--out", str(folder), "--data", str(data), "--params", str(params)])
    assert res.exit_code == 0, res.output
    assert head_path(folder).is_file() and (folder / "binary_metrics.json").is_file()
    with pytest.raises(MtrackError, match="field 'agent_digest'"):
        load_head(folder, "0" * 16)

    def evaluate(threshold: float, *extra, checkpoint=folder):
        p = tmp_path / f"p{threshold}.yaml"
        p.write_text(f"track:\n  binary_threshold: {threshold}\nworld:\n  max_steps: 12\n")
        return runner.invoke(app, ["evaluate", "--split", "valid_seen", "--alfred", str(generated_root), "--out",
                                   str(tmp_path / "ev"), "--workers", "1", "--limit", "2", "--tracker", "binary",
                                   "--agent", "lstm", "--checkpoint", str(checkpoint), "--params", str(p), *extra])

    # Threshold 0: the head's verdict always passes, so every action ends a sentence (the runner hands
    # the tracker the agent's state each step); threshold 1: a sigmoid never reaches it.
    res = evaluate(0.0, "--run", "all")
    assert res.exit_code == 0, res.output
    steps = read_table(tmp_path / "ev" / "all" / "steps.parquet", STEPS)
    for _, g in steps.groupby(["task", "repeat_idx"]):
        last = int(g["milestone"].str.split(":").str[0].astype(int).max())
        assert g["milestone"].tolist() == [f"{min(i, last)}:sentence {min(i, last)}" for i in range(len(g))]
        assert set(g["verdict"]) <= {"reached", "reached last", "done", "stop"} and "reached" in set(g["verdict"])
    res = evaluate(1.0, "--run", "never")
    assert res.exit_code == 0, res.output
    steps = read_table(tmp_path / "ev" / "never" / "steps.parquet", STEPS)
    assert (steps["milestone"] == "0:sentence 0").all()
    assert steps["verdict"].str.match(r"pending p=|stop").all()
    info = json.loads((tmp_path / "ev" / "never" / "run.json").read_text())
    assert info["spec"]["binary_digest"] == ckpt.digest(head_path(folder))

    # A scripted agent has no state; a head beside another model.pt, or none, is refused.
    line = one_error_line(runner.invoke(app, ["evaluate", "--split", "valid_seen", "--alfred", str(generated_root),
                                              "--tracker", "binary", "--agent", "expert"]))
    assert "--tracker" in line and "scripted" in line
    other = tmp_path / "other"
    other.mkdir()
    d = ckpt.load(folder / "model.pt")
    d["model"] = {k: v + 1 for k, v in d["model"].items()}
    ckpt.save(other / "model.pt", {k: v for k, v in d.items() if k != "format"})
    line = one_error_line(evaluate(0.5, "--run", "nohead", checkpoint=other))
    assert "binary.pt" in line and "no binary head" in line
    (other / "binary.pt").write_bytes(head_path(folder).read_bytes())
    line = one_error_line(evaluate(0.5, "--run", "foreign", checkpoint=other))
    assert "binary.pt: field 'agent_digest'" in line and "another agent checkpoint" in line
    assert not (tmp_path / "ev" / "foreign").exists()


def test_the_report_reads_a_learned_agent_s_real_runs(agent, generated_root, tmp_path):
    folder, _ = agent
    ev = tmp_path / "ev"
    for tracker in ("none", "gt"):
        res = runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--alfred", str(generated_root), "--out",
                                  str(ev), "--workers", "1", "--limit", "3", "--tracker", tracker, "--agent", "lstm",
                                  "--checkpoint", str(folder)])
        assert res.exit_code == 0, res.output
    out = tmp_path / "report"
    res = runner.invoke(app, ["report", "all", "--evaluate-dir", str(ev), "--plan",
                              str(generated_root / "actions.parquet"), "--tag-dir", str(tmp_path / "none"),
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    for name in ("none", "gt"):
        run = f"valid_unseen-lstm-{name}-oracle"
        fp = json.loads((ev / run / "run.json").read_text())["fingerprint"]
        for table in ("results", "errors", "2x2", "ablation", "tasks"):
            assert f"| {run} |" in (out / f"{table}.md").read_text() and fp in (out / f"{table}.md").read_text()
    import pandas as pd

    d = pd.read_csv(out / "results.csv").set_index("model")
    # the fixture's agent trained with tracking and no A2C update: its label says so
    assert "LSTM-L (trained with tracking, imitation only) + none (oracle)" in d.index
    cell = pd.read_csv(out / "2x2.csv").set_index("train").loc["+"]
    assert cell["lstm_test_off_run"] == "valid_unseen-lstm-none-oracle" and cell["lstm_test_on_run"] == "not run"
    errors = pd.read_csv(out / "errors.csv")
    top = errors[errors["next_action"].isna()]
    assert top["valid_unseen-lstm-none-oracle"].sum() == 3
