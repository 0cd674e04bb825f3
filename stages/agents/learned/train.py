"""``mtrack train-agent``: behaviour cloning, then A2C in the world, with model selection on
valid_seen; resumable at every epoch and every ``checkpoint_every`` A2C updates.

Folder ``out/``: ``model.pt`` (the selected model, what ``mtrack evaluate --checkpoint`` loads),
``model_imitation.pt`` (the best model of the imitation phase alone), ``checkpoint.pt`` (the
latest training state), ``curves.csv`` + ``curves.png`` (learning curves), ``metrics.json``.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stages.agents.learned import checkpoint as ckpt
from stages.agents.learned import imitation
from stages.agents.learned.dataset import ImitationSet
from stages.agents.learned.engine import a2c_loss, discounted_returns, imitation_loss
from stages.agents.learned.features import POLICY_ACTIONS, object_classes
from stages.agents.learned.params import KINDS, TrainAgentParams
from stages.agents.learned.policy import InputSpec
from stages.artifacts import atomic_path, write_json
from stages.errors import MtrackError
from stages.progress import make_progress
from stages.threads import set_threads

METRICS = "agents.train_metrics"
CURVE_FIELDS = ("phase", "epoch", "update", "seconds", "imitation_loss", "action_accuracy", "valid_loss",
                "valid_accuracy", "valid_sr", "rl_return", "rl_success")


@dataclasses.dataclass
class Job:
    """What one train-agent call is: the agent, the tracking, the data and where it goes."""

    kind: str
    tracking: bool
    alfred: str
    out: Path
    data: Path
    milestones: str | None = None  # builder milestones of the train split (imitation segments, A2C tracker)


def input_spec(p: TrainAgentParams) -> InputSpec:
    im = p.imitation
    return InputSpec(im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens, im.encoder,
                     im.max_sentence_tokens)


def model_config(kind: str, p: TrainAgentParams, lang_dim: int) -> dict[str, Any]:
    im = p.imitation
    base = {"n_classes": len(object_classes()), "lang_dim": lang_dim, "max_objects": im.max_objects,
            "frame_size": im.frame_size}
    if kind == "lstm":
        m = p.lstm
        return {**base, "d": m.d, "hidden": m.hidden, "class_dim": m.class_dim, "dropout": m.dropout}
    v = p.vlnbert
    return {**base, "side_objects": im.side_objects, "layers": v.layers, "heads": v.heads, "class_dim": v.class_dim,
            "dropout": v.dropout, "panorama": v.panorama, "encoder": im.encoder}


def _resolved(job: Job, p: TrainAgentParams) -> dict[str, Any]:
    """What must match for a checkpoint to resume (budgets and time limits may change)."""
    d = asdict(p)
    for section, keys in (("bc", ("epochs", "time_limit_min", "patience")), ("a2c", ("updates", "time_limit_min"))):
        for k in keys:
            d[section].pop(k)
    # Where the work runs changes float order at most (imitation) or nothing (the rollouts).
    d["bc"].pop("processes")
    for k in ("backend", "workers"):
        d["a2c"].pop(k)
    for k in ("threads", "binary"):  # the binary head trains after the agent, apart from it
        d.pop(k)
    return json.loads(json.dumps({"kind": job.kind, "tracking": job.tracking, "milestones": job.milestones,
                                  "params": d}))


def _lr(kind: str, p: TrainAgentParams) -> float:
    return p.lstm.lr if kind == "lstm" else p.vlnbert.lr


def _model_payload(job: Job, model, config: dict, spec: InputSpec, extra: dict) -> dict[str, Any]:
    return {"kind": job.kind, "config": config, "classes": list(object_classes()), "actions": list(POLICY_ACTIONS),
            "inputs": asdict(spec), "tracking": job.tracking, "model": model.state_dict(), **extra}


class Selector:
    """Scores a model on the fixed valid_seen sample with the evaluation runner itself."""

    def __init__(self, job: Job, p: TrainAgentParams, world, track):
        self.job, self.p, self.world, self.track = job, p, world, track

    def sr(self, model_path: Path) -> float:
        from stages.agents.params import AgentParams
        from stages.evaluate.params import EvaluateParams
        from stages.evaluate.runner import RunSpec
        from stages.evaluate.runner import run as run_eval

        if self.p.valid_episodes <= 0:
            return math.nan
        folder = self.job.out / "select"
        shutil.rmtree(folder, ignore_errors=True)
        spec = RunSpec(
            run="select", split="valid_seen", agent=self.job.kind, tracker="gt" if self.job.tracking else "none",
            perception="oracle", alfred=self.job.alfred, milestones=None,
            evaluate=EvaluateParams(workers=1, chunk=max(1, self.p.valid_episodes), bootstrap=10),
            track=self.track, agents=AgentParams(n_candidates=self.p.n_candidates),
            world=dataclasses.replace(self.world, max_steps=self.p.valid_max_steps),
            checkpoint=str(model_path), checkpoint_digest=ckpt.digest(model_path),
        )
        res = run_eval(spec, folder, sample=self.p.valid_episodes)
        set_threads(self.p.threads)  # the runner's worker set one thread
        shutil.rmtree(folder, ignore_errors=True)
        return float(res.metrics["SR"]["value"])


def _write_curves(out: Path, rows: list[dict]) -> None:
    with atomic_path(out / "curves.csv", ".csv") as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(CURVE_FIELDS))
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in CURVE_FIELDS})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    bc = [r for r in rows if r["phase"] == "imitation"]
    rl = [r for r in rows if r["phase"] == "a2c"]
    if bc:
        axes[0].plot([r["epoch"] for r in bc], [r["imitation_loss"] for r in bc], "o-", label="train")
        axes[0].plot([r["epoch"] for r in bc], [r["valid_loss"] for r in bc], "s--", label="valid_seen")
        axes[0].legend()
    axes[0].set(title="imitation loss", xlabel="epoch")
    if rl:
        axes[1].plot([r["update"] for r in rl], [r["rl_return"] for r in rl], ".-")
    axes[1].set(title="A2C: mean episode return", xlabel="update")
    xs = list(range(len(rows)))
    axes[2].plot(xs, [100 * r["valid_sr"] if r.get("valid_sr") not in ("", None) else math.nan for r in rows], "o-")
    # Name each point by what was scored (epoch e3, A2C update u6): a bare index read as an epoch.
    names = [f"e{r['epoch']}" if r["phase"] == "imitation" else f"u{r['update']}" for r in rows]
    axes[2].set_xticks(xs, names, fontsize=8)
    axes[2].set(title="valid_seen SR (fixed sample), %", xlabel="selection point (imitation epoch e, A2C update u)")
    fig.tight_layout()
    with atomic_path(out / "curves.png", ".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


TRAINING_FILES = ("checkpoint.pt", "model.pt", "model_imitation.pt", "curves.csv", "curves.png", "metrics.json")


def run(job: Job, p: TrainAgentParams, world, track, fresh: bool = False,
        log: Callable[[str], None] = print, restart_changed: bool = False) -> dict[str, Any]:
    """Train ``job.kind`` and write its folder; resumes from ``checkpoint.pt`` unless ``fresh`` (or,
    with ``restart_changed``, unless the checkpoint was trained with another agent, tracking or params)."""
    if job.kind not in KINDS:
        raise MtrackError(f"--agent: unknown learned agent '{job.kind}' (known: {', '.join(KINDS)})")
    set_threads(p.threads)
    out = job.out
    if fresh and (out / "checkpoint.pt").exists():
        for name in TRAINING_FILES:
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    # 1. the imitation data of train (learning) and valid_seen (the selection loss)
    timings: dict[str, float] = {}
    t0 = time.time()
    folders = ensure_data(job, p, world, log)
    timings["imitation_data_s"] = time.time() - t0
    im = p.imitation
    train = ImitationSet(folders["train"], im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens)
    valid = ImitationSet(folders["valid_seen"], im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens)
    segments = _segments(job.milestones) if job.tracking else None
    lang_dim = train.sentences[0].shape[1]
    spec = input_spec(p)
    config = model_config(job.kind, p, lang_dim)
    resolved = _resolved(job, p)

    torch.manual_seed(p.seed)
    np.random.seed(p.seed)
    model = ckpt.build_model(job.kind, config)
    if job.kind == "vlnbert":
        model.init_from_encoder()
    from stages.agents.learned.language import SentenceEncoder

    encoder = SentenceEncoder(p.imitation.encoder, p.imitation.max_sentence_tokens)  # loaded once: also A2C's
    model.class_words.fill(encoder, object_classes())
    opt = torch.optim.AdamW(model.parameters(), lr=_lr(job.kind, p), weight_decay=p.bc.weight_decay)
    st: dict[str, Any] = {"phase": "imitation", "epoch": 0, "update": 0, "best_sr": -1.0, "best_loss": math.inf,
                          "bad_epochs": 0, "curves": [], "seconds": 0.0, "bc_seconds": 0.0, "a2c_seconds": 0.0,
                          "bc_best_sr": -1.0}
    path = out / "checkpoint.pt"
    saved = ckpt.load(path) if path.exists() else None
    if saved is not None and restart_changed and saved.get("resolved") != resolved:
        log(f"{path}: trained with other settings: starting over (--restart-changed)")
        for name in TRAINING_FILES:
            (out / name).unlink(missing_ok=True)
        saved = None
    if saved is not None:
        if saved.get("resolved") != resolved:
            raise MtrackError(f"{path}: field 'resolved' differs from this call's agent, tracking or params: the folder "
                              f"holds another training run (pass --fresh to discard it, or another --out)")
        ckpt.check_compatible(path, saved, job.kind)
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optimizer"])
        st = saved["state"]
        ckpt.set_rng_state(saved["rng"])
        log(f"resuming {path}: phase {st['phase']}, epoch {st['epoch']}, update {st['update']}")
    selector = Selector(job, p, world, track)

    def save_checkpoint() -> None:
        ckpt.save(path, {**_model_payload(job, model, config, spec, {}), "optimizer": opt.state_dict(), "state": st,
                         "rng": ckpt.rng_state(), "resolved": resolved})

    def select(extra: dict) -> tuple[float, Path]:
        cand = out / "candidate.pt"
        ckpt.save(cand, _model_payload(job, model, config, spec, extra))
        sr = selector.sr(cand)
        return sr, cand

    # 2. imitation (data-parallel over bc.processes ranks, this process rank 0; one: as it always was)
    started = time.time()
    ranks = contextlib.nullcontext()
    if p.bc.processes > 1 and st["phase"] == "imitation" and st["epoch"] < p.bc.epochs:
        from stages.agents.learned.ddp import Ranks, Setup

        ranks = Ranks(Setup(job.kind, config, p, folders["train"], job.tracking, job.milestones), model, opt, train)
    with ranks as dp:
        _imitate(job, p, model, opt, train, valid, segments, st, dp, select, save_checkpoint, log)
    # 3. A2C, from the selected imitation model (the switch happens once, before the first update:
    # until then a resumed call with more epochs goes on imitating).
    if st["update"] < p.a2c.updates:
        if st["phase"] != "a2c":
            st["phase"] = "a2c"
            if (out / "model_imitation.pt").exists():
                model.load_state_dict(ckpt.load(out / "model_imitation.pt")["model"])
            for g in opt.param_groups:
                g["lr"] = _lr(job.kind, p) * p.a2c.lr_scale
            save_checkpoint()
        _a2c(job, p, world, track, model, config, opt, train, segments, st, save_checkpoint, select, log, encoder)
    timings["imitation_s"] = st["bc_seconds"]
    timings["a2c_s"] = st["a2c_seconds"]
    _write_curves(out, st["curves"])
    metrics = {"agent": job.kind, "tracking": job.tracking, "epochs": st["epoch"], "updates": st["update"],
               "valid_seen_sr_imitation": st["bc_best_sr"], "valid_seen_sr_selected": st["best_sr"],
               "valid_episodes": p.valid_episodes, "train_items": len(train), "train_steps": int(sum(
                   len(t) for t in train.trajectories.values())), **{k: round(v, 1) for k, v in timings.items()},
               "wall_s_this_call": round(time.time() - started, 1)}
    write_json(metrics, out / "metrics.json", METRICS)
    return metrics


def _imitate(job: Job, p: TrainAgentParams, model, opt, train: ImitationSet, valid: ImitationSet, segments,
             st: dict, dp, select, save_checkpoint, log) -> None:
    """Imitation epochs until the budget, the time limit or early stopping; ``dp``: the DDP group
    (stages.agents.learned.ddp) whose rank 0 this is, or None for one process."""
    out = job.out
    while st["phase"] == "imitation" and st["epoch"] < p.bc.epochs:
        if p.bc.time_limit_min and st["bc_seconds"] >= 60 * p.bc.time_limit_min:
            log(f"imitation time limit ({p.bc.time_limit_min} min) reached after {st['epoch']} epochs")
            break
        e0 = time.time()
        epoch = st["epoch"]
        model.train()
        losses, accs = [], []
        batches = _batches(train, p.bc.batch_size, p.seed + epoch, p.bc.max_batches_per_epoch)
        with make_progress() as progress:
            task = progress.add_task(f"{job.kind} imitation epoch {epoch + 1}/{p.bc.epochs}", total=len(batches))
            if dp is not None:
                dp.epoch(epoch)
            for idx in batches:
                if dp is None:
                    b = train.batch(idx, job.tracking, segments, p.bc.max_episode_steps)
                    loss = imitation_loss(model, b, p.bc.object_weight)
                    opt.zero_grad()
                    loss.loss.backward()
                    torch.nn.utils.clip_grad_norm_(model.parameters(), p.bc.grad_clip)
                    opt.step()
                    losses.append(loss.loss.item())
                    accs.append(loss.accuracy)
                else:
                    value, acc = dp.step(idx)
                    losses.append(value)
                    accs.append(acc)
                progress.update(task, advance=1,
                                description=f"{job.kind} imitation epoch {epoch + 1}/{p.bc.epochs} loss {np.mean(losses):.3f}")
        v_loss, v_acc = _valid_loss(model, valid, job.tracking, p)
        sr, cand = select({"phase": "imitation", "epoch": epoch + 1})
        st["bc_seconds"] += time.time() - e0
        row = {"phase": "imitation", "epoch": epoch + 1, "update": 0, "seconds": round(st["bc_seconds"], 1),
               "imitation_loss": round(float(np.mean(losses)), 4), "action_accuracy": round(float(np.mean(accs)), 4),
               "valid_loss": round(v_loss, 4), "valid_accuracy": round(v_acc, 4), "valid_sr": sr}
        st["curves"].append(row)
        log(f"epoch {epoch + 1}: loss {row['imitation_loss']:.3f}, valid_seen loss {v_loss:.3f} "
            f"accuracy {v_acc:.3f} SR {100 * sr:.1f} ({len(batches)} batches, {time.time() - e0:.0f} s)")
        better = (sr, -v_loss) > (st["best_sr"], -st["best_loss"])
        if better:
            st["best_sr"], st["best_loss"], st["bad_epochs"] = sr, v_loss, 0
            st["bc_best_sr"] = sr
            shutil.copyfile(cand, out / "model_imitation.pt")
            shutil.copyfile(cand, out / "model.pt")
        else:
            st["bad_epochs"] += 1
        cand.unlink(missing_ok=True)
        st["epoch"] = epoch + 1
        if st["bad_epochs"] >= p.bc.patience:
            log(f"no better valid_seen score for {p.bc.patience} epochs: imitation stops")
            st["phase"] = "a2c-ready"
        save_checkpoint()
        _write_curves(out, st["curves"])


def ensure_data(job: Job, p: TrainAgentParams, world, log: Callable[[str], None] = print) -> dict[str, Path]:
    """The imitation data of train (learning) and valid_seen (the selection loss), built if missing."""
    folders = {}
    for split in ("train", "valid_seen"):
        d = imitation.check(job.data, split, job.alfred, p.imitation)
        if d is None:
            log(f"building the imitation data of {split} into {job.data / split}")
            imitation.build(job.alfred, split, p.imitation, world, job.data)
            d = job.data / split
        folders[split] = d
    return folders


def _segments(milestones: str | None):
    """Segments of a train annotation: the builder's merged steps, or (None) one sentence each."""
    if milestones is None:
        return None
    from stages.track.milestones import BuilderMilestones, segments

    bm = BuilderMilestones(milestones, "train")

    def fn(task: str, rep: int, n: int):
        per_step = (list(bm.get(task, rep, n)) + [[] for _ in range(n)])[:n]
        return [seg.steps for seg in segments(per_step)] or [(j,) for j in range(n)]

    return fn


def _batches(ds: ImitationSet, size: int, seed: int, limit: int) -> list[list[int]]:
    """Items grouped by trajectory length (little padding), the groups in a seeded order."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(ds))
    lengths = np.array([len(ds.trajectories[ds.items[i][0]]) for i in order])
    order = order[np.argsort(lengths, kind="stable")]
    groups = [order[i : i + size].tolist() for i in range(0, len(order), size)]
    groups = [groups[i] for i in rng.permutation(len(groups))]
    return groups[:limit] if limit else groups


@torch.no_grad()
def _valid_loss(model, ds: ImitationSet, tracking: bool, p: TrainAgentParams) -> tuple[float, float]:
    model.eval()
    losses, accs, weights = [], [], []
    for idx in _batches(ds, p.bc.batch_size, 0, 0):
        r = imitation_loss(model, ds.batch(idx, tracking, None, p.bc.max_episode_steps), p.bc.object_weight)
        losses.append(r.loss.item())
        accs.append(r.accuracy)
        weights.append(r.steps)
    model.train()
    return float(np.average(losses, weights=weights)), float(np.average(accs, weights=weights))


def episode_seed(seed: int, update: int, i: int) -> int:
    """The sampling seed of an update's i-th rollout episode (whichever worker rolls it out)."""
    return int(np.random.SeedSequence([seed, update, i]).generate_state(1)[0])


def rollout_units(jobs: list, unit_episodes: int, max_steps: int) -> list[tuple[int, list, int]]:
    """An update's rollout jobs as units of work for the backend: (index, its episodes, max steps).
    The learner orders the returned trajectories by index, whichever worker finished first."""
    return [(c, jobs[k : k + unit_episodes], max_steps) for c, k in enumerate(range(0, len(jobs), unit_episodes))]


def rollout_threads(backend: str, workers: int, threads: int) -> int:
    """A rollout worker's torch threads: the learner's when the one worker is this process, else one."""
    return threads if backend == "local" and workers == 1 else 1


def _a2c(job: Job, p: TrainAgentParams, world, track, model, config: dict, opt, train: ImitationSet, segments,
         st: dict, save_checkpoint, select, log, encoder) -> None:
    """A2C updates: the rollout workers sample an update's episodes with the current weights, no grad;
    the learner replays their steps with grad (its instructions through ``encoder``, the run's
    SentenceEncoder) and mixes in the imitation loss."""
    from stages.agents.learned.rollout import Roller, RolloutWorker
    from stages.backends import make_backend

    a = p.a2c
    milestones = None
    if job.tracking and a.milestones == "builder":
        if job.milestones is None:
            raise MtrackError("--milestones: train_agent.a2c.milestones is 'builder' but no train milestones were given")
        milestones = job.milestones
    roller = Roller(model, input_spec(p), p.rewards, encoder)
    items = [(t, r) for t, r, _ in train.items]
    workers = min(a.workers, -(-a.envs // a.unit_episodes))  # no more workers than units
    args = (job.alfred, world, track, job.tracking, milestones, job.kind, config, input_spec(p), p.rewards,
            rollout_threads(a.backend, workers, p.threads))
    returns, wins = [], []
    with make_backend(a.backend, flag="params train_agent.a2c.backend").open(RolloutWorker, args, workers, reuse=True) as results, \
            make_progress() as progress:
        task = progress.add_task(f"{job.kind} A2C", total=a.updates, completed=st["update"])
        while st["update"] < a.updates:
            if a.time_limit_min and st["a2c_seconds"] >= 60 * a.time_limit_min:
                log(f"A2C time limit ({a.time_limit_min} min) reached after {st['update']} updates")
                break
            u0 = time.time()
            rng = np.random.default_rng(p.seed * 100003 + st["update"])
            pick = rng.choice(len(items), a.envs, replace=len(items) < a.envs)
            jobs = [(*items[i], episode_seed(p.seed, st["update"], n)) for n, i in enumerate(pick)]
            units = rollout_units(jobs, a.unit_episodes, a.rollout_steps)
            back = dict((u[0], trajs) for u, trajs in results(units, (st["update"], model.state_dict())))
            trajs = [t for c in sorted(back) for t in back[c]]
            # The replay in eval mode, as the workers sampled: the log-probs are of the distribution
            # actually sampled (dropout would draw other masks); the imitation term keeps dropout.
            model.eval()
            logp, ent, val, rew, valid, boot = roller.replay(trajs)
            model.train()
            ret = discounted_returns(rew, val.detach(), valid, boot, a.gamma)
            rl, parts = a2c_loss(logp, ent, val, ret, valid, a.value_weight, a.entropy_weight)
            # The imitation loss on a teacher-forced batch, mixed in one backward pass.
            idx = rng.choice(len(train), min(p.bc.batch_size, len(train)), replace=False).tolist()
            il = imitation_loss(model, train.batch(idx, job.tracking, segments, p.bc.max_episode_steps),
                                p.bc.object_weight)
            loss = rl + a.imitation_weight * il.loss
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), p.bc.grad_clip)
            opt.step()
            st["update"] += 1
            st["a2c_seconds"] += time.time() - u0
            returns.append(float(np.mean([t.ret for t in trajs])))
            wins.append(float(np.mean([t.success for t in trajs])))
            progress.update(task, advance=1, description=f"{job.kind} A2C return {np.mean(returns[-20:]):+.2f}")
            if st["update"] % p.checkpoint_every == 0 or st["update"] == a.updates:
                sr, cand = select({"phase": "a2c", "update": st["update"]})
                row = {"phase": "a2c", "epoch": st["epoch"], "update": st["update"],
                       "seconds": round(st["bc_seconds"] + st["a2c_seconds"], 1),
                       "rl_return": round(float(np.mean(returns)), 4), "rl_success": round(float(np.mean(wins)), 4),
                       "valid_sr": sr, "imitation_loss": round(il.loss.item(), 4)}
                st["curves"].append(row)
                log(f"A2C update {st['update']}: return {row['rl_return']:+.2f}, rollout success "
                    f"{100 * row['rl_success']:.1f}%, valid_seen SR {100 * sr:.1f}")
                if sr > st["best_sr"]:
                    st["best_sr"] = sr
                    shutil.copyfile(cand, job.out / "model.pt")
                cand.unlink(missing_ok=True)
                returns, wins = [], []
                save_checkpoint()
                _write_curves(job.out, st["curves"])
