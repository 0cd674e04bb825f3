"""Evaluation and A2C rollout throughput on the local and Ray backends with 1 and 2 workers, side by side.

Evaluation: runs the same units of episodes (the generated world's train split unless --alfred
names another root) through each backend, the way `mtrack evaluate` does, and prints episodes/s and
env steps/s once every worker is built and has run one unit (start-up is printed apart: Ray's
instance and its actors' imports are paid once per command). A2C: rounds of train-agent's rollouts
(an untrained LSTM-L of the default size, tracking on, ``--envs`` episodes a round in units of
``train_agent.a2c.unit_episodes`` taken by whichever worker is free, the weights sent once a round), then the learner's replay and backward, as `mtrack
train-agent` runs them; env steps/s of the rollouts alone and of whole rounds, the first round left
out (start-up). Bars: 2 workers >= 1.6x 1 worker's rate, and Ray within 15% of the local process
backend at the same worker count. The load average is printed: on a shared 2-core machine the
figures move with whatever else runs.

    .venv/bin/python bench/bench_ray.py [--part evaluate|a2c|both] [--repeat 3] [--alfred data/generated] [--chunk 2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("NLTK_DATA", str(REPO / ".nltk_data"))
os.environ.setdefault("MTRACK_PROGRESS", "0")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as `mtrack evaluate` sets it (mtrack_cli._common)
# The world tests/conftest.py generates: 72 train episodes, every task replays to success.
WORLD = dict(seed=3, n_train=24, n_valid=6, train_floor_plans=2, unseen_floor_plans=1, objects_per_task=10,
             validate="world", workers=1)
SPEEDUP_BAR = 1.6
OVERHEAD_BAR = 0.15


def world(path: str | None, train_tasks: int = WORLD["n_train"]) -> Path:
    if path:
        return Path(path)
    from stages.alfred.params import PrepareParams
    from stages.alfred.prepare import run
    from stages.world.procgen import GenerateParams, generate

    out = Path(tempfile.mkdtemp(prefix="bench_ray_")) / "generated"
    generate(GenerateParams(**{**WORLD, "n_train": train_tasks}), out)
    run(PrepareParams(), out, out)
    return out


def settle(timeout_s: float = 20.0) -> None:
    """Wait until the Ray instance a measurement stopped has exited: its processes winding down
    would otherwise take CPU from the next measurement."""
    import psutil

    names = ("raylet", "gcs_server", "ray::", "default_worker", "dashboard", "log_monitor")
    end = time.monotonic() + timeout_s
    me = os.getpid()
    while time.monotonic() < end:
        busy = [p for p in psutil.process_iter(["name", "cmdline"]) if p.pid != me and any(
            n in " ".join(p.info["cmdline"] or [p.info["name"] or ""]) for n in names)]
        if not busy:
            return
        time.sleep(0.5)


def trials(repeat: int, part: str, root: Path, report) -> dict[tuple[str, int], list[dict]]:
    """``part``'s measurement for 1 and 2 workers on each backend, ``repeat`` times interleaved (so
    slow drift in the machine's load falls on every configuration alike)."""
    res: dict[tuple[str, int], list[dict]] = {}
    for _ in range(repeat):
        for workers in (1, 2):
            for name in ("local", "ray"):
                load = os.getloadavg()[0]
                r = isolated(part, name, workers, root)
                res.setdefault((name, workers), []).append(r)
                report(name, workers, r, load)
                if name == "ray":
                    settle()
    return res


def isolated(part: str, name: str, workers: int, root: Path) -> dict:
    """One measurement in a fresh Python process (this script with ``--one``): a measurement run in
    this process would find the caches earlier ones warmed (scenes built, WordNet read), which the
    processes of 2 local workers and Ray's actors never do."""
    cmd = [sys.executable, __file__, *sys.argv[1:], "--alfred", str(root), "--one", f"{part}:{name}:{workers}"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    lines = [line for line in out.stdout.splitlines() if line.startswith("RESULT ")]
    if out.returncode != 0 or not lines:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out.stderr[-3000:]}")
    return json.loads(lines[-1].removeprefix("RESULT "))


class CpuMeter:
    """CPU seconds (user + system) of this process, its descendants and Ray's actors, polled every
    ``period`` s and kept per process: Ray ends an actor once its units are done, and its time must
    stay counted (up to one period of an exiting process's work is missed). Beside a wall rate it
    separates work that grew per episode (contention) from cores the machine did not deliver."""

    def __init__(self, period: float = 0.5) -> None:
        import threading

        self.seen: dict[int, float] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(period,), daemon=True)
        self._thread.start()

    def _poll(self) -> None:
        import psutil

        me = psutil.Process()
        procs = {p.pid: p for p in [me, *me.children(recursive=True)]}
        # Not all of Ray's actor processes descend from the driver; one Ray instance runs at a
        # time here (settle), so their title finds them.
        for p in psutil.process_iter(["cmdline"]):
            if p.pid not in procs and any(a.startswith("ray::") for a in p.info["cmdline"] or []):
                procs[p.pid] = p
        for pid, proc in procs.items():
            try:
                t = proc.cpu_times()
            except psutil.Error:  # exited meanwhile: keep what was seen
                continue
            with self._lock:
                self.seen[pid] = t.user + t.system

    def _run(self, period: float) -> None:
        while not self._stop.wait(period):
            self._poll()

    def total(self) -> float:
        self._poll()
        with self._lock:
            return sum(self.seen.values())

    def close(self) -> None:
        self._stop.set()
        self._thread.join()


def measure(backend, workers: int, spec, units: list) -> dict:
    """Start-up (until as many units as workers are back: each built and warm, roughly) and the
    throughput over the units after those."""
    from stages.evaluate.runner import Units

    t0 = time.perf_counter()
    t1, back, episodes, steps, c1 = t0, 0, 0, 0, 0.0
    meter = CpuMeter()
    with backend.open(Units, (spec,), workers) as results:
        for _, (eps, rows) in results(units):
            back += 1
            if back == workers:
                t1, c1 = time.perf_counter(), meter.total()
            elif back > workers:
                episodes += len(eps)
                steps += len(rows)
        t2, c2 = time.perf_counter(), meter.total()
    meter.close()
    return {"start": t1 - t0, "work": t2 - t1, "episodes": episodes, "eps_s": episodes / (t2 - t1),
            "steps_s": steps / (t2 - t1), "total": time.perf_counter() - t0,
            "cpu_per": (c2 - c1) / max(episodes, 1), "cores": (c2 - c1) / (t2 - t1)}


def measure_a2c(backend, workers: int, root: Path, rounds: int, envs: int, steps: int, unit: int | None,
                threads: int = 0) -> dict:
    """A2C rounds through ``backend``: rollouts on the workers in units of ``unit`` episodes (0: one
    share per worker), replay and backward here."""
    import numpy as np
    import torch

    from stages.agents.learned import checkpoint as ckpt
    from stages.agents.learned.engine import a2c_loss, discounted_returns
    from stages.agents.learned.language import SentenceEncoder
    from stages.agents.learned.params import TrainAgentParams
    from stages.agents.learned.rollout import Roller, RolloutWorker
    from stages.agents.learned.train import (
        episode_seed,
        input_spec,
        model_config,
        rollout_threads,
        rollout_units,
    )
    from stages.alfred.reader import locate
    from stages.evaluate.runner import episode_list
    from stages.threads import set_threads
    from stages.track.params import TrackParams
    from stages.world.params import WorldParams

    p = TrainAgentParams(threads=threads or TrainAgentParams().threads)
    unit = p.a2c.unit_episodes if unit is None else unit
    set_threads(p.threads)
    spec, config = input_spec(p), model_config("lstm", p, 384)
    torch.manual_seed(0)
    model = ckpt.build_model("lstm", config)
    roller = Roller(model, spec, p.rewards, SentenceEncoder(spec.encoder, spec.max_sentence_tokens))
    eps = episode_list(locate(root), "train")
    args = (str(root), WorldParams(), TrackParams(), True, None, "lstm", config, spec, p.rewards,
            rollout_threads(backend.name, workers, p.threads))
    t0 = time.perf_counter()
    t1, roll_s, n_steps, roll_cpu = t0, 0.0, 0, 0.0
    meter = CpuMeter()
    with backend.open(RolloutWorker, args, workers, reuse=True) as results:
        for r in range(rounds + 1):
            r0, c0 = time.perf_counter(), meter.total()
            jobs = [(*eps[(r * envs + i) % len(eps)], episode_seed(0, r, i)) for i in range(envs)]
            units = (rollout_units(jobs, unit, steps) if unit else  # train-agent's, or one share per worker:
                     [(c, [jobs[n] for n in share], steps) for c, share in enumerate(np.array_split(np.arange(envs), workers))])
            back = dict((u[0], t) for u, t in results(units, (r, model.state_dict())))
            trajs = [t for c in sorted(back) for t in back[c]]
            r1, c1 = time.perf_counter(), meter.total()
            model.eval()
            logp, ent, val, rew, valid, boot = roller.replay(trajs)
            model.train()
            loss, _ = a2c_loss(logp, ent, val, discounted_returns(rew, val.detach(), valid, boot, 0.9), valid,
                               0.5, 0.01)
            model.zero_grad()
            loss.backward()
            if r == 0:
                t1 = time.perf_counter()
                continue
            roll_s += r1 - r0
            roll_cpu += c1 - c0
            n_steps += sum(len(t.actions) for t in trajs)
        t2 = time.perf_counter()
    meter.close()
    return {"start": t1 - t0, "work": t2 - t1, "steps": n_steps, "roll_steps_s": n_steps / roll_s,
            "steps_s": n_steps / (t2 - t1), "cpu_per": 1000 * roll_cpu / max(n_steps, 1), "cores": roll_cpu / roll_s}


def compare(trial: dict, key: str, unit: str, cpu: str = "") -> bool:
    """The side-by-side table of the median of ``trial[(backend, workers)][i][key]`` over the trials,
    with the bars' verdicts; ``cpu`` names the unit the trials' CPU seconds are per (none: not shown)."""
    import statistics

    res = {c: {k: statistics.median(r[k] for r in rs) for k in (key, "start")} for c, rs in trial.items()}
    n = len(next(iter(trial.values())))
    ok = True
    print(f"\n{'':8s} {'1 worker':>12s} {'2 workers':>12s} {'ratio':>7s}   ({unit}, median of {n}; bar: ratio >= {SPEEDUP_BAR}x)")
    for name in ("local", "ray"):
        a, b = res[(name, 1)][key], res[(name, 2)][key]
        met = b / a >= SPEEDUP_BAR
        ok &= met
        spread = "; ".join(f"{w}: {min(r[key] for r in trial[(name, w)]):.2f}-{max(r[key] for r in trial[(name, w)]):.2f}"
                           for w in (1, 2))
        print(f"{name:8s} {a:12.2f} {b:12.2f} {b / a:6.2f}x   {'met' if met else 'NOT met'}   (range {spread})")
        if cpu:
            c = {w: statistics.median(r["cpu_per"] for r in trial[(name, w)]) for w in (1, 2)}
            busy = {w: statistics.median(r["cores"] for r in trial[(name, w)]) for w in (1, 2)}
            print(f"{'':8s} CPU per {cpu}: {c[1]:.3f} / {c[2]:.3f} s ({c[2] / c[1]:.2f}x with 2 workers); "
                  f"cores busy {busy[1]:.2f} / {busy[2]:.2f}")
    for workers in (1, 2):
        over = res[("local", workers)][key] / res[("ray", workers)][key] - 1
        met = over <= OVERHEAD_BAR
        ok &= met
        extra = res[("ray", workers)]["start"] - res[("local", workers)]["start"]
        print(f"Ray's time per unit of work vs local's, {workers} worker(s): {100 * over:+.1f}% (bar within "
              f"{100 * OVERHEAD_BAR:.0f}%) {'met' if met else 'NOT met'}; start-up {extra:+.1f} s")
    return ok


def evaluation_units(args, root: Path) -> tuple:
    """The evaluation half's run spec, its episodes and their units."""
    from stages.agents.params import AgentParams
    from stages.alfred.reader import locate
    from stages.evaluate.params import EvaluateParams
    from stages.evaluate.runner import RunSpec, episode_list, select
    from stages.track.params import TrackParams

    spec = RunSpec(run="bench", split=args.split, agent=args.agent, tracker=args.tracker, perception="oracle",
                   alfred=str(root), milestones=None, evaluate=EvaluateParams(chunk=args.chunk),
                   track=TrackParams(), agents=AgentParams())
    eps = select(episode_list(locate(root), args.split), args.limit)
    units = [[(i, t, r) for i, (t, r) in enumerate(eps)][k : k + args.chunk] for k in range(0, len(eps), args.chunk)]
    return spec, eps, units


def evaluation(args, root: Path) -> bool:
    """The evaluation half: each backend at 1 and 2 workers on the same units; True if the bars are met."""
    _, eps, units = evaluation_units(args, root)
    print(f"{len(eps)} episodes of {root} split {args.split} ({args.agent}, tracker {args.tracker}, oracle), "
          f"{len(units)} units of {args.chunk}; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    def report(name, workers, r, load):
        print(f"  {name:5s} {workers} worker(s): start-up {r['start']:5.1f} s, then {r['episodes']} episodes in "
              f"{r['work']:5.1f} s: {r['eps_s']:5.2f} episodes/s, {r['steps_s']:6.0f} env steps/s, "
              f"{r['cores']:.2f} cores busy (load {load:.2f} -> {os.getloadavg()[0]:.2f})", flush=True)

    res = trials(args.repeat, "evaluate", root, report)
    return compare(res, "eps_s", "episodes/s", "episode")


def one(args) -> int:
    """A single measurement (``--one PART:BACKEND:WORKERS``), printed as a RESULT line of JSON."""
    from stages.backends import LocalBackend, RayBackend

    part, name, workers = args.one.split(":")
    backend = LocalBackend() if name == "local" else RayBackend()
    root = Path(args.alfred)
    if part == "evaluate":
        spec, _, units = evaluation_units(args, root)
        r = measure(backend, int(workers), spec, units)
    else:
        r = measure_a2c(backend, int(workers), root, args.rounds, args.envs, args.rollout_steps, args.unit,
                        args.threads)
    print("RESULT " + json.dumps(r), flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alfred", default=None, help="an ALFRED root (default: generate the tests' world in /tmp)")
    ap.add_argument("--split", default="train")
    ap.add_argument("--train-tasks", type=int, default=WORLD["n_train"],
                    help="train tasks of the generated world (3 annotations each)")
    ap.add_argument("--agent", default="perturbed")
    ap.add_argument("--tracker", default="gt")
    ap.add_argument("--chunk", type=int, default=2)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--part", choices=("evaluate", "a2c", "both"), default="both")
    ap.add_argument("--repeat", type=int, default=3, help="measurements of each configuration (the median is compared)")
    ap.add_argument("--rounds", type=int, default=8, help="A2C rounds measured (after one of start-up)")
    ap.add_argument("--envs", type=int, default=8, help="A2C episodes per round")
    ap.add_argument("--rollout-steps", type=int, default=80)
    ap.add_argument("--threads", type=int, default=0,
                    help="the learner's torch threads, and a 1-worker local backend's (default: train_agent.threads)")
    ap.add_argument("--unit", type=int, default=None,
                    help="A2C episodes per unit of work (default: train_agent.a2c.unit_episodes; 0: one share per worker)")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)  # PART:BACKEND:WORKERS, one measurement
    args = ap.parse_args()
    if args.one:
        return one(args)

    root = world(args.alfred, args.train_tasks)
    ok = True
    if args.part in ("evaluate", "both"):
        ok &= evaluation(args, root)
    if args.part in ("a2c", "both"):
        print(f"A2C rollouts of {root} split train (untrained LSTM-L, tracking on): {args.rounds} rounds of "
              f"{args.envs} episodes, up to {args.rollout_steps} steps each; {os.cpu_count()} cores, load "
              f"average {os.getloadavg()[0]:.2f} at start")
        def report(name, workers, r, load):
            print(f"  {name:5s} {workers} worker(s): start-up {r['start']:5.1f} s, then {r['steps']} env steps in "
                  f"{r['work']:5.1f} s: {r['roll_steps_s']:6.1f} env steps/s rolling out, {r['steps_s']:6.1f} "
                  f"with the learner's replay and backward; {r['cores']:.2f} cores busy rolling out (load {load:.2f} -> {os.getloadavg()[0]:.2f})",
                  flush=True)

        res = trials(args.repeat, "a2c", root, report)
        print("\nA2C rollouts")
        ok &= compare(res, "roll_steps_s", "env steps/s rolling out", "1,000 env steps")
        print("\nA2C rounds (rollouts + the learner's replay and backward)")
        ok &= compare(res, "steps_s", "env steps/s")
    print(f"load average at the end {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
