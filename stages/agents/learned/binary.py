"""The binary-classifier baseline's head (paper section 4.3, Table 4 "Binary"): an MLP on a learned
agent's state that says whether the current step sentence is finished.

Trained after the agent (``mtrack train-agent --binary``): the frozen agent is unrolled with teacher
forcing along the imitation data's expert trajectories, fed one sentence at a time as tracker
``binary`` feeds it at test time, through the same ``init_state`` / ``step`` calls the agent makes
when it acts; the head learns from the agent's state (``StepOutput.memory``, what ``Agent.state()``
returns) alone, with the label "this is the sentence's last expert action" (the subgoal changes at
the next row, or the trajectory ends). ``<agent folder>/binary.pt`` stores the digest of the
``model.pt`` it was fitted on, and is refused beside any other.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from stages.agents.learned import checkpoint as ckpt
from stages.agents.learned.dataset import ImitationSet, view_at
from stages.agents.learned.params import BinaryParams, TrainAgentParams
from stages.artifacts import atomic_path, read_torch, write_json
from stages.errors import MtrackError
from stages.progress import track
from stages.threads import set_threads

FORMAT = "mtrack.binary_head/v1"
FILE = "binary.pt"
METRICS = "agents.binary_metrics"
UNROLL_BATCH = 8  # (trajectory, annotation) items unrolled side by side


class BinaryHead(nn.Module):
    """state (N, D) -> logit (N,) that the current sentence is done."""

    def __init__(self, dim: int, hidden: int, dropout: float):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(), nn.Dropout(dropout), nn.Linear(hidden, 1))

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(state).squeeze(-1)


def head_path(checkpoint: str | Path) -> Path:
    """The head beside an agent: ``<folder>/binary.pt`` (a model.pt path: its folder's)."""
    p = Path(checkpoint)
    return (p if p.is_dir() else p.parent) / FILE


def last_step_labels(subgoal: np.ndarray) -> np.ndarray:
    """1 where the row is its subgoal's last (the next row's subgoal differs, or there is none)."""
    subgoal = np.asarray(subgoal)
    out = np.ones(len(subgoal), np.float32)
    if len(subgoal) > 1:
        out[:-1] = (subgoal[1:] != subgoal[:-1]).astype(np.float32)
    return out


@torch.no_grad()
def agent_states(model, ds: ImitationSet, items: list[int], what: str = "") -> tuple[np.ndarray, np.ndarray]:
    """The agent's state at every expert step of ``items`` (teacher forcing, one sentence fed at a
    time) and the steps' labels: (N, D) float32, (N,) float32."""
    model.eval()
    states, labels = [], []
    batches = [items[i : i + UNROLL_BATCH] for i in range(0, len(items), UNROLL_BATCH)]
    for idx in track(batches, f"agent states {what}".strip()):
        b = ds.batch(idx, tracking=True)
        lang, mask, li, valid = b["lang"], b["lang_mask"], b["lang_idx"], b["valid"]
        state = model.init_state(lang[li[:, 0]], mask[li[:, 0]])
        per_step = []
        for s in range(li.size(1)):
            out = model.step(state, lang[li[:, s]], mask[li[:, s]], view_at(b, s))
            state = out.state
            per_step.append(out.memory)
        mem = torch.stack(per_step, 1)  # (B, T, D)
        states.append(mem[valid].numpy().astype(np.float32))
        for i in idx:
            labels.append(last_step_labels(ds.trajectories[ds.items[i][0]].subgoal))
    if not states:
        return np.zeros((0, 0), np.float32), np.zeros(0, np.float32)
    return np.concatenate(states), np.concatenate(labels)


def scores(logits: torch.Tensor, y: torch.Tensor, threshold: float, pos_weight: float) -> dict[str, float]:
    """Loss, accuracy, precision, recall and F1 of the head's verdicts at ``threshold``."""
    loss = F.binary_cross_entropy_with_logits(logits, y, pos_weight=torch.tensor(pos_weight))
    pred = torch.sigmoid(logits) >= threshold
    truth = y > 0.5
    tp = float((pred & truth).sum())
    prec = tp / max(float(pred.sum()), 1.0)
    rec = tp / max(float(truth.sum()), 1.0)
    f1 = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    return {"loss": float(loss), "accuracy": float((pred == truth).float().mean()), "precision": prec, "recall": rec,
            "f1": f1, "positives": float(truth.float().mean())}


def balanced_weight(y: np.ndarray) -> float:
    """Negatives per positive: the weight that makes both classes count alike."""
    pos = float(np.sum(y > 0.5))
    return (len(y) - pos) / pos if pos else 1.0


def fit(x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray, p: BinaryParams, threshold: float,
        log: Callable[[str], None] = print) -> tuple[BinaryHead, list[dict[str, float]]]:
    """Train the head on (x, y); keep the epoch with the lowest valid_seen loss. Returns the head and
    one row per epoch (train loss, valid_seen scores)."""
    pos_weight = balanced_weight(y) if p.pos_weight == 0 else p.pos_weight
    torch.manual_seed(p.seed)
    head = BinaryHead(x.shape[1], p.hidden, p.dropout)
    opt = torch.optim.AdamW(head.parameters(), lr=p.lr, weight_decay=p.weight_decay)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    vxt, vyt = torch.from_numpy(vx), torch.from_numpy(vy)
    gen = torch.Generator().manual_seed(p.seed)
    pw = torch.tensor(pos_weight)
    curve, best, best_loss = [], None, math.inf
    for epoch in range(p.epochs):
        head.train()
        order = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for i in range(0, len(order), p.batch_size):
            j = order[i : i + p.batch_size]
            loss = F.binary_cross_entropy_with_logits(head(xt[j]), yt[j], pos_weight=pw)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(j)
        head.eval()
        with torch.no_grad():
            train_loss = float(F.binary_cross_entropy_with_logits(head(xt), yt, pos_weight=pw))
            v = scores(head(vxt), vyt, threshold, pos_weight) if len(vxt) else {}
        row = {"epoch": epoch + 1, "pos_weight": pos_weight, "train_loss": train_loss, "train_loss_running": total / max(len(xt), 1),
               **{f"valid_{k}": val for k, val in v.items()}}
        curve.append(row)
        vl = v.get("loss", train_loss)
        if vl < best_loss:
            best_loss, best = vl, {k: t.clone() for k, t in head.state_dict().items()}
        log(f"binary head epoch {epoch + 1}: train loss {train_loss:.4f}" +
            (f", valid_seen loss {v['loss']:.4f} F1 {v['f1']:.3f}" if v else ""))
    assert best is not None
    head.load_state_dict(best)
    return head.eval(), curve


def train_head(folder: str | Path, alfred: str, data: Path, p: TrainAgentParams, world, threshold: float,
               kind: str | None = None, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Fit the binary head of the agent in ``folder`` and write ``folder/binary.pt`` and
    ``folder/binary_metrics.json``."""
    from stages.agents.learned.policy import InputSpec
    from stages.agents.learned.train import Job, ensure_data

    set_threads(p.threads)
    t0 = time.time()
    path = ckpt.model_path(folder)
    model, d = ckpt.load_model(path, kind)
    spec = InputSpec(**d["inputs"])
    im = p.imitation
    mine = (im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens, im.encoder, im.max_sentence_tokens)
    theirs = (spec.max_objects, spec.side_objects, spec.frame_size, spec.max_instruction_tokens, spec.encoder,
              spec.max_sentence_tokens)
    if mine != theirs:
        raise MtrackError(f"{path}: field 'inputs' differs from params train_agent.imitation: the agent was trained on "
                          "other imitation data (give the params it was trained with)")
    job = Job(d["kind"], bool(d.get("tracking")), alfred, Path(folder), data)
    folders = ensure_data(job, p, world, log)
    sets = {s: ImitationSet(f, spec.max_objects, spec.side_objects, spec.frame_size, spec.max_instruction_tokens)
            for s, f in folders.items()}
    b = p.binary
    items = list(range(len(sets["train"])))
    if b.max_items and b.max_items < len(items):
        items = sorted(np.random.default_rng(b.seed).choice(items, b.max_items, replace=False).tolist())
    x, y = agent_states(model, sets["train"], items, "train")
    vx, vy = agent_states(model, sets["valid_seen"], list(range(len(sets["valid_seen"]))), "valid_seen")
    if not len(x) or not y.any():
        raise MtrackError(f"{folders['train']}: no expert step to learn the binary head from")
    t_states = time.time() - t0
    head, curve = fit(x, y, vx, vy, b, threshold, log)
    out = head_path(folder)
    payload = {"format": FORMAT, "agent_kind": d["kind"], "agent_digest": ckpt.digest(path),
               "agent_tracking": bool(d.get("tracking")), "state_dim": int(x.shape[1]),
               "config": {"hidden": b.hidden, "dropout": b.dropout}, "model": head.state_dict(),
               "params": dataclasses.asdict(b)}
    with atomic_path(out, ".pt") as tmp:
        torch.save(payload, tmp)
    best = min(curve, key=lambda r: r.get("valid_loss", r["train_loss"]))
    metrics = {"agent": d["kind"], "agent_digest": payload["agent_digest"], "threshold": threshold,
               "train_steps": int(len(x)), "train_items": len(items), "valid_steps": int(len(vx)),
               "train_positives": float(y.mean()), "selected_epoch": best["epoch"], "curve": curve,
               "states_s": round(t_states, 1), "wall_s": round(time.time() - t0, 1)}
    write_json(metrics, out.with_name("binary_metrics.json"), METRICS)
    return metrics


class StateHead:
    """A loaded head as the binary tracker calls it: state vector -> probability the sentence is done."""

    def __init__(self, head: BinaryHead, state_dim: int, path: Path):
        self.head, self.state_dim, self.path = head.eval(), state_dim, path

    @torch.no_grad()
    def __call__(self, state: np.ndarray) -> float:
        s = np.asarray(state, np.float32).reshape(-1)
        if s.shape[0] != self.state_dim:
            raise ValueError(f"{self.path}: the head reads a state of {self.state_dim} values, the agent gave {s.shape[0]}")
        return float(torch.sigmoid(self.head(torch.from_numpy(s)[None]))[0])


def load_head(checkpoint: str | Path, agent_digest: str) -> StateHead:
    """The head beside the agent ``checkpoint``, which must be the one it was fitted on (``agent_digest``
    is that model.pt's digest); anything else is one error line naming binary.pt."""
    path = head_path(checkpoint)
    if not path.is_file():
        raise MtrackError(f"{path}: no binary head beside this agent (train one with mtrack train-agent --binary "
                          f"--out {path.parent})")
    d = read_torch(path, "binary head")
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        got = d.get("format") if isinstance(d, dict) else type(d).__name__
        raise MtrackError(f"{path}: field 'format' is {got!r}, expected {FORMAT!r}")
    if d.get("agent_digest") != agent_digest:
        raise MtrackError(f"{path}: field 'agent_digest' is {d.get('agent_digest')!r}, but the agent model beside it "
                          f"is {agent_digest!r}: the head belongs to another agent checkpoint (retrain it with "
                          "mtrack train-agent --binary)")
    try:
        cfg = d["config"]
        head = BinaryHead(int(d["state_dim"]), int(cfg["hidden"]), float(cfg["dropout"]))
        head.load_state_dict(d["model"])
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise MtrackError(f"{path}: field 'model' does not fit a binary head ({str(exc)[:160]})") from exc
    return StateHead(head, int(d["state_dim"]), path)
