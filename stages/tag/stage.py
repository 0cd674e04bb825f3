"""The tag stage's artifacts: ``milestones.parquet`` for a split and ``score_<split>.json``.

Milestones follow the paper's merge rule: a step whose sentence yields no target is merged into
the next step (its sentence is prepended, its high_idx listed, spans shift onto the joined
sentence); a trailing step with no target stays a row of its own with empty targets and a reason.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa

from stages.alfred import iter_split, locate
from stages.artifacts import Schema, plain_name, write_json, write_table
from stages.params import as_dict
from stages.progress import track
from stages.tag.builder import Milestone, MilestoneBuilder
from stages.tag.lexicon import words
from stages.tag.params import TagParams
from stages.tag.score import EntityScore
from stages.tag.train import label_split, lexicon_for
from stages.threads import set_threads

MILESTONES = Schema(
    "tag.milestones",
    1,
    {
        "task": pa.string(),
        "split": pa.string(),
        "repeat_idx": pa.int32(),
        "step": pa.int32(),
        "high_idxs": pa.list_(pa.int32()),
        "sentence": pa.string(),
        "targets": pa.list_(pa.string()),
        "types": pa.list_(pa.string()),
        "spans": pa.list_(pa.list_(pa.int32())),
        "scores": pa.list_(pa.float64()),
        "reason": pa.string(),
    },
)


@dataclass
class Step:
    """One merged step of an annotation: the tracker's unit."""

    high_idxs: list[int]
    sentence: str
    milestones: list[Milestone]
    reason: str


def merge_steps(sentences: Sequence[str], tagged: Sequence[tuple[list[Milestone], str]]) -> list[Step]:
    """Apply the merge rule to one annotation's sentences and their (milestones, reason)."""
    out: list[Step] = []
    pend_idx: list[int] = []
    pend_text: list[str] = []
    offset = 0
    for i, (s, (ms, reason)) in enumerate(zip(sentences, tagged, strict=True)):
        text = s.strip() if isinstance(s, str) else ""
        if not ms:
            pend_idx.append(i)
            if text:
                pend_text.append(text)
                offset += len(words(text))
            last_reason = reason
            continue
        shifted = [Milestone(m.type, m.target, (m.span[0] + offset, m.span[1] + offset), m.score) for m in ms]
        out.append(Step([*pend_idx, i], " ".join([*pend_text, text]), shifted, ""))
        pend_idx, pend_text, offset = [], [], 0
    if pend_idx:
        out.append(Step(pend_idx, " ".join(pend_text), [], last_reason or "no target found"))
    return out


def run_milestones(params: TagParams, root: str | Path, split: str | Sequence[str], model_dir: str | Path,
                   out_dir: str | Path, builder: MilestoneBuilder | None = None) -> Path:
    """Tag every annotation of ``split`` (one or several) and write ``out_dir/milestones.parquet``."""
    splits = [split] if isinstance(split, str) else list(split)
    set_threads(params.threads)
    mb = builder or MilestoneBuilder.load(model_dir, device=params.device, precision=params.precision)
    alfred = locate(root)
    sentences: list[str] = []
    keys: list[tuple[str, str, int, int]] = []  # (split, task, repeat_idx, n sentences)
    for sp in splits:
        for t in track(iter_split(alfred, sp), f"reading {sp}"):
            for a in t.annotations:
                keys.append((sp, t.task, a.repeat_idx, len(a.high_descs)))
                sentences.extend(a.high_descs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tagged = mb.tag_with_reasons(sentences)
    for w in caught:
        warnings.warn(w.message, stacklevel=2)
    rows = []
    pos = 0
    for sp, task, rep, n in keys:
        for k, st in enumerate(merge_steps(sentences[pos:pos + n], tagged[pos:pos + n])):
            rows.append({
                "task": task, "split": sp, "repeat_idx": rep, "step": k, "high_idxs": st.high_idxs,
                "sentence": st.sentence, "targets": [m.target for m in st.milestones],
                "types": [m.type for m in st.milestones], "spans": [list(m.span) for m in st.milestones],
                "scores": [m.score for m in st.milestones], "reason": st.reason,
            })
        pos += n
    df = pd.DataFrame(rows, columns=list(MILESTONES.columns))
    path = Path(out_dir) / "milestones.parquet"
    return write_table(df, path, MILESTONES, params=as_dict(params), inputs=[str(root), str(Path(model_dir))])


def run_score(params: TagParams, root: str | Path, split: str, model_dir: str | Path, out_dir: str | Path,
              builder: MilestoneBuilder | None = None) -> dict:
    """Entity P/R/F1 per type on ``split`` against the metadata labels; writes ``score_<split>.json``.

    ``all`` scores every sentence of the aligned annotations (sentences whose metadata target is
    not named keep no gold entity); ``fully_aligned`` only those whose every target was found.
    """
    plain_name(split, "--split")  # it names the score file
    set_threads(params.threads)
    mb = builder or MilestoneBuilder.load(model_dir, device=params.device, precision=params.precision)
    examples, stats = label_split(root, split, lexicon_for(params))
    examples = [e for e in examples if e.words]
    preds = mb.predict_words([e.words for e in examples])
    allsc, full = EntityScore(), EntityScore()
    for e, (tags, _) in zip(examples, preds, strict=True):
        allsc.add(e.tags, tags, e.words)
        if e.fully_aligned:
            full.add(e.tags, tags, e.words)
    doc = {"split": split, "root": str(root), "model": str(model_dir), "coverage": stats.as_dict(),
           "all": allsc.as_dict(), "fully_aligned": full.as_dict()}
    write_json(doc, Path(out_dir) / f"score_{split}.json", "tag.score")
    return doc


def run(params: TagParams, root: str | Path, split: str | Sequence[str], model_dir: str | Path, out_dir: str | Path) -> Path:
    """The stage's entry point: the milestones table of ``split``."""
    return run_milestones(params, root, split, model_dir, out_dir)
