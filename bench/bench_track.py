"""Grounding bar: the share of milestone targets that WUP-ground to the class of the plan's object.

Targets come from the builder (``--milestones data/tag/milestones.parquet``) or, where that is not
given, from the plan-aligned spans the builder is trained on (stages.tag.labels: each plan class
found in the sentence through the tag lexicon), printed as "gt-aligned". Each target is grounded
among the classes of its episode's floor plan (what a detector could report there) and among all
classes; it is right when the grounded class is one of the step's plan classes.

    python bench/bench_track.py --split valid_unseen [--milestones data/tag/milestones.parquet]
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import time
from pathlib import Path

os.environ.setdefault("NLTK_DATA", str(Path(__file__).resolve().parents[1] / ".nltk_data"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alfred", default=str(Path(__file__).resolve().parents[2] / "shared" / "alfred"))
    ap.add_argument("--split", default="valid_unseen")
    ap.add_argument("--milestones", default=None, help="the builder's milestones.parquet for --split")
    ap.add_argument("--threshold", type=float, default=None, help="WUP threshold (default: params track)")
    ap.add_argument("--limit", type=int, default=0, help="trajectories (0 = all)")
    ap.add_argument("--show", type=int, default=15, help="most frequent misses to print")
    args = ap.parse_args()

    from stages.alfred.reader import iter_split, locate
    from stages.params import load_section
    from stages.tag.labels import nav_fallbacks, subgoal_targets, trajectory_examples
    from stages.tag.lexicon import build_lexicon
    from stages.track.grounding import Grounder
    from stages.track.milestones import read_builder_frame
    from stages.track.params import TrackParams

    params = load_section(TrackParams, "track")
    thr = args.threshold if args.threshold is not None else params.wup_threshold
    g = Grounder(thr)
    root = locate(args.alfred)
    all_classes: set[str] = set()
    plan_objects: dict[str, set[str]] = {}
    for f in (root.layouts_dir or Path("/nonexistent")).glob("*-objects.json"):
        all_classes |= set(json.loads(f.read_text()))
    lex = build_lexicon(all_classes)
    known = list(lex.phrases)
    trajs = {}
    for i, traj in enumerate(iter_split(root, args.split)):
        if args.limit and i >= args.limit:
            break
        trajs[traj.task] = traj
        fp = traj.scene.floor_plan
        if fp not in plan_objects:
            f = root.layouts_dir / f"{fp}-objects.json" if root.layouts_dir else None
            plan_objects[fp] = set(json.loads(f.read_text())) if f and f.is_file() else set()
    # (phrase, step's plan classes, scene classes) per target
    items: list[tuple[str, set[str], set[str]]] = []
    source = "builder" if args.milestones else "gt-aligned (plan spans via the tag lexicon; builder output not given)"
    if args.milestones:
        df = read_builder_frame(args.milestones)
        df = df[df["split"] == args.split]
        for task, step, targets in zip(df["task"], df["step"], df["targets"], strict=True):
            traj = trajs.get(task)
            if traj is None or step >= len(traj.real_subgoals):
                continue
            sg = traj.real_subgoals[int(step)]
            classes = {c for _, c in subgoal_targets(traj, sg, known)} | set(nav_fallbacks(traj, sg))
            scene = plan_objects[traj.scene.floor_plan] | {o.object_type for o in traj.scene.object_poses}
            for phrase in targets if targets is not None else []:
                items.append((str(phrase), classes, scene | classes))
    else:
        for traj in trajs.values():
            scene = plan_objects[traj.scene.floor_plan] | {o.object_type for o in traj.scene.object_poses}
            for ex in trajectory_examples(traj, lex):
                for e in ex.entities:
                    items.append((" ".join(ex.words[e.start:e.end]), {e.cls}, scene | {e.cls}))
    t0 = time.time()
    ok_scene = ok_all = 0
    misses: collections.Counter = collections.Counter()
    for phrase, classes, scene in items:
        a = g.ground(phrase, scene).label
        b = g.ground(phrase, all_classes | classes).label
        ok_scene += a in classes
        ok_all += b in classes
        if a not in classes:
            misses[(phrase.lower(), "/".join(sorted(classes)), a)] += 1
    dt = time.time() - t0
    n = len(items)
    print(f"split {args.split}: {n} targets from {len(trajs)} trajectories; source: {source}")
    print(f"WUP threshold {thr}")
    print(f"grounded to the plan's class among the floor plan's classes: {ok_scene}/{n} = {100 * ok_scene / max(n, 1):.2f}%  (bar: >= 90%)")
    print(f"grounded to the plan's class among all {len(all_classes)} classes:  {ok_all}/{n} = {100 * ok_all / max(n, 1):.2f}%")
    print(f"grounding time: {dt:.1f} s ({1000 * dt / max(2 * n, 1):.2f} ms per grounding, cached)")
    print("most frequent misses (phrase, plan class, grounded):")
    for (phrase, cls, got), c in misses.most_common(args.show):
        print(f"  {c:5d}  {phrase!r:28s} {cls:24s} -> {got}")


if __name__ == "__main__":
    main()
