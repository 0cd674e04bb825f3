"""Training the milestone builder: label ALFRED steps, cache frozen word features, fit head + CRF.

With a frozen encoder (the default) every sentence is encoded once and its first-subword vectors
are cached under ``<out>/cache/`` (keyed by encoder, precision and sentences), so epochs only run
the small head; with ``lr_schedule: linear`` the learning rates fall linearly to zero over the
epoch budget (per optimizer step). The checkpoint ``<out>/checkpoint.pt`` (head, optimizer,
epoch, rng, history, resolved params, labels, encoder name) is written after every epoch and a
rerun resumes from it;
``<out>/model.pt`` is the epoch with the best entity F1 on ``valid_split`` (never valid_unseen).
"""

from __future__ import annotations

import hashlib
import json
import math
import random
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from stages.alfred import iter_split, locate
from stages.artifacts import atomic_path, read_torch, write_json
from stages.errors import MtrackError
from stages.params import as_dict
from stages.progress import track
from stages.schedules import Schedule
from stages.tag.builder import MODEL_FILE, MilestoneBuilder, sorted_batches
from stages.tag.labels import LABELS, Example, LabelStats, trajectory_examples
from stages.tag.lexicon import Lexicon, build_lexicon
from stages.tag.model import TaggerConfig, TaggerHead, WordEncoder, autocast, crf_mask, resolve_encoder_dir
from stages.tag.params import TagParams
from stages.tag.score import EntityScore
from stages.threads import set_threads

CHECKPOINT_FILE = "checkpoint.pt"


def lexicon_for(params: TagParams) -> Lexicon:
    return build_lexicon(params.extra_classes, params.use_wordnet, params.fuzzy_min_len)


def label_split(root: str | Path, split: str, lexicon: Lexicon) -> tuple[list[Example], LabelStats]:
    """Every labelled step sentence of ``split`` and the split's coverage figures."""
    stats = LabelStats()
    out: list[Example] = []
    alfred = locate(root)
    for traj in track(iter_split(alfred, split), f"labelling {split}"):
        out.extend(trajectory_examples(traj, lexicon, stats, alfred.layouts_dir))
    return out, stats


def sample(examples: list[Example], n: int, seed: int) -> list[Example]:
    if n <= 0 or n >= len(examples):
        return examples
    rng = random.Random(seed)
    return rng.sample(examples, n)


@dataclass
class FeatureCache:
    """First-subword vectors of many sentences, flat: rows offsets[i]:offsets[i+1] are sentence i."""

    feats: torch.Tensor  # (total words, H), stored in bfloat16/float32
    offsets: torch.Tensor  # (N+1,) long

    def batch(self, idx: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor]:
        """Padded (B,W,H) float features and (B,W) mask for sentences ``idx``."""
        lens = [int(self.offsets[i + 1] - self.offsets[i]) for i in idx]
        width = max(max(lens), 1)
        out = torch.zeros(len(idx), width, self.feats.size(1))
        mask = torch.zeros(len(idx), width, dtype=torch.bool)
        for b, (i, n) in enumerate(zip(idx, lens, strict=True)):
            out[b, :n] = self.feats[self.offsets[i]:self.offsets[i] + n].float()
            mask[b, :n] = True
        return out, mask


def encode_all(encoder: WordEncoder, word_lists: Sequence[Sequence[str]], params: TagParams,
               device: torch.device, what: str) -> FeatureCache:
    """Run the frozen encoder over every sentence once, keeping one vector per word.

    Words cut off by max_tokens keep a zero vector (they are tagged O at inference too).
    """
    lens = [len(w) for w in word_lists]
    offsets = torch.zeros(len(word_lists) + 1, dtype=torch.long)
    offsets[1:] = torch.cumsum(torch.tensor(lens, dtype=torch.long), 0)
    dtype = torch.bfloat16 if params.precision == "bfloat16" else torch.float32
    feats = torch.zeros(int(offsets[-1]), encoder.hidden_size, dtype=dtype)
    encoder.eval()
    batches = sorted_batches(lens, params.encode_batch_size)
    with torch.inference_mode():
        for idx in track(batches, f"encoding {what}"):
            wl = [word_lists[i] for i in idx]
            enc, first, mask, _ = encoder.tokenize(wl)
            enc = {k: v.to(device) for k, v in enc.items()}
            with autocast(params.precision, device):
                out = encoder(enc, first.to(device)).to(dtype).cpu()  # (B,W,H)
            for b, i in enumerate(idx):
                n = int(mask[b].sum())
                feats[offsets[i]:offsets[i] + n] = out[b, :n]
    return FeatureCache(feats, offsets)


def _cache_key(params: TagParams, examples: Sequence[Example]) -> str:
    h = hashlib.sha256()
    h.update(json.dumps([params.encoder, params.encoder_layers, params.max_tokens, params.precision]).encode())
    for e in examples:
        h.update("\x1f".join(e.words).encode())
        h.update(b"\x1e")
    return h.hexdigest()[:16]


CACHE_CHUNK = 8192  # sentences per cache file: an interrupted encoding resumes chunk by chunk


def cached_features(encoder: WordEncoder, examples: Sequence[Example], params: TagParams, device: torch.device,
                    cache_dir: Path, what: str, log=None) -> FeatureCache:
    """Features from ``cache_dir`` where the same sentences were encoded before, else encode and save.

    The sentences are cached in chunks of :data:`CACHE_CHUNK`, so a killed run loses one chunk at most.
    """
    parts = []
    chunks = range(0, len(examples), CACHE_CHUNK)
    for n, c in enumerate(chunks):
        chunk = examples[c:c + CACHE_CHUNK]
        path = cache_dir / f"{what}-{_cache_key(params, chunk)}.pt"
        if path.is_file():
            blob = read_torch(path, "feature cache (delete it to encode again)")
            if not (isinstance(blob, dict) and isinstance(blob.get("feats"), torch.Tensor)
                    and isinstance(blob.get("offsets"), torch.Tensor)):
                raise MtrackError(f"{path}: feature cache fields 'feats' and 'offsets' are not tensors "
                                  "(delete it to encode again)")
            parts.append(FeatureCache(blob["feats"], blob["offsets"]))
            continue
        t0 = time.time()
        fc = encode_all(encoder, [e.words for e in chunk], params, device, f"{what} {n + 1}/{len(chunks)}")
        if log is not None:
            log(f"encoded {what} chunk {n + 1}/{len(chunks)}: {len(chunk)} sentences in {time.time() - t0:.0f} s")
        with atomic_path(path, ".pt") as tmp:
            torch.save({"feats": fc.feats, "offsets": fc.offsets}, tmp)
        parts.append(fc)
    if len(parts) == 1:
        return parts[0]
    feats = torch.cat([p.feats for p in parts]) if parts else torch.zeros(0, encoder.hidden_size)
    offsets = [torch.zeros(1, dtype=torch.long)]
    base = 0
    for p in parts:
        offsets.append(p.offsets[1:] + base)
        base += int(p.offsets[-1])
    return FeatureCache(feats, torch.cat(offsets))


def tag_ids(examples: Sequence[Example], labels: Sequence[str]) -> list[list[int]]:
    index = {lab: i for i, lab in enumerate(labels)}
    return [[index[t] for t in e.tags] for e in examples]


def _padded_tags(ids: Sequence[list[int]], idx: Sequence[int], width: int) -> torch.Tensor:
    out = torch.zeros(len(idx), width, dtype=torch.long)
    for b, i in enumerate(idx):
        out[b, :len(ids[i])] = torch.tensor(ids[i], dtype=torch.long)
    return out


def evaluate_head(head: TaggerHead, fc: FeatureCache, examples: Sequence[Example], labels: Sequence[str],
                  batch_size: int = 512) -> EntityScore:
    """Entity scores of ``head`` over cached features (the gold comes from the labelling rules)."""
    head.eval()
    sc = EntityScore()
    keep = [i for i, e in enumerate(examples) if e.words]
    with torch.inference_mode():
        for s in range(0, len(keep), batch_size):
            idx = keep[s:s + batch_size]
            feats, mask = fc.batch(idx)
            paths = head.crf.decode(head.emissions(feats, mask), mask=crf_mask(mask))
            for b, i in enumerate(idx):
                n = len(examples[i].words)
                sc.add(examples[i].tags, [labels[k] for k in paths[b][:n]], examples[i].words)
    return sc


def evaluate_builder(mb: MilestoneBuilder, examples: Sequence[Example]) -> EntityScore:
    """Entity scores of a full builder (encoder + head), the way the tracker will run it."""
    preds = mb.predict_words([e.words for e in examples])
    sc = EntityScore()
    for e, (tags, _) in zip(examples, preds, strict=True):
        sc.add(e.tags, tags, e.words)
    return sc


def run_train(params: TagParams, root: str | Path, out_dir: str | Path, log=print) -> dict:
    """Train (or resume) the milestone builder; returns the training summary (also in train.json)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    set_threads(params.threads)
    torch.manual_seed(params.seed)
    device = torch.device(params.device)
    t0 = time.time()
    lexicon = lexicon_for(params)
    train_ex, train_stats = label_split(root, params.train_split, lexicon)
    valid_ex, valid_stats = label_split(root, params.valid_split, lexicon)
    log(f"labels: {params.train_split} coverage {100 * train_stats.as_dict()['coverage']:.1f}% of "
        f"{train_stats.sentences} sentences; {params.valid_split} {100 * valid_stats.as_dict()['coverage']:.1f}% "
        f"of {valid_stats.sentences}")
    train_ex = [e for e in train_ex if e.words and (params.train_on == "all" or e.fully_aligned)]
    train_ex = sample(train_ex, params.max_train_sentences, params.seed)
    valid_ex = sample([e for e in valid_ex if e.words], params.max_valid_sentences, params.seed)
    labels = list(LABELS)

    encoder = WordEncoder(resolve_encoder_dir(params.encoder), params.encoder_layers, params.max_tokens).to(device)
    cfg = TaggerConfig(encoder=params.encoder, hidden_size=encoder.hidden_size, labels=tuple(labels),
                       head=params.head, lstm_hidden=params.lstm_hidden, proj_dim=params.proj_dim,
                       dropout=params.dropout,
                       encoder_layers=params.encoder_layers, max_tokens=params.max_tokens)
    head = TaggerHead(cfg).to(device)
    groups = [{"params": head.parameters(), "lr": params.lr, "base_lr": params.lr}]
    if not params.freeze_encoder:
        groups.append({"params": encoder.bert.parameters(), "lr": params.encoder_lr, "base_lr": params.encoder_lr})
    opt = torch.optim.AdamW(groups, weight_decay=params.weight_decay)

    ckpt_path = out_dir / CHECKPOINT_FILE
    start_epoch, step, history, best = 0, 0, [], {"epoch": -1, "f1": -1.0}
    if ckpt_path.is_file():
        ck = read_torch(ckpt_path, "training checkpoint (delete it to train from scratch)")
        if not isinstance(ck, dict):
            raise MtrackError(f"{ckpt_path}: not a training checkpoint (top level is {type(ck).__name__}); "
                              "delete it to train from scratch")
        if _resumable(ck.get("params"), as_dict(params)) and ck.get("labels") == labels:
            try:
                head.load_state_dict(ck["head_state"])
                opt.load_state_dict(ck["optimizer"])
                if ck.get("encoder_state") is not None:
                    encoder.bert.load_state_dict(ck["encoder_state"])
                start_epoch, step, history, best = ck["epoch"], ck["step"], ck["history"], ck["best"]
                torch.set_rng_state(ck["torch_rng"])
            except (KeyError, TypeError, ValueError, RuntimeError) as exc:
                text = " ".join(str(exc).split())[:200]
                raise MtrackError(f"{ckpt_path}: training checkpoint does not fit this model ({type(exc).__name__}: "
                                  f"{text}); delete it to train from scratch") from exc
            log(f"resuming from {ckpt_path} after epoch {start_epoch}")
        else:
            log(f"{ckpt_path}: parameters changed since it was written; training from scratch")

    train_ids = tag_ids(train_ex, labels)
    if params.freeze_encoder:
        encoder.requires_grad_(False)
        train_fc = cached_features(encoder, train_ex, params, device, out_dir / "cache", params.train_split, log)
        valid_fc = cached_features(encoder, valid_ex, params, device, out_dir / "cache", params.valid_split, log)
    t_feats = time.time() - t0

    steps_per_epoch = max(1, math.ceil(len(train_ex) / params.batch_size))
    n_epochs = max(params.epochs, math.ceil(params.min_steps / steps_per_epoch))
    if n_epochs != params.epochs:
        log(f"{len(train_ex)} sentences make {steps_per_epoch} steps per epoch: training {n_epochs} epochs "
            f"to reach min_steps {params.min_steps}")
    sched = Schedule(opt, params.lr_schedule, n_epochs * steps_per_epoch, base=[g["base_lr"] for g in opt.param_groups])
    for epoch in range(start_epoch, n_epochs):
        order = list(range(len(train_ex)))
        rng_e = random.Random(params.seed * 1000 + epoch)
        rng_e.shuffle(order)
        # Batches of similar length within shuffled chunks: less padding, still random.
        chunk = params.batch_size * 50
        batches = []
        for c in range(0, len(order), chunk):
            part = sorted(order[c:c + chunk], key=lambda i: len(train_ex[i].words))
            batches += [part[i:i + params.batch_size] for i in range(0, len(part), params.batch_size)]
        rng_e.shuffle(batches)
        head.train()
        encoder.train(not params.freeze_encoder)
        total, n = 0.0, 0
        for idx in track(batches, f"epoch {epoch + 1}/{n_epochs}"):
            if params.freeze_encoder:
                feats, mask = train_fc.batch(idx)
            else:
                enc, first, mask, _ = encoder.tokenize([train_ex[i].words for i in idx])
                enc = {k: v.to(device) for k, v in enc.items()}
                with autocast(params.precision, device):
                    feats = encoder(enc, first.to(device))
            tags = _padded_tags(train_ids, idx, mask.size(1)).to(device)
            loss = head.loss(feats.to(device), mask.to(device), tags)
            sched.update(step)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            n += len(idx)
            step += 1
        if params.freeze_encoder:
            sc = evaluate_head(head, valid_fc, valid_ex, labels)
        else:
            sc = evaluate_builder(MilestoneBuilder(encoder, head, cfg, params.device, params.precision), valid_ex)
        d = sc.as_dict()
        rec = {"epoch": epoch + 1, "loss": total / max(n, 1), "valid_f1": d["micro"]["f1"],
               "valid_per_type": {t: v["f1"] for t, v in d["per_type"].items()}, "elapsed_s": time.time() - t0}
        history.append(rec)
        log(f"epoch {epoch + 1}: loss {rec['loss']:.4f}  {params.valid_split} F1 {rec['valid_f1']:.2f} "
            + " ".join(f"{t} {v:.2f}" for t, v in rec["valid_per_type"].items()))
        if rec["valid_f1"] > best["f1"]:
            best = {"epoch": epoch + 1, "f1": rec["valid_f1"]}
            _save_model(out_dir / MODEL_FILE, head, encoder, cfg, params, best)
        with atomic_path(ckpt_path, ".pt") as tmp:
            torch.save({"head_state": head.state_dict(), "optimizer": opt.state_dict(),
                        "encoder_state": None if params.freeze_encoder else encoder.bert.state_dict(),
                        "epoch": epoch + 1, "step": step, "history": history, "best": best,
                        "params": as_dict(params), "labels": labels, "encoder": params.encoder,
                        "torch_rng": torch.get_rng_state()}, tmp)
        head.train()
    summary = {
        "params": as_dict(params), "root": str(root), "labels": labels, "encoder": params.encoder,
        "train_sentences": len(train_ex), "valid_sentences": len(valid_ex),
        "coverage": {params.train_split: train_stats.as_dict(), params.valid_split: valid_stats.as_dict()},
        "history": history, "best": best, "feature_seconds": t_feats, "total_seconds": time.time() - t0,
    }
    write_json(summary, out_dir / "train.json", "tag.train")
    return summary


def _resumable(saved: dict | None, now: dict) -> bool:
    """A checkpoint resumes when only the epoch budget differs (more epochs continue training)."""
    if saved is None:
        return False
    return {k: v for k, v in saved.items() if k != "epochs"} == {k: v for k, v in now.items() if k != "epochs"}


def _save_model(path: Path, head: TaggerHead, encoder: WordEncoder, cfg: TaggerConfig, params: TagParams,
                best: dict) -> None:
    with atomic_path(path, ".pt") as tmp:
        torch.save({"config": cfg.to_dict(), "head_state": head.state_dict(),
                    "encoder_state": None if params.freeze_encoder else encoder.bert.state_dict(),
                    "params": as_dict(params), "labels": list(cfg.labels), "encoder": cfg.encoder,
                    "best": best}, tmp)
