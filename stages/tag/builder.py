"""The milestone builder the tracker calls online: sentences in, (type, target, span, score) out.

``MilestoneBuilder.load(model_dir)`` reads ``model.pt`` written by ``mtrack tag train``;
``tag(sentences)`` returns, per sentence, its milestones in word order. Spans index
``stages.tag.lexicon.words(sentence)`` as (start, end) with end exclusive. Bad input never raises:
empty or whitespace sentences, text with no ASCII letters and sentences beyond the encoder's limit
give no milestones (or those found before the cut) and a reason from :meth:`tag_with_reasons`.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from stages.artifacts import read_torch
from stages.errors import MtrackError
from stages.tag.lexicon import words
from stages.tag.model import (
    TaggerConfig,
    TaggerHead,
    WordEncoder,
    autocast,
    resolve_encoder_dir,
    warn_truncated,
)
from stages.tag.score import entities

MODEL_FILE = "model.pt"


@dataclass(frozen=True)
class Milestone:
    """One milestone target: type ("nav"/"inter"), the target words, their word span, a confidence."""

    type: str
    target: str
    span: tuple[int, int]
    score: float


def sorted_batches(lengths: Sequence[int], batch_size: int) -> list[list[int]]:
    """Index batches of similar length (less padding), in a fixed order."""
    order = sorted(range(len(lengths)), key=lambda i: (lengths[i], i))
    return [order[i:i + batch_size] for i in range(0, len(order), batch_size)]


class MilestoneBuilder:
    """A trained tagger ready to tag sentences (CPU by default)."""

    def __init__(self, encoder: WordEncoder, head: TaggerHead, cfg: TaggerConfig, device: str = "cpu",
                 precision: str = "bfloat16", batch_size: int = 256):
        self.encoder = encoder.eval()
        self.head = head.eval()
        self.cfg = cfg
        self.labels = list(cfg.labels)
        self.device = torch.device(device)
        self.precision = precision
        self.batch_size = batch_size
        self.encoder.to(self.device)
        self.head.to(self.device)

    @classmethod
    def load(cls, model_dir: str | os.PathLike, device: str | None = None, precision: str | None = None,
             batch_size: int | None = None) -> MilestoneBuilder:
        """Load ``model_dir/model.pt``; device/precision default to what training used."""
        path = Path(model_dir) / MODEL_FILE
        if not path.is_file():
            raise MtrackError(f"{path}: no trained milestone builder here (run `mtrack tag train`)")
        blob = read_torch(path, "milestone-builder model")
        if not isinstance(blob, dict):
            raise MtrackError(f"{path}: not a milestone-builder model (top level is {type(blob).__name__})")
        try:
            cfg = TaggerConfig.from_dict(blob["config"])
            params = dict(blob.get("params") or {})
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise MtrackError(f"{path}: not a milestone-builder model (field 'config': {exc})") from exc
        encoder = WordEncoder(resolve_encoder_dir(cfg.encoder), cfg.encoder_layers, cfg.max_tokens)
        head = TaggerHead(cfg)
        try:
            if blob.get("encoder_state") is not None:
                encoder.bert.load_state_dict(blob["encoder_state"])
            head.load_state_dict(blob["head_state"])
        except (KeyError, TypeError, RuntimeError) as exc:
            text = " ".join(str(exc).split())[:200]
            raise MtrackError(f"{path}: field 'head_state' or 'encoder_state' does not fit field 'config' ({text})") from exc
        return cls(encoder, head, cfg, device or params.get("device", "cpu"),
                   precision or params.get("precision", "bfloat16"),
                   batch_size or int(params.get("encode_batch_size", 256)))

    @torch.inference_mode()
    def predict_words(self, batch: Sequence[Sequence[str]]) -> list[tuple[list[str], list[float]]]:
        """Tags and the probability of each chosen tag, for word lists (empty lists give empty tags)."""
        out: list[tuple[list[str], list[float]]] = [([], []) for _ in batch]
        todo = [i for i, w in enumerate(batch) if w]
        truncated = 0
        for idx in sorted_batches([len(batch[i]) for i in todo], self.batch_size):
            rows = [todo[i] for i in idx]
            wl = [batch[r] for r in rows]
            enc, first, mask, n_trunc = self.encoder.tokenize(wl)
            truncated += n_trunc
            enc = {k: v.to(self.device) for k, v in enc.items()}
            with autocast(self.precision, self.device):
                feats = self.encoder(enc, first.to(self.device))
            mask = mask.to(self.device)
            paths, marg = self.head.decode(feats.float(), mask)
            width = marg.size(1)
            best = torch.tensor([p + [0] * (width - len(p)) for p in paths], dtype=torch.long)  # (B,W)
            chosen = marg.cpu().gather(2, best.unsqueeze(-1)).squeeze(-1).tolist()  # P(chosen tag) (B,W)
            n_ok = mask.sum(1).tolist()
            for j, r in enumerate(rows):
                n, pad = int(n_ok[j]), len(wl[j]) - int(n_ok[j])
                out[r] = ([self.labels[k] for k in paths[j][:n]] + ["O"] * pad, chosen[j][:n] + [1.0] * pad)
        warn_truncated(truncated, self.cfg.max_tokens)
        return out

    def tag_with_reasons(self, sentences: Sequence[str]) -> list[tuple[list[Milestone], str]]:
        """Milestones per sentence and, where there are none, why."""
        wl = []
        reasons = []
        for s in sentences:
            if not isinstance(s, str) or not s.strip():
                wl.append([])
                reasons.append("empty sentence")
                continue
            w = words(s)
            if not any(any(c.isalpha() for c in x) for x in w):
                wl.append([])
                reasons.append("no ASCII words" if any(ord(c) > 127 for c in s) else "no words")
                continue
            wl.append(w)
            reasons.append("")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            preds = self.predict_words(wl)
        for w in caught:
            warnings.warn(w.message, stacklevel=2)
        out = []
        for w, (tags, probs), reason in zip(wl, preds, reasons, strict=True):
            ms = [Milestone(t, " ".join(w[a:b]), (a, b), sum(probs[a:b]) / (b - a)) for t, a, b in entities(tags)]
            if not ms and not reason:
                reason = "no target found"
            out.append((ms, reason))
        return out

    def tag(self, sentences: Sequence[str]) -> list[list[Milestone]]:
        """Milestones per sentence, in word order."""
        return [m for m, _ in self.tag_with_reasons(sentences)]
