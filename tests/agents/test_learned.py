"""The learned agents on a generated world: what they see, how they rank, that they learn, resume
and refuse what does not belong to them. No ALFRED copy needed."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from stages.agents.learned import checkpoint as ckpt
from stages.agents.learned.dataset import VIEW_KEYS, ImitationSet
from stages.agents.learned.engine import discounted_returns, imitation_loss
from stages.agents.learned.features import (
    INTERACTION_INDICES,
    POLICY_ACTIONS,
    Seen,
    object_classes,
    object_table,
    tabulate,
    target_row,
    thumbnail,
)
from stages.agents.learned.params import TrainAgentParams
from stages.agents.learned.policy import LearnedAgent, rank_candidates
from stages.agents.learned.train import Job, input_spec, model_config
from stages.agents.learned.train import run as train_run
from stages.agents.protocol import Instruction, Observation, Task
from stages.detect.detection import Detection
from stages.errors import MtrackError
from stages.track.params import TrackParams
from stages.world.params import WorldParams
from stages.world.procgen import GenerateParams, generate

SMALL = dict(n_train=10, n_valid=4, train_floor_plans=2, unseen_floor_plans=1, objects_per_task=10)


def tiny_params(**over) -> TrainAgentParams:
    p = TrainAgentParams(threads=1, valid_episodes=2, valid_max_steps=30, checkpoint_every=1)
    p.imitation = dataclasses.replace(p.imitation, workers=1, max_trajectories=6)
    p.bc = dataclasses.replace(p.bc, epochs=2, batch_size=4, max_episode_steps=30)
    p.a2c = dataclasses.replace(p.a2c, updates=2, envs=2, rollout_steps=12)
    p.lstm = dataclasses.replace(p.lstm, d=32, hidden=48, class_dim=16, lr=3e-3)
    p.vlnbert = dataclasses.replace(p.vlnbert, layers=1, lr=1e-3)
    for k, v in over.items():
        setattr(p, k, v)
    return p


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("world")
    generate(GenerateParams(seed=5, validate="world", workers=1, **SMALL), out)
    return out


@pytest.fixture(scope="module")
def data(world, tmp_path_factory) -> Path:
    from stages.agents.learned.imitation import build

    out = tmp_path_factory.mktemp("imitation")
    p = tiny_params().imitation
    for split in ("train", "valid_seen"):
        summary = build(str(world), split, p, WorldParams(), out)
        assert summary["kept"] > 0
    return out


def _det(label: str, box, score=1.0, reachable=1.0, shape=(10, 10)) -> Detection:
    m = np.zeros(shape, bool)
    x0, y0, x1, y1 = box
    m[y0:y1, x0:x1] = True
    return Detection(label, score, tuple(float(v) for v in box), m, reachable)


# --- what a policy sees -------------------------------------------------------------------

def test_object_table_keeps_the_best_detections_and_encodes_them():
    index = {c: i for i, c in enumerate(object_classes())}
    dets = [_det("Mug", (0, 0, 2, 2), score=0.4), _det("Apple", (2, 2, 6, 6), score=0.9, reachable=0.0),
            _det("Bowl", (5, 5, 10, 10), score=0.9, reachable=1.0)]
    t = object_table(dets, 2, index, (10, 10))
    assert [d.label for d in t.kept] == ["Bowl", "Apple"]  # score first, then reachable
    assert t.classes.tolist() == [index["Bowl"], index["Apple"]]
    np.testing.assert_allclose(t.features[0], [0.5, 0.5, 1.0, 1.0, 0.25, 0.9, 1.0, 1.0], rtol=1e-6)
    empty = object_table([], 3, index, (10, 10))
    assert empty.classes.tolist() == [0, 0, 0] and not empty.features.any()
    # an unknown label is padding's class, but keeps its row
    c, f = tabulate([Seen("NotAType", 1.0, (0, 0, 1, 1), 1, 1.0)], 2, index, (10, 10))
    assert c.tolist() == [0, 0] and f[0, -1] == 1.0


def test_target_row_needs_the_iou_threshold():
    index = {c: i for i, c in enumerate(object_classes())}
    t = object_table([_det("Mug", (0, 0, 4, 4)), _det("Cup", (6, 6, 10, 10))], 4, index, (10, 10))
    want = np.zeros((10, 10), bool)
    want[6:10, 6:9] = True  # IoU 0.75 with the Cup
    assert t.kept[target_row(t, want)].label == "Cup"
    small = np.zeros((10, 10), bool)
    small[0:1, 0:2] = True  # IoU 0.125 with the Mug
    assert target_row(t, small) == -1 and target_row(t, None) == -1


def test_thumbnail_averages_blocks():
    rgb = np.zeros((6, 6, 3), np.uint8)
    rgb[:3, :3] = 200
    th = thumbnail(rgb, 2)
    assert th.shape == (3, 2, 2) and th[0, 0, 0] == 200 and th[0, 1, 1] == 0
    # Uneven blocks (300 / 32, 53 / 8): each thumbnail pixel is its block's mean, rounded.
    rng = np.random.default_rng(0)
    for (h, w), size in (((300, 300), 32), ((37, 53), 8)):
        rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        ys, xs = np.linspace(0, h, size + 1).astype(int), np.linspace(0, w, size + 1).astype(int)
        want = np.array([[[np.rint(rgb[ys[i] : ys[i + 1], xs[j] : xs[j + 1], c].astype(np.float64).mean())
                           for j in range(size)] for i in range(size)] for c in range(3)], np.uint8)
        np.testing.assert_array_equal(thumbnail(rgb, size), want)


def test_candidates_are_ranked_by_action_times_object_and_carry_detection_masks():
    dets = [_det("Mug", (0, 0, 3, 3)), _det("Cup", (5, 5, 9, 9))]
    a = torch.full((len(POLICY_ACTIONS),), -5.0)
    pickup = POLICY_ACTIONS.index("PickupObject")
    a[pickup] = 2.0
    a[POLICY_ACTIONS.index("MoveAhead")] = 1.0
    o = torch.zeros(len(INTERACTION_INDICES), 4)
    o[INTERACTION_INDICES.index(pickup), 1] = 3.0  # the Cup
    cands = rank_candidates(a, o, dets, 5)
    scores = [c.score for c in cands]
    assert scores == sorted(scores, reverse=True) and len(cands) == 5
    assert cands[0].action == "PickupObject" and np.array_equal(cands[0].mask, dets[1].mask)
    for c in cands:
        assert (c.mask is None) == (c.action not in {POLICY_ACTIONS[i] for i in INTERACTION_INDICES})
        if c.mask is not None:
            assert any(np.array_equal(c.mask, d.mask) for d in dets)
    # without detections no interaction is offered
    assert all(c.mask is None for c in rank_candidates(a, o, [], 20))


# --- learning ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["lstm", "vlnbert"])
def test_the_tiny_recipe_learns_and_a_seeded_run_repeats(data, kind):
    p = tiny_params()
    im = p.imitation
    ds = ImitationSet(data / "train", im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens)

    def fit(seed: int) -> list[float]:
        torch.manual_seed(seed)
        torch.set_num_threads(1)
        model = ckpt.build_model(kind, model_config(kind, p, ds.sentences[0].shape[1]))
        opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
        n, iters = (4, 25) if kind == "lstm" else (2, 12)
        batch = ds.batch(list(range(min(n, len(ds)))), tracking=True, max_steps=30 if kind == "lstm" else 16)
        out = []
        for _ in range(iters):
            loss = imitation_loss(model, batch, 1.0)
            opt.zero_grad()
            loss.loss.backward()
            opt.step()
            out.append(loss.loss.item())
        return out

    a, b = fit(0), fit(0)
    assert a == b  # bit-identical on one thread
    assert a[-1] < 0.7 * a[0]


@pytest.mark.parametrize("kind", ["lstm", "vlnbert"])
def test_teacher_forcing_gives_the_logits_of_stepping_one_step_at_a_time(data, kind):
    """unroll (one pass over a padded batch, each distinct row of fed instructions gathered once)
    equals ``step`` driven episode by episode, also where the fed segment changes mid-episode."""
    p = tiny_params()
    im = p.imitation
    ds = ImitationSet(data / "train", im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens)
    torch.manual_seed(0)
    model = ckpt.build_model(kind, model_config(kind, p, ds.sentences[0].shape[1])).eval()
    b = ds.batch(list(range(min(3, len(ds)))), tracking=True, max_steps=30)
    idx, valid = b["lang_idx"], b["valid"]
    assert any(len(set(row[v].tolist())) > 1 for row, v in zip(idx, valid, strict=True))  # a segment changes
    with torch.no_grad():
        acts, objs, _ = model.unroll(b)
        for i in range(idx.size(0)):
            one = {k: v[i : i + 1] for k, v in b.items() if k not in ("lang", "lang_mask")}
            first = idx[i, 0]
            state = model.init_state(b["lang"][first][None], b["lang_mask"][first][None])
            for s in range(int(valid[i].sum())):
                j = idx[i, s]
                out = model.step(state, b["lang"][j][None], b["lang_mask"][j][None],
                                 {k: v[:, s] for k, v in one.items() if k in VIEW_KEYS})
                state = out.state
                torch.testing.assert_close(out.action_logits[0], acts[i, s], atol=1e-5, rtol=1e-4)
                present = one["classes"][0, s] > 0
                torch.testing.assert_close(out.object_logits[0][:, present], objs[i, s][:, present],
                                           atol=1e-5, rtol=1e-4)


def test_returns_are_discounted_and_bootstrapped():
    r = torch.tensor([[1.0, 1.0, 1.0], [1.0, 2.0, 0.0]])
    valid = torch.tensor([[True, True, True], [True, True, False]])
    ret = discounted_returns(r, torch.zeros_like(r), valid, torch.tensor([10.0, 0.0]), 0.5)
    torch.testing.assert_close(ret[0], torch.tensor([1 + 0.5 + 0.25 + 1.25, 1 + 0.5 + 2.5, 1 + 5.0]))
    torch.testing.assert_close(ret[1, :2], torch.tensor([2.0, 2.0]))


class _NoWorld:
    def __getattr__(self, name):
        raise AssertionError(f"a learned agent read Task.world.{name}")


def test_a_learned_agent_reads_no_world_state(data, tmp_path):
    p = tiny_params()
    spec = input_spec(p)
    for kind in ("lstm", "vlnbert"):
        model = ckpt.build_model(kind, model_config(kind, p, 384))
        agent = LearnedAgent(model, spec, n_candidates=6)
        agent.reset(Task("t", 0, "goal", trajectory=None, world=_NoWorld()))
        rgb = np.zeros((10, 10, 3), np.uint8)
        obs = Observation(rgb=rgb, t=0, detections=[_det("Mug", (0, 0, 3, 3))], panorama=[[], [], []])
        cands = agent.act(obs, Instruction("put a mug away", ("pick up the mug",)))
        assert len(cands) == 6 and agent.state() is not None
        with pytest.raises(ValueError, match="frame"):
            agent.act(Observation(rgb=None, t=1), Instruction("g", ()))


def _train(world, data, out, kind="lstm", tracking=True, restart_changed=False, **over):
    job = Job(kind, tracking, str(world), out, data)
    return train_run(job, tiny_params(**over), WorldParams(), TrackParams(), log=lambda s: None,
                     restart_changed=restart_changed)


def test_train_agent_resumes_to_the_same_model_as_an_uninterrupted_run(world, data, tmp_path):
    whole = tmp_path / "whole"
    _train(world, data, whole)
    part = tmp_path / "part"
    p1 = tiny_params()
    _train(world, data, part, bc=dataclasses.replace(p1.bc, epochs=1), a2c=dataclasses.replace(p1.a2c, updates=0))
    m = _train(world, data, part)  # resumes: epoch 2, then A2C
    assert m["epochs"] == 2 and m["updates"] == 2
    a, b = ckpt.load(whole / "checkpoint.pt"), ckpt.load(part / "checkpoint.pt")
    for k in a["model"]:
        torch.testing.assert_close(a["model"][k], b["model"][k], rtol=0, atol=0)
    for name in ("model.pt", "model_imitation.pt", "curves.csv", "curves.png", "metrics.json"):
        assert (part / name).is_file()


def test_restart_changed_resumes_the_same_training_and_starts_a_changed_one_over(world, data, tmp_path):
    out = tmp_path / "agent"
    p = tiny_params()
    short = {"bc": dataclasses.replace(p.bc, epochs=1), "a2c": dataclasses.replace(p.a2c, updates=0)}
    _train(world, data, out, **short)
    before = (out / "checkpoint.pt").read_bytes()
    resolved = ckpt.load(out / "checkpoint.pt")["resolved"]
    m = _train(world, data, out, restart_changed=True, **short)  # the same run, finished: nothing to do
    assert m["epochs"] == 1 and (out / "checkpoint.pt").read_bytes() == before
    with pytest.raises(MtrackError, match="field 'resolved'"):
        _train(world, data, out, seed=1, **short)
    m = _train(world, data, out, restart_changed=True, seed=1, **short)
    assert m["epochs"] == 1 and ckpt.load(out / "checkpoint.pt")["resolved"] != resolved
    assert len((out / "curves.csv").read_text().strip().splitlines()) == 2  # header + the new run's one epoch


def test_evaluate_runs_a_trained_agent_and_refuses_foreign_checkpoints(world, data, tmp_path):
    from stages.agents.params import AgentParams
    from stages.evaluate.params import EvaluateParams
    from stages.evaluate.runner import RunSpec
    from stages.evaluate.runner import run as run_eval

    out = tmp_path / "agent"
    _train(world, data, out, a2c=dataclasses.replace(tiny_params().a2c, updates=0))
    model = out / "model.pt"

    def spec(agent="lstm", checkpoint=model, tracker="proactive"):
        return RunSpec(run="r", split="valid_seen", agent=agent, tracker=tracker if tracker != "proactive" else "gt",
                       perception="oracle", alfred=str(world), milestones=None,
                       evaluate=EvaluateParams(workers=1, bootstrap=10), track=TrackParams(),
                       agents=AgentParams(), world=dataclasses.replace(WorldParams(), max_steps=25),
                       checkpoint=str(checkpoint), checkpoint_digest=ckpt.digest(Path(checkpoint)))

    for tracker in ("none", "gt"):
        res = run_eval(spec(tracker=tracker), tmp_path / f"ev-{tracker}", limit=2)
        assert len(res.episodes) == 2 and not res.episodes["crashed"].any(), res.episodes["error"].tolist()
    with pytest.raises(MtrackError, match="field 'kind'"):
        run_eval(spec(agent="vlnbert"), tmp_path / "ev-kind", limit=1)
    d = ckpt.load(model)
    d["classes"] = d["classes"][:-1]
    other = tmp_path / "other.pt"
    ckpt.save(other, {k: v for k, v in d.items() if k != "format"})
    with pytest.raises(MtrackError, match="field 'classes'"):
        run_eval(spec(checkpoint=other), tmp_path / "ev-classes", limit=1)
    broken = tmp_path / "broken.pt"
    broken.write_bytes(b"\x00not a checkpoint")
    with pytest.raises(MtrackError, match="broken.pt: not a readable agent checkpoint"):
        run_eval(spec(checkpoint=broken), tmp_path / "ev-broken", limit=1)


def test_imitation_data_of_another_world_is_refused(world, data, tmp_path):
    from stages.agents.learned.imitation import check

    other = tmp_path / "other"
    generate(GenerateParams(seed=9, validate="geometry", workers=1, **SMALL), other)
    with pytest.raises(MtrackError, match="field 'world_id'"):
        check(data, "train", str(other), tiny_params().imitation)
    assert check(data, "train", str(world), tiny_params().imitation) == data / "train"


# --- what the imitation data teaches beyond the expert -----------------------------------------

def test_detours_add_labelled_ways_back_and_never_repeat_a_failed_move(world):
    from stages.agents.learned.imitation import record_trajectory
    from stages.alfred.reader import load_trajectory, locate, split_tasks

    root = locate(str(world))
    index = {c: i for i, c in enumerate(object_classes())}
    p = tiny_params().imitation
    failed_after, longer = 0, 0
    for task in list(split_tasks(root, "train"))[:4]:
        traj = load_trajectory(root.traj_path("train", task), "train", task)
        plain, why = record_trajectory(traj, root.root, dataclasses.replace(p, recovery=0.0), WorldParams(), index)
        assert plain and not why and len(plain) == len(traj.low_actions) + 1
        noisy, why = record_trajectory(traj, root.root, dataclasses.replace(p, recovery=1.0, recovery_max=3),
                                       WorldParams(), index)
        assert noisy and not why  # the detours return: the expert still reaches the goal
        longer += len(noisy) > len(plain)
        assert [r["t"] for r in noisy] == list(range(len(noisy)))
        for r in noisy:
            if not r["prev_success"]:
                failed_after += 1
                assert r["action"] != r["prev_action"]  # a blocked move is followed by something else
    assert longer == 4 and failed_after > 0


def test_a_failed_candidate_is_not_offered_again(data):
    p = tiny_params()
    model = ckpt.build_model("lstm", model_config("lstm", p, 384))
    agent = LearnedAgent(model, input_spec(p), n_candidates=4)
    agent.reset(Task("t", 0, "goal", trajectory=None))
    rgb = np.zeros((10, 10, 3), np.uint8)
    ins = Instruction("put a mug away", ("pick up the mug",))
    dets = [_det("Mug", (0, 0, 3, 3))]
    first = agent.act(Observation(rgb=rgb, t=0, detections=dets, panorama=[[], [], []]), ins)
    top = first[0]
    again = agent.act(Observation(rgb=rgb, t=1, last_action=top.action, last_success=False, last_rank=0,
                                  detections=dets, panorama=[[], [], []]), ins)
    assert len(again) == 4
    assert not any(c.action == top.action and (c.mask is None) == (top.mask is None) and
                   (c.mask is None or np.array_equal(c.mask, top.mask)) for c in again)
    ok = agent.act(Observation(rgb=rgb, t=2, last_action=again[0].action, last_success=True, last_rank=0,
                               detections=dets, panorama=[[], [], []]), ins)
    assert len(ok) == 4


def test_the_demo_summary_lists_learned_runs_with_their_training(tmp_path, capsys, monkeypatch):
    import json

    from stages.agents.learned.summary import main

    monkeypatch.setenv("COLUMNS", "200")

    agent = tmp_path / "agents" / "lstm-tracking-on"
    agent.mkdir(parents=True)
    (agent / "metrics.json").write_text(json.dumps({"tracking": True, "epochs": 3, "updates": 6, "imitation_s": 100.0,
                                                    "a2c_s": 20.0}))
    ci = {"value": 0.25, "lo": 0.1, "hi": 0.4}
    for name, checkpoint in (("vu-lstm-proactive", str(agent)), ("vu-expert-none", None)):
        run = tmp_path / "evaluate" / name
        run.mkdir(parents=True)
        (run / "run.json").write_text(json.dumps({"fingerprint": "f", "spec": {"checkpoint": checkpoint}}))
        (run / "metrics.json").write_text(json.dumps({"n": 8, "SR": ci, "GC": ci}))
    assert main([str(tmp_path / "evaluate")]) == 0
    out = capsys.readouterr().out
    assert "vu-lstm-proactive" in out and "25.0 [10.0, 40.0]" in out and "3 / 6" in out and "120" in out
    assert "vu-expert-none" not in out  # a scripted agent's run has no checkpoint
    assert main([str(tmp_path / "missing")]) == 2
