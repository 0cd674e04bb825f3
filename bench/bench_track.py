"""Grounding bar: the share of milestone targets that WUP-ground to the class of the plan's object.

Definition (what the checker does at run time). Each target phrase of a step is grounded with the
checker's rule, ``Grounder.ground_all``: every candidate class tying for the best WUP similarity
above ``track.wup_threshold`` is accepted. The target is right when one of the accepted classes
is a plan class of its step (the classes the subgoal navigates to or interacts with, with the tag
stage's navigation fallbacks: the next subgoal's receptacle and object). Candidates are

- scene: the object classes present in the episode's scene as the world builds it
  (``stages.evaluate.runner.scene_classes``: the objects of ``load_alfred_scene`` plus the Sliced
  class of each sliceable one), the labels detections can carry in that episode: the bar's figure;
- vocabulary: every class of every floor plan (``layouts/*-objects.json``), for comparison.

A second column counts the single best class (``Grounder.ground``: ties broken by shared words
and name) instead of the tie set, the stricter reading.

Targets come from the builder (``--milestones``: the tag stage's milestones.parquet) or, without
it, from the plan-aligned spans the builder is trained on (stages.tag.labels), printed as
"gt-aligned".

    python bench/bench_track.py --split valid_unseen --milestones data/tag/milestones.parquet
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import time
from pathlib import Path

os.environ.setdefault("NLTK_DATA", str(Path(__file__).resolve().parents[1] / ".nltk_data"))


def collect(alfred: str, split: str, milestones: str | None, limit: int = 0):
    """(phrase, plan classes, scene classes) per target, the vocabulary, and the source's name."""
    from stages.alfred.reader import iter_split, locate
    from stages.evaluate.runner import scene_classes
    from stages.tag.labels import nav_fallbacks, subgoal_targets, trajectory_examples
    from stages.tag.lexicon import build_lexicon
    from stages.track.milestones import read_builder_frame

    root = locate(alfred)
    vocabulary: set[str] = set()
    for f in (root.layouts_dir or Path("/nonexistent")).glob("*-objects.json"):
        vocabulary |= set(json.loads(f.read_text()))
    lex = build_lexicon(vocabulary)
    known = list(lex.phrases)
    trajs = {}
    for i, traj in enumerate(iter_split(root, split)):
        if limit and i >= limit:
            break
        trajs[traj.task] = traj
    scenes = {task: scene_classes(traj, root.root) for task, traj in trajs.items()}
    items: list[tuple[str, frozenset[str], frozenset[str]]] = []
    if milestones:
        source = f"builder ({milestones})"
        df = read_builder_frame(milestones)
        df = df[df["split"] == split]
        for task, step, high, targets in zip(df["task"], df["step"], df["high_idxs"], df["targets"], strict=True):
            traj = trajs.get(task)
            if traj is None:
                continue
            # A merged row's targets are checked at its last sentence (high_idxs); any of its
            # subgoals' classes is the plan's object.
            highs = [int(h) for h in high] if high is not None and len(high) else [int(step)]
            classes: set[str] = set()
            for h in highs:
                if h < len(traj.real_subgoals):
                    sg = traj.real_subgoals[h]
                    classes |= {c for _, c in subgoal_targets(traj, sg, known)} | set(nav_fallbacks(traj, sg))
            if not classes:
                continue
            for phrase in targets if targets is not None else []:
                items.append((str(phrase), frozenset(classes), frozenset(scenes[task] | classes)))
    else:
        source = "gt-aligned (plan spans via the tag lexicon; builder output not given)"
        for task, traj in trajs.items():
            for ex in trajectory_examples(traj, lex):
                for e in ex.entities:
                    items.append((" ".join(ex.words[e.start:e.end]), frozenset({e.cls}), frozenset(scenes[task] | {e.cls})))
    return items, vocabulary, source, len(trajs)


def score(grounder, items, vocabulary):
    """Counts right under the checker's rule and the single-best rule, scene and vocabulary candidates."""
    ok = collections.Counter()
    misses: collections.Counter = collections.Counter()
    for phrase, classes, scene in items:
        tie_scene = grounder.ground_all(phrase, scene)
        ok["scene"] += bool(tie_scene & classes)
        ok["scene_best"] += grounder.ground(phrase, scene).label in classes
        ok["vocab"] += bool(grounder.ground_all(phrase, vocabulary | classes) & classes)
        ok["vocab_best"] += grounder.ground(phrase, vocabulary | classes).label in classes
        if not tie_scene & classes:
            misses[(phrase.lower(), "/".join(sorted(classes)), "/".join(sorted(tie_scene)) or None)] += 1
    return ok, misses


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alfred", default=str(Path(__file__).resolve().parents[2] / "shared" / "alfred"))
    ap.add_argument("--split", default="valid_unseen")
    ap.add_argument("--milestones", default=None, help="the builder's milestones.parquet for --split")
    ap.add_argument("--threshold", type=float, default=None, help="WUP threshold (default: params track)")
    ap.add_argument("--limit", type=int, default=0, help="trajectories (0 = all)")
    ap.add_argument("--show", type=int, default=15, help="most frequent misses to print")
    args = ap.parse_args()

    from stages.params import load_section
    from stages.track.grounding import Grounder
    from stages.track.params import TrackParams

    params = load_section(TrackParams, "track")
    thr = args.threshold if args.threshold is not None else params.wup_threshold
    t0 = time.time()
    items, vocabulary, source, n_traj = collect(args.alfred, args.split, args.milestones, args.limit)
    t1 = time.time()
    ok, misses = score(Grounder(thr), items, vocabulary)
    dt = time.time() - t1
    n = max(len(items), 1)
    print(f"split {args.split}: {len(items)} targets from {n_traj} trajectories; source: {source}")
    print(f"WUP threshold {thr}; right = a class the checker accepts (ties for the best) is a plan class of the step")
    print(f"candidates = the episode's scene classes:  {ok['scene']}/{len(items)} = {100 * ok['scene'] / n:.2f}%  (bar: >= 90%)"
          f"   single best class: {100 * ok['scene_best'] / n:.2f}%")
    print(f"candidates = all {len(vocabulary)} classes:          {ok['vocab']}/{len(items)} = {100 * ok['vocab'] / n:.2f}%"
          f"   single best class: {100 * ok['vocab_best'] / n:.2f}%")
    print(f"reading + scenes: {t1 - t0:.1f} s; grounding: {dt:.1f} s ({1000 * dt / max(4 * len(items), 1):.2f} ms per grounding, cached)")
    print("most frequent misses among scene classes (phrase, plan classes, accepted):")
    for (phrase, cls, got), c in misses.most_common(args.show):
        print(f"  {c:5d}  {phrase!r:28s} {cls:36s} -> {got}")


if __name__ == "__main__":
    main()
