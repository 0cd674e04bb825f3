"""Generated vs real ALFRED: task-type mix, expert length, subgoals, sentence length; and speed.

    .venv/bin/python bench/bench_procgen.py [--n 1000] [--validate world|geometry] [--alfred ../shared/alfred]

Generates ``--n`` tasks (80% train, 10% per valid split) into a temporary directory, times it,
then prints a table of the generated data next to the real ALFRED train split and the ratio of
median expert lengths (bar: within a factor of 2).
"""

from __future__ import annotations

import argparse
import collections
import os
import resource
import statistics
import tempfile
import time
import warnings
from pathlib import Path

from stages.alfred.reader import iter_split, locate
from stages.alfred.records import TASK_TYPES
from stages.world.procgen import GenerateParams, generate


def _cpu() -> float:
    """User + system CPU seconds of this process and its finished children (the workers)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def stats(root: Path, splits: tuple[str, ...], limit: int | None = None) -> dict:
    r = locate(root)
    mix: collections.Counter = collections.Counter()
    lengths, subgoals, words = [], [], []
    named = [0, 0]  # step sentences with a target argument; of those, naming it by its class name
    n = 0
    for split in splits:
        for i, tr in enumerate(iter_split(r, split)):
            if limit is not None and i >= limit:
                break
            n += 1
            mix[tr.task_type] += 1
            lengths.append(tr.expert_length)
            subgoals.append(len(tr.real_subgoals))
            real_sg = tr.real_subgoals
            for a in tr.annotations:
                words += [len(s.split()) for s in a.high_descs]
                for sg, sent in zip(real_sg, a.high_descs, strict=False):
                    if sg.args:
                        named[0] += 1
                        named[1] += sg.args[0] in sent.lower().replace(" ", "")
    return {"n": n, "mix": mix, "len": lengths, "sub": subgoals, "words": words,
            "class_named": named[1] / max(named[0], 1)}


def _q(v: list[int]) -> str:
    qs = statistics.quantiles(v, n=4)
    return f"{statistics.median(v):6.1f} ({qs[0]:.0f}-{qs[2]:.0f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--validate", default="world", choices=("world", "geometry"))
    ap.add_argument("--alfred", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "alfred"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--alfred-limit", type=int, default=2000, help="real train trajectories read (speed)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    n_valid = max(1, args.n // 10)
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), _cpu()
        info = generate(GenerateParams(n_train=args.n - 2 * n_valid, n_valid=n_valid, validate=args.validate,
                                       workers=args.workers), tmp)
        dt, cpu = time.perf_counter() - t0, _cpu() - c0
        print(f"generated {args.n} tasks in {dt:.1f} s wall (validate={args.validate}, {args.workers} workers; "
              f"bar: <= 60 s) -> {args.n / dt:.1f} tasks/s; CPU {cpu:.1f} s (this process + workers), "
              f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        if info.replayed:
            for s in info.replayed:
                print(f"  replay {s}: {info.replay_success[s]}/{info.replayed[s]} succeed "
                      f"(after replacing {info.replaced} failed draws in all)")
        gen = stats(Path(tmp), ("train", "valid_seen", "valid_unseen"))
    real = None
    if (Path(args.alfred) / "json_2.1.0").is_dir():
        real = stats(Path(args.alfred), ("train",), args.alfred_limit)
    print()
    print(f"{'':38s} {'generated':>22s} {'ALFRED train':>22s}")
    print(f"{'trajectories':38s} {gen['n']:>22d} {real['n'] if real else '-':>22}")
    for t in TASK_TYPES:
        g = 100 * gen["mix"][t] / gen["n"]
        a = f"{100 * real['mix'][t] / real['n']:.1f}%" if real else "-"
        print(f"  {t:36s} {g:>21.1f}% {a:>22s}")
    for key, label in (("len", "expert length median (IQR)"), ("sub", "subgoals median (IQR)"),
                       ("words", "step sentence words median (IQR)")):
        print(f"{label:38s} {_q(gen[key]):>22s} {(_q(real[key]) if real else '-'):>22s}")
    share = f"{100 * real['class_named']:.1f}%" if real else "-"
    print(f"{'steps naming the target by class name':38s} {100 * gen['class_named']:>21.1f}% {share:>22s}")
    if real:
        ratio = statistics.median(gen["len"]) / statistics.median(real["len"])
        print(f"\nmedian expert length ratio generated/ALFRED: {ratio:.2f} (bar: within 0.5-2.0)")


if __name__ == "__main__":
    main()
