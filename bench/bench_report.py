"""Benchmark of the report stage: render time per table, and the error classifier against injected failures.

1. Timing: synthetic runs that follow the evaluate contract (stages/report/synthetic.py), 1,000
   episodes per run; every table is built and written (md, csv, png) in-process and through the CLI
   (a fresh `mtrack report <table>` process: interpreter start and imports included). Bar: <= 10 s.
2. Classifier: on perturbed-agent runs the injected failure that was fatal is known. For a failed
   episode the fatal subtask K is the last step's ``subtask``; the truth is the first injected failure
   recorded in K's segment (``kind@t:k`` with t in the segment and k <= K: the agent's own count can
   lag the real one), mapped to a category by params ``report.injected_aliases``; a collision the agent
   backed out of after fewer than ``collision_run`` bumps (and did not end the episode in) is skipped,
   as the paper's collision is being stuck; failed episodes
   with no such injection have no known truth ("(none)"): they are listed but left out of precision
   and recall (a second precision counts them as false positives). A ``moved_on_early`` at the last subtask is the agent
   stopping early (there is no next subtask to walk to): it is expected as "other" and shown apart.
   Precision and recall per category; bar >= 0.9. Real runs are read from --evaluate-dir
   (data/evaluate) when any perturbed run exists; synthetic runs are used otherwise, and say so.

Usage: python bench/bench_report.py [--evaluate-dir data/evaluate] [--episodes 1000] [--plan auto]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

CATEGORIES = ("collision", "other_object", "wander", "next_subtask")


def time_reports(episodes: int, work: Path) -> list[tuple[str, int, float, float, float, float]]:
    """(table, episodes, in-process wall and CPU s, CLI wall and CPU s) for one and four runs.

    CPU seconds (user + system) are what the table costs regardless of how many other jobs share
    the cores; wall seconds are what a user waits on this machine now."""
    from stages.report import ablation_report, errors_report, results_report, tasks_report
    from stages.report.params import ReportParams
    from stages.report.synthetic import SyntheticConfig, make_run

    params = ReportParams()
    out = []
    for n_runs in (1, 4):
        root = work / f"eval{n_runs}"
        dirs = []
        for i in range(n_runs):
            split = ("valid_unseen", "valid_seen")[i % 2]
            tracker = ("none", "proactive")[i // 2]
            d, _ = make_run(root / f"{split}-perturbed-{tracker}-oracle", SyntheticConfig(episodes=episodes),
                            seed=100 + i, split=split, tracker=tracker)
            dirs.append(d)
        for name, fn in (("errors", errors_report), ("results", results_report),
                         ("ablation", ablation_report), ("tasks", tasks_report)):
            t0, c0 = time.perf_counter(), time.process_time()
            fn(params, dirs, work / "out")
            inproc, inproc_cpu = time.perf_counter() - t0, time.process_time() - c0
            cmd = [sys.executable, "-m", "mtrack_cli.main", "report", name, "--evaluate-dir", str(root),
                   "--out", str(work / "cli")]
            if name == "errors":
                cmd += ["--plan", "none"]
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, "MTRACK_PROGRESS": "0"})
            cli = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cli_cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            out.append((name, n_runs * episodes, inproc, inproc_cpu, cli, cli_cpu))
    return out


def truth(episode, steps_of_episode, aliases, collision_run: int = 3) -> str:
    """The category of the fatal injected failure (see the module docstring)."""
    from stages.report.inputs import injected_category, parse_injected

    injected = [parse_injected(e) for e in episode["injected"]]
    if not injected:
        return "(none)"
    if steps_of_episode is not None and len(steps_of_episode) and any(e[2] >= 0 for e in injected):
        st = steps_of_episode.sort_values("t")
        sub = st["subtask"].to_numpy()
        k = int(sub[-1])
        changed = (sub != k).nonzero()[0]
        t_k = int(st["t"].to_numpy()[changed[-1] + 1]) if len(changed) else 0
        # The agent's own subtask count can lag the real one (it is still walking when the target
        # comes into reach), so an injection counts for K when it happened in K's segment at a
        # subtask <= K; the first such one is what the agent did first after failing.
        fatal = [e for e in injected if e[2] <= k and e[1] >= t_k]
        # A collision the agent backed out of after a bump or two is no error (the paper's "stuck,
        # can not get out"): it counts when it made collision_run failed MoveAhead in a row, or
        # the episode ended in it.
        bumps = ((st["action"] == "MoveAhead") & ~st["success"]).to_numpy()
        ts = st["t"].to_numpy()

        def stuck(t: int) -> bool:
            i = int(np.searchsorted(ts, t))
            run, j = 0, i
            while j < len(bumps) and j < i + 3 and not bumps[j]:  # the routine may turn first
                j += 1
            while j < len(bumps) and bumps[j]:
                run, j = run + 1, j + 1
            return run >= collision_run or (run > 0 and j == len(bumps))

        fatal = [e for e in fatal if e[0] != "collision" or stuck(e[1])]
    else:
        k, fatal = -1, injected  # labels without time and subtask (synthetic runs): one per episode
    if not fatal:
        return "(none)"
    kind = fatal[0][0]
    cat = injected_category(kind, aliases) or f"?{kind}"
    if cat == "next_subtask" and k == int(episode["subtasks_total"]) - 1:
        return "stopped early"
    return cat


def classifier_scores(run_dirs: list[Path], plans) -> tuple[Counter, list[str]]:
    """Confusion counts (truth, predicted) over failed, uncrashed episodes of the runs."""
    from stages.report.fatal import classify_run
    from stages.report.inputs import load_run, load_steps
    from stages.report.params import ReportParams

    params = ReportParams()
    conf: Counter = Counter()
    lines = []
    for d in run_dirs:
        run = load_run(d)
        steps = load_steps(d)
        pred = classify_run(run.episodes, steps, params.errors, plans(d, run))
        groups = dict(tuple(steps.groupby(["task", "repeat_idx"])))
        n = 0
        for (_, ep), (_, p) in zip(run.episodes.iterrows(), pred.iterrows(), strict=True):
            if ep["success"] or ep["crashed"]:
                continue
            n += 1
            truth_cat = truth(ep, groups.get((ep["task"], ep["repeat_idx"])), params.injected_aliases,
                              params.errors.collision_run)
            conf[(truth_cat, p["next"])] += 1
        lines.append(f"  {run.name}: {len(run.episodes)} episodes, {n} failed and classified")
    return conf, lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--evaluate-dir", type=Path, default=Path("data/evaluate"))
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--plan", default="auto", help="prepare actions.parquet, 'auto' or 'none' (real runs)")
    ap.add_argument("--skip-timing", action="store_true")
    args = ap.parse_args()
    os.environ.setdefault("MTRACK_PROGRESS", "0")

    with tempfile.TemporaryDirectory(prefix="bench_report_") as tmp:
        work = Path(tmp)
        if not args.skip_timing:
            print(f"== render time (synthetic runs, {args.episodes} episodes each; machine shared, figures pessimistic)")
            print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
            print(f"{'table':10s} {'episodes':>8s} {'in-proc wall':>12s} {'cpu':>6s} {'CLI wall':>9s} {'cpu':>6s} "
                  f"{'bar':>5s}")
            for name, n, inproc, inproc_cpu, cli, cli_cpu in time_reports(args.episodes, work):
                # The bar (CLI wall <= 10 s) is for 1,000 episodes; the four-run rows are for scale.
                mark = ("ok" if cli <= 10.0 else "MISS") if n <= 1000 else "info"
                print(f"{name:10s} {n:8d} {inproc:12.2f} {inproc_cpu:6.2f} {cli:9.2f} {cli_cpu:6.2f} {mark:>5s}")
            print(f"load average {os.getloadavg()[0]:.1f} after")

        from stages.artifacts import read_table
        from stages.evaluate.schemas import EPISODES
        from stages.report.inputs import load_plan_targets

        real = []
        if args.evaluate_dir.is_dir():
            for d in sorted(p.parent for p in args.evaluate_dir.glob("*/episodes.parquet")):
                agents = set(read_table(d / "episodes.parquet", EPISODES, columns=["agent"])["agent"])
                if "perturbed" in agents:
                    real.append(d)
        if real:
            from stages.report.inputs import find_plan

            candidates = [Path("data/prepare/actions.parquet"), Path("data/generated/actions.parquet")]

            def _resolve_plan(plan: str, dirs: list[Path]) -> Path | None:
                if plan == "none":
                    return None
                return find_plan(candidates, dirs)[0] if plan == "auto" else Path(plan)

            print(f"\n== classifier vs injected failures: {len(real)} real perturbed run(s) in {args.evaluate_dir}")

            def plans(d, run):
                path = _resolve_plan(args.plan, [d])
                print(f"  {d.name}: plan {path}")
                return load_plan_targets(path, set(run.episodes["task"])) if path else None

            conf, lines = classifier_scores(real, plans)
        else:
            from stages.report.synthetic import SyntheticConfig, make_run

            print("\n== classifier vs injected failures: SYNTHETIC runs (no real perturbed run found in "
                  f"{args.evaluate_dir}); the generator and the classifier share their author, so this is a "
                  "self-consistency check, not the bar")
            made = {}
            for i, tracker in enumerate(("none", "proactive")):
                d, plan = make_run(work / "syn" / f"valid_unseen-perturbed-{tracker}-oracle",
                                   SyntheticConfig(episodes=args.episodes), seed=7 + i, tracker=tracker)
                made[d] = plan
            conf, lines = classifier_scores(list(made), lambda d, run: made[d])
        print("\n".join(lines))
        truths = sorted({t for t, _ in conf})
        preds = ["collision", "other_object", "wander", "next_subtask", "other"]
        print("\nconfusion (rows: injected truth, columns: classified as)")
        print(f"{'':16s}" + "".join(f"{p:>14s}" for p in preds))
        for t in truths:
            print(f"{t:16s}" + "".join(f"{conf[(t, p)]:14d}" for p in preds))
        print(f"\n{'category':14s} {'precision':>10s} {'recall':>8s} {'support':>8s} {'bar':>5s} "
              f"{'precision incl. (none)':>23s}")
        for c in CATEGORIES:
            tp = conf[(c, c)]
            npred = sum(v for (t, p), v in conf.items() if p == c and t != "(none)")
            nall = sum(v for (t, p), v in conf.items() if p == c)
            ntrue = sum(v for (t, p), v in conf.items() if t == c)
            prec = tp / npred if npred else float("nan")
            rec = tp / ntrue if ntrue else float("nan")
            strict = tp / nall if nall else float("nan")
            ok = "ok" if npred and ntrue and prec >= 0.9 and rec >= 0.9 else "MISS"
            print(f"{c:14s} {prec:10.3f} {rec:8.3f} {ntrue:8d} {ok:>5s} {strict:23.3f}")
        stop = conf[("stopped early", "other")], sum(v for (t, _), v in conf.items() if t == "stopped early")
        if stop[1]:
            print(f"stopped early (moved on at the last subtask) classified 'other': {stop[0]}/{stop[1]}")


if __name__ == "__main__":
    main()
