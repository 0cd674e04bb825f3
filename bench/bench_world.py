"""World speed: env steps per second with 300x300 RGB + instance + depth rendering, one process.

Replays expert trajectories of ../shared/alfred (or --alfred) and renders the frame after every
action (what an agent sees), then prints our figure and its ratio to AI2-THOR's 22 steps/s
(single thread, Xeon + Titan X Pascal; alfred-facts.md). Also: the same without rendering (the
rules alone) and scene reconstruction time per trajectory (cached per floor plan).

    .venv/bin/python bench/bench_world.py [--alfred ../shared/alfred] [--split valid_seen] [--n 20]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

AI2THOR_STEPS_PER_S = 22.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--alfred", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "alfred"))
    ap.add_argument("--split", default="valid_seen")
    ap.add_argument("--n", type=int, default=20, help="trajectories")
    ap.add_argument("--size", type=int, default=300)
    args = ap.parse_args()
    os.environ.setdefault("MTRACK_PROGRESS", "0")

    from stages.alfred import iter_split, locate
    from stages.world import Simulator, load_alfred_scene
    from stages.world.replay import expert_mask

    root = locate(args.alfred)
    trajs = [t for _, t in zip(range(args.n), iter_split(root, args.split), strict=False)]

    t0 = time.perf_counter()
    scenes = [load_alfred_scene(t, root.root) for t in trajs]
    t_scene = time.perf_counter() - t0
    t0 = time.perf_counter()
    for t in trajs:
        load_alfred_scene(t, root.root)
    t_scene_cached = time.perf_counter() - t0

    # Warm-up: the renderer's kernels compile (or load from numba's cache) on first use.
    warm = Simulator(scenes[0], width=args.size, height=args.size)
    warm.render()

    def run(render: bool) -> tuple[int, float, float]:
        steps, elapsed, cpu = 0, 0.0, 0.0
        for traj, scene in zip(trajs, scenes, strict=True):
            sim = Simulator(scene, width=args.size, height=args.size, renderer=warm.renderer)
            sim.render()
            t0, c0 = time.perf_counter(), time.process_time()
            for a in traj.low_actions:
                if a.object_id is None:
                    sim.step(a.action)
                else:
                    m, _ = expert_mask(sim, a)
                    sim.step(a.action, mask=m) if m is not None else None
                if render:
                    f = sim.render()  # RGB + instance + depth
                    assert f.rgb.shape == (args.size, args.size, 3) and f.depth.shape == f.instance.shape
                steps += 1
            elapsed += time.perf_counter() - t0
            cpu += time.process_time() - c0
        return steps, elapsed, cpu

    steps, el, cpu = run(render=True)
    rate, cpu_rate = steps / el, steps / cpu
    print(f"trajectories: {len(trajs)} ({args.split}), env steps: {steps}, frame {args.size}x{args.size}")
    print(f"env steps/s with RGB+instance+depth rendering: {rate:.0f} wall-clock "
          f"(x{rate / AI2THOR_STEPS_PER_S:.1f} AI2-THOR's {AI2THOR_STEPS_PER_S:.0f}/s; bar 300/s, goal 1000/s)")
    print(f"  per CPU-second of this process: {cpu_rate:.0f} (x{cpu_rate / AI2THOR_STEPS_PER_S:.1f}); "
          "what one free core gives")
    # Without rendering, interactions still render to resolve their masks; navigation does not.
    steps2, el2, cpu2 = run(render=False)
    print(f"env steps/s, frames only where an interaction needs one: {steps2 / el2:.0f} wall, {steps2 / cpu2:.0f} per CPU-s")
    print(f"scene reconstruction: {1000 * t_scene / len(trajs):.1f} ms/trajectory first time "
          f"(floor plans indexed), {1000 * t_scene_cached / len(trajs):.1f} ms cached")
    print("note: measured on a shared 2-core machine while others run; figures are pessimistic")


if __name__ == "__main__":
    main()
