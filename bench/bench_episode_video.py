"""Benchmark of `mtrack report episode`: the wall time to replay a recorded episode of at least 100
steps and write its annotated GIF and contact sheet. Bar: a 100-step episode in <= 10 s.

The episode comes from the longest one under --evaluate-dir (data/evaluate) when a run there has one
of 100 steps or more; otherwise a small generated world is built and the perturbed agent (wandering
often, so that episodes run long) evaluated on it in a temporary folder, which is not timed.

Usage: python bench/bench_episode_video.py [--evaluate-dir data/evaluate] [--min-steps 100]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

BAR_S = 10.0
BENCH_WORLD = dict(seed=3, n_train=4, n_valid=6, train_floor_plans=1, unseen_floor_plans=1, objects_per_task=10,
                   validate="world", workers=1)


def load_note() -> str:
    load = os.getloadavg()[0]
    return f"load average {load:.1f} on {os.cpu_count()} cores" + (" (shared: wall figures pessimistic)" if load > 1.5 else "")


def longest(run_dirs: list[Path], min_steps: int) -> tuple[Path, str, int, int] | None:
    """(run, task, repeat_idx, steps) of the longest replayable episode with >= min_steps rows."""
    from stages.artifacts import read_table
    from stages.errors import MtrackError
    from stages.evaluate.schemas import EPISODES, STEPS

    best = None
    for d in run_dirs:
        try:
            steps = read_table(d / "steps.parquet", STEPS, columns=["task", "repeat_idx", "t", "mask"])
            eps = read_table(d / "episodes.parquet", EPISODES, columns=["task", "repeat_idx", "crashed"])
        except MtrackError:
            continue  # a v1 table (no replay columns) or no run here
        ok = {(t, int(r)) for t, r, c in eps.itertuples(index=False) if not c}
        for (task, rep), n in steps.groupby(["task", "repeat_idx"]).size().items():
            if (task, int(rep)) in ok and n >= min_steps and (best is None or n > best[3]):
                best = (d, str(task), int(rep), int(n))
    return best


def bench_world(work: Path) -> list[Path]:
    """A small generated world and a long-wandering perturbed agent's run on it."""
    from stages.alfred.params import PrepareParams
    from stages.alfred.prepare import run as prepare
    from stages.world.procgen import GenerateParams, generate

    root = work / "world"
    generate(GenerateParams(**BENCH_WORLD), root)
    prepare(PrepareParams(), root, root)
    from typer.testing import CliRunner

    from mtrack_cli.main import app

    params = work / "params.yaml"
    params.write_text("agents:\n  p_wander: 0.06\n  p_collide: 0.03\n  p_move_on: 0.2\n")
    res = CliRunner().invoke(app, ["evaluate", "--split", "valid_unseen", "--agent", "perturbed", "--tracker", "gt",
                                   "--alfred", str(root), "--out", str(work / "evaluate"), "--workers", "1",
                                   "--params", str(params)])
    if res.exit_code != 0:
        raise SystemExit(f"could not build the bench run: {res.output[-400:]}")
    return sorted(p.parent for p in (work / "evaluate").glob("*/episodes.parquet"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evaluate-dir", type=Path, default=Path("data/evaluate"))
    ap.add_argument("--min-steps", type=int, default=100)
    args = ap.parse_args(argv)

    from stages.report.params import ReportParams
    from stages.report.stage import episode_report

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        runs = sorted(p.parent for p in args.evaluate_dir.glob("*/episodes.parquet")) if args.evaluate_dir.is_dir() else []
        pick = longest(runs, args.min_steps)
        source = str(args.evaluate_dir)
        if pick is None:
            pick = longest(bench_world(work), args.min_steps)
            source = "a generated bench world (no replayable run of that length under --evaluate-dir)"
        if pick is None:
            print(f"no episode of {args.min_steps} steps or more to render")
            return 1
        run, task, rep, n = pick
        plan = run.parent.parent / "world" / "actions.parquet"
        t0, c0 = time.perf_counter(), time.process_time()
        files = episode_report(ReportParams(), run, task, rep, work / "out", plan if plan.exists() else None)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        size = files.animation.stat().st_size / 1e6
    per100 = wall * 100 / n
    print(f"episode video: {n} steps of {run.name} ({source}) replayed, drawn and written as GIF ({size:.1f} MB) "
          f"+ contact sheet in {wall:.2f} s wall, {cpu:.2f} s CPU ({per100:.2f} s per 100 steps; bar {BAR_S:.0f} s "
          f"for 100); {load_note()}")
    return 0 if per100 <= BAR_S else 1


if __name__ == "__main__":
    sys.exit(main())
