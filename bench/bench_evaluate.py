"""Evaluation bars: expert SR vs the split's replay success, tracker ordering, and run time.

    python bench/bench_evaluate.py replay --run data/evaluate/valid_unseen-expert-none-oracle
        expert SR of that run vs the replay success rate of the same episodes (world replay)
    python bench/bench_evaluate.py compare data/evaluate/valid_unseen-perturbed-{none,passive,proactive,gt}-oracle
        SR with intervals per run, the ordering bar, injected "moved on early" failures that happened
    python bench/bench_evaluate.py time --tracker proactive --perception oracle [--limit K]
        wall-clock time of a full run (821 valid_unseen episodes: bar 10 min oracle, 60 min detector)
    python bench/bench_evaluate.py timings --milestones M --checkpoint data/detect/model/checkpoint.pt
        both timing bars at once: the oracle run of all 821 episodes and a detector run of an
        evenly spread sample (--detector-sample 20), projected to 821 (method printed)
    python bench/bench_evaluate.py detector-speed --run data/evaluate/valid_unseen-perturbed-proactive-oracle
        per-frame cost of the detector, projected to 821 episodes (bar 60 min)
    python bench/bench_evaluate.py aligned-milestones --split valid_unseen --out /tmp/aligned.parquet
        builder-format milestones from the plan-aligned spans (a perfect builder), for when the
        tagger's milestones are not there yet
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("NLTK_DATA", str(REPO / ".nltk_data"))
os.environ.setdefault("MTRACK_PROGRESS", "0")
ALFRED = REPO.parent / "shared" / "alfred"


def cmd_replay(args) -> None:
    import pandas as pd

    from stages.alfred.reader import load_trajectory, locate
    from stages.artifacts import read_table
    from stages.evaluate.schemas import EPISODES
    from stages.world import replay_trajectory

    eps = read_table(Path(args.run) / "episodes.parquet", EPISODES)
    root = locate(args.alfred)
    split = eps["split"].iloc[0]
    t0 = time.time()
    rep = {}
    for task in dict.fromkeys(eps["task"]):
        traj = load_trajectory(root.traj_path(split, task), split, task)
        rep[task] = replay_trajectory(traj, root.root).success
    eps["replay"] = eps["task"].map(rep)
    n = len(eps)
    sr, rr = eps["success"].mean(), eps["replay"].mean()
    mism = eps[eps["success"] != eps["replay"]]
    print(f"{args.run}: {n} episodes ({len(rep)} trajectories), replayed in {time.time() - t0:.0f} s")
    print(f"expert SR {100 * sr:.2f}%   replay success rate {100 * rr:.2f}%   "
          f"(bar: equal) -> {'EQUAL' if sr == rr else 'DIFFERENT'}; {len(mism)} episodes disagree")
    if len(mism):
        print(pd.DataFrame({"task": mism["task"], "expert": mism["success"], "replay": mism["replay"],
                            "failed_actions": mism["failed_actions"]}).head(10).to_string(index=False))


def cmd_compare(args) -> None:
    from stages.artifacts import read_json, read_table
    from stages.evaluate.schemas import EPISODES, METRICS

    rows = []
    for run in args.runs:
        m = read_json(Path(run) / "metrics.json", METRICS)
        eps = read_table(Path(run) / "episodes.parquet", EPISODES)
        inj = eps["injected"].explode().dropna().str.split("@").str[0].value_counts().to_dict()
        moved = int(eps["injected"].apply(lambda v: any(str(x).startswith("moved_on_early") for x in v)).sum())
        rows.append((eps["tracker"].iloc[0], m, inj, moved, len(eps)))
    print(f"{'tracker':10s} {'n':>4s} {'SR %':>7s} {'95% interval':>17s} {'GC %':>7s} {'PLWSR %':>8s}  "
          f"moved-on-early episodes  injected failures that happened")
    for tr, m, inj, moved, n in rows:
        print(f"{tr:10s} {n:4d} {100 * m['SR']['value']:7.2f} [{100 * m['SR']['lo']:6.2f}, {100 * m['SR']['hi']:6.2f}] "
              f"{100 * m['GC']['value']:7.2f} {100 * m['PLWSR']['value']:8.2f}  {moved:23d}  {inj}")
    sr = {tr: m["SR"]["value"] for tr, m, *_ in rows}
    if all(k in sr for k in ("none", "passive", "proactive", "gt")):
        order = sr["proactive"] > sr["passive"] > sr["none"]
        print(f"proactive > passive > none: {order}   gt >= proactive: {sr['gt'] >= sr['proactive']}")


def timed_run(args, perception: str, sample: int | None, limit: int | None = None) -> dict:
    """One evaluation run, timed: wall and CPU (all workers) and the figures projected to 821 episodes.

    Projection from a sample of n episodes spread evenly over the split: wall x 821 / n (this
    machine as loaded now) and CPU x 821 / n / workers (what the wall time would be on idle cores,
    the workers sharing nothing)."""
    from stages.agents.params import AgentParams
    from stages.evaluate import EvaluateParams, RunSpec, run
    from stages.evaluate.runner import detector_fields
    from stages.params import load_section
    from stages.track.modes import uses_builder
    from stages.track.params import TrackParams
    from stages.world.params import WorldParams

    over = {"workers": args.workers}
    if perception == "detector":
        over["detector_checkpoint"] = args.checkpoint
    ep = load_section(EvaluateParams, "evaluate", REPO / "params.yaml", over)
    spec = RunSpec(run=f"bench-{args.agent}-{args.tracker}-{perception}", split=args.split, agent=args.agent,
                   tracker=args.tracker, perception=perception, alfred=str(args.alfred),
                   milestones=args.milestones if uses_builder(args.tracker) else None,
                   evaluate=ep, track=load_section(TrackParams, "track", REPO / "params.yaml"),
                   agents=load_section(AgentParams, "agents", REPO / "params.yaml"),
                   world=load_section(WorldParams, "world", REPO / "params.yaml"),
                   **detector_fields(perception, ep, REPO / "params.yaml"))
    out = Path(args.out) / spec.run
    shutil.rmtree(out, ignore_errors=True)
    load0 = os.getloadavg()[0]
    t0, c0 = time.time(), os.times()
    res = run(spec, out, limit=limit, sample=sample)
    wall, c1 = time.time() - t0, os.times()
    cpu = (c1.user + c1.children_user + c1.system + c1.children_system) - (c0.user + c0.children_user + c0.system + c0.children_system)
    n = res.metrics["n"]
    return {"run": spec.run, "perception": perception, "n": n, "steps": int(res.episodes["steps"].sum()),
            "workers": ep.workers, "wall": wall, "cpu": cpu, "load": (load0, os.getloadavg()[0]),
            "sr": res.metrics["SR"]["value"], "crashed": int(res.episodes["crashed"].sum()),
            "est_wall": wall * 821 / max(n, 1), "est_cpu": cpu * 821 / max(n, 1) / ep.workers,
            "bar": 600 if perception == "oracle" else 3600}


def report_timing(r: dict) -> None:
    bar = r["bar"] / 60
    how = "measured" if r["n"] >= 821 else f"projected from {r['n']} episodes spread over the split (x 821/{r['n']})"
    print(f"{r['run']}: {r['n']} episodes, {r['steps']} steps, {r['workers']} workers: {r['wall']:.0f} s wall, "
          f"{r['cpu']:.0f} s CPU (load average {r['load'][0]:.1f} -> {r['load'][1]:.1f} on {os.cpu_count()} cores); "
          f"SR {100 * r['sr']:.2f}%, {r['crashed']} crashed")
    print(f"  {1000 * r['wall'] / max(r['steps'], 1):.1f} ms per step wall; 821 episodes, {how}:")
    print(f"    wall, this machine as loaded: {r['est_wall'] / 60:.1f} min (bar {bar:.0f} min) -> "
          f"{'met' if r['est_wall'] <= r['bar'] else 'NOT met'}")
    print(f"    CPU / {r['workers']} workers (idle cores): {r['est_cpu'] / 60:.1f} min (bar {bar:.0f} min) -> "
          f"{'met' if r['est_cpu'] <= r['bar'] else 'NOT met'}")


def cmd_time(args) -> None:
    report_timing(timed_run(args, args.perception, args.sample, args.limit))


def cmd_timings(args) -> None:
    """Both timing bars: the oracle run (full split unless --oracle-sample) and the detector run
    (a sample unless --detector-sample 0), each projected to 821 episodes where it is a sample."""
    runs = [timed_run(args, "oracle", args.oracle_sample or None),
            timed_run(args, "detector", args.detector_sample or None)]
    print(f"tracker {args.tracker}, agent {args.agent}, split {args.split}, milestones {args.milestones}, "
          f"detector {args.checkpoint}")
    for r in runs:
        report_timing(r)


def cmd_detector_speed(args) -> None:
    """Per-frame cost of detector perception, projected to the full split from a run's step count.

    Uses the trained checkpoint when there is one; otherwise an untrained model of the configured
    architecture (speed only: weights do not change the network's arithmetic, though they change
    how many boxes reach the mask head, so the figure is indicative)."""
    import numpy as np
    import torch

    from stages.artifacts import read_table
    from stages.detect.checkpoint import load_model
    from stages.detect.inference import inference_settings
    from stages.detect.model import build_model
    from stages.detect.params import DetectParams
    from stages.detect.predictor import DetectorPredictor
    from stages.evaluate.schemas import EPISODES
    from stages.params import load_section

    torch.set_num_threads(1)  # one thread per evaluation worker
    ck = Path(args.checkpoint)
    params = load_section(DetectParams, "detect", REPO / "params.yaml")
    if ck.exists():
        model, classes, _ = load_model(ck)
        what = f"trained checkpoint {ck}"
    else:
        classes = ["__background__"] + [f"c{i}" for i in range(110)]
        model = build_model(params.model, len(classes))
        what = f"UNTRAINED model ({ck} does not exist): speed only"
    pred = DetectorPredictor.with_settings(model, classes, inference_settings(params))  # evaluate's perception
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (300, 300, 3), dtype=np.uint8) for _ in range(args.frames)]
    pred.predict(frames[:1])
    t0 = time.time()
    for f in frames:
        pred.predict([f])
    per = (time.time() - t0) / len(frames)
    eps = read_table(Path(args.run) / "episodes.parquet", EPISODES)
    per_ep = (eps["steps"] + 1).mean()  # one detection per step (the first frame too)
    total = per * per_ep * 821 / args.workers
    print(f"detector perception ({what}): {1000 * per:.0f} ms per 300x300 frame, 1 thread "
          f"(load average {os.getloadavg()[0]:.1f})")
    print(f"  {per_ep:.1f} frames per episode (from {args.run}); 821 episodes on {args.workers} workers: "
          f"~{total / 60:.0f} min for detection alone (bar 60 min) -> {'met' if total <= 3600 else 'NOT met'}")


def cmd_aligned(args) -> None:
    import pandas as pd

    from stages.alfred.reader import iter_split, locate
    from stages.artifacts import write_table
    from stages.tag.labels import trajectory_examples
    from stages.tag.lexicon import build_lexicon
    from stages.track.milestones import MILESTONES_SCHEMA

    root = locate(args.alfred)
    classes = set()
    for f in (root.layouts_dir or Path("/nonexistent")).glob("*-objects.json"):
        classes |= set(json.loads(f.read_text()))
    lex = build_lexicon(classes)
    rows = []
    for traj in iter_split(root, args.split):
        for ex in trajectory_examples(traj, lex):
            ents = sorted(ex.entities, key=lambda e: e.start)
            rows.append({"task": traj.task, "split": args.split, "repeat_idx": ex.repeat_idx, "step": ex.high_idx,
                         "targets": [" ".join(ex.words[e.start:e.end]) for e in ents],
                         "types": [e.type for e in ents]})
    df = pd.DataFrame(rows)
    df["repeat_idx"] = df["repeat_idx"].astype("int32")
    df["step"] = df["step"].astype("int32")
    write_table(df, args.out, MILESTONES_SCHEMA, params={"split": args.split, "source": "plan-aligned spans"})
    print(f"wrote {args.out}: {len(df)} step rows, {df['targets'].apply(len).sum()} targets")


def _run_options(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of an evaluation run that the timing commands share."""
    p.add_argument("--split", default="valid_unseen")
    p.add_argument("--agent", default="perturbed")
    p.add_argument("--tracker", default="proactive")
    p.add_argument("--milestones", default="data/tag/milestones.parquet")
    p.add_argument("--alfred", default=str(ALFRED))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--checkpoint", default="data/detect/model/checkpoint.pt")
    p.add_argument("--out", default="/tmp/mtrack_bench_evaluate")
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("replay")
    p.add_argument("--run", required=True)
    p.add_argument("--alfred", default=str(ALFRED))
    p = sub.add_parser("compare")
    p.add_argument("runs", nargs="+")
    p = _run_options(sub.add_parser("time"))
    p.add_argument("--perception", default="oracle")
    p.add_argument("--limit", type=int, default=None)
    p.add_argument("--sample", type=int, default=None, help="episodes spread over the split (projected to 821)")
    p = _run_options(sub.add_parser("timings"))
    p.add_argument("--oracle-sample", type=int, default=0, help="0: all 821 episodes")
    p.add_argument("--detector-sample", type=int, default=20, help="0: all 821 episodes")
    p = sub.add_parser("detector-speed")
    p.add_argument("--checkpoint", default="data/detect/model/checkpoint.pt")
    p.add_argument("--run", required=True, help="a finished run (its steps per episode)")
    p.add_argument("--frames", type=int, default=20)
    p.add_argument("--workers", type=int, default=2)
    p = sub.add_parser("aligned-milestones")
    p.add_argument("--split", default="valid_unseen")
    p.add_argument("--alfred", default=str(ALFRED))
    p.add_argument("--out", required=True)
    args = ap.parse_args()
    {"replay": cmd_replay, "compare": cmd_compare, "time": cmd_time, "detector-speed": cmd_detector_speed,
     "timings": cmd_timings,
     "aligned-milestones": cmd_aligned}[args.cmd](args)


if __name__ == "__main__":
    main()
