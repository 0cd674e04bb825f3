"""Entity-level precision, recall and F1 with seqeval's (conlleval's) default conventions.

Implemented here (seqeval itself is not a dependency). An entity is a maximal chunk of one type:
it starts at B-/S-, or at I-/E- after O or a different type; it ends at E-/S-, or before a tag
that starts a new chunk. A predicted entity counts only if type, start and end all match a gold
one. Micro averages pool every entity; per-type figures are in ``per_type``.
"""

from __future__ import annotations

import collections
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field


def entities(tags: Sequence[str]) -> list[tuple[str, int, int]]:
    """(type, start, end exclusive) chunks of a BIOES (or BIO) tag sequence, conlleval style."""
    out: list[tuple[str, int, int]] = []
    start: int | None = None
    typ = ""
    for i, tag in enumerate([*tags, "O"]):
        prefix, _, t = tag.partition("-")
        if prefix not in ("B", "I", "E", "S"):
            prefix, t = "O", ""
        begins = prefix in ("B", "S") or (prefix in ("I", "E") and (start is None or t != typ))
        if start is not None and (prefix == "O" or begins):
            out.append((typ, start, i))
            start = None
        if prefix != "O" and start is None:
            start, typ = i, t
        if prefix in ("E", "S") and start is not None:
            out.append((typ, start, i + 1))
            start = None
    return out


@dataclass
class Counts:
    tp: int = 0
    pred: int = 0
    gold: int = 0

    @property
    def precision(self) -> float:
        return self.tp / self.pred if self.pred else 0.0

    @property
    def recall(self) -> float:
        return self.tp / self.gold if self.gold else 0.0

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    def as_dict(self) -> dict:
        return {"precision": 100 * self.precision, "recall": 100 * self.recall, "f1": 100 * self.f1,
                "support": self.gold, "predicted": self.pred}


@dataclass
class EntityScore:
    """Micro and per-type counts plus the most frequent confusions."""

    micro: Counts = field(default_factory=Counts)
    per_type: dict[str, Counts] = field(default_factory=lambda: collections.defaultdict(Counts))
    confusions: collections.Counter = field(default_factory=collections.Counter)
    sentences: int = 0

    def add(self, gold: Sequence[str], pred: Sequence[str], words: Sequence[str] | None = None) -> None:
        """Count one sentence (gold and predicted tags of the same length)."""
        g = set(entities(gold))
        p = set(entities(pred))
        self.sentences += 1
        for e in g | p:
            c = self.per_type[e[0]]
            c.gold += e in g
            c.pred += e in p
            c.tp += e in g and e in p
        self.micro.gold += len(g)
        self.micro.pred += len(p)
        self.micro.tp += len(g & p)
        for kind, text in _confusions(g, p, words):
            self.confusions[(kind, text)] += 1

    def as_dict(self, top: int = 15) -> dict:
        return {
            "sentences": self.sentences,
            "micro": self.micro.as_dict(),
            "per_type": {t: c.as_dict() for t, c in sorted(self.per_type.items())},
            "confusions": [{"kind": k, "example": t, "count": n} for (k, t), n in self.confusions.most_common(top)],
        }


def _confusions(gold: set, pred: set, words: Sequence[str] | None) -> Iterable[tuple[str, str]]:
    """Label each error: wrong type, wrong span, missed, or spurious, with the words involved."""
    def text(e: tuple[str, int, int]) -> str:
        return " ".join(words[e[1]:e[2]]) if words is not None else f"{e[1]}:{e[2]}"

    for g in gold - pred:
        same_span = [p for p in pred if p[1:] == g[1:]]
        overlap = [p for p in pred if p[1] < g[2] and g[1] < p[2] and p not in same_span]
        if same_span:
            yield f"{g[0]}->{same_span[0][0]}", text(g)
        elif overlap:
            yield f"{g[0]} span", f"{text(g)} -> {text(overlap[0])}"
        else:
            yield f"missed {g[0]}", text(g)
    for p in pred - gold:
        if not any(g[1] < p[2] and p[1] < g[2] for g in gold):
            yield f"spurious {p[0]}", text(p)


def score(pairs: Iterable[tuple[Sequence[str], Sequence[str], Sequence[str] | None]]) -> EntityScore:
    """Score (gold tags, predicted tags, words) triples."""
    s = EntityScore()
    for gold, pred, words in pairs:
        s.add(gold, pred, words)
    return s
