"""Benchmark: renderer frames/s and world env steps/s at 300x300 RGB + instance + depth, one process.

Bars (issue 3): >= 300 env steps/s (goal 1,000); AI2-THOR gives 13-22/s, so the ratio to 22/s is
printed. Scenes are real ALFRED floor plans (world-core's reconstruction of ../shared/alfred)
rendered along their expert trajectories; where that copy is absent, a synthetic kitchen of ~60
boxes is used. Times are wall-clock on this machine, which may be shared: figures are pessimistic.

    .venv/bin/python bench/bench_render.py [--split valid_seen] [--trajectories 20] [--png DIR]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ALFRED = Path(os.environ.get("MTRACK_ALFRED", REPO.parent / "shared" / "alfred"))
THOR_STEPS_PER_S = 22.0


def synthetic_kitchen():
    """~60 boxes: counters, cabinets, appliances, a table and small objects, along the walls."""
    from stages.world.scene import AgentPose, Scene, WorldObject

    objs: list[WorldObject] = []

    def add(t, c, s, **kw):
        objs.append(WorldObject(f"{t}|{len(objs)}", t, np.array(c, float), np.array(s, float),
                                appearance=len(objs), **kw))

    for i in range(6):  # counters and cabinets along z = 2.2 and x = -2.2
        add("CounterTop", (-1.5 + i * 0.6, 0.45, 2.2), (0.6, 0.9, 0.6), static=True)
        add("Cabinet", (-1.5 + i * 0.6, 1.9, 2.35), (0.55, 0.7, 0.3), static=True, openable=True)
        add("Drawer", (-2.2, 0.7, -1.5 + i * 0.6), (0.5, 0.2, 0.55), static=True, openable=True)
        add("CounterTop", (-2.2, 0.45, -1.5 + i * 0.6), (0.6, 0.9, 0.6), static=True)
    add("Fridge", (2.2, 0.9, 1.8), (0.8, 1.8, 0.8), static=True, openable=True)
    add("Microwave", (0.3, 1.1, 2.2), (0.5, 0.3, 0.4), static=True, openable=True)
    add("SinkBasin", (-0.6, 0.85, 2.2), (0.6, 0.15, 0.45), static=True)
    add("StoveBurner", (0.9, 0.92, 2.2), (0.25, 0.04, 0.25), static=True, is_on=True)
    add("DiningTable", (0.5, 0.38, -0.5), (1.2, 0.76, 0.8), static=True)
    add("GarbageCan", (2.2, 0.2, -1.8), (0.35, 0.4, 0.35), static=True)
    small = ["Apple", "Mug", "Bowl", "Bread", "Tomato", "Knife", "Egg", "Potato", "Cup", "Plate",
             "Pan", "Pot", "SoapBottle", "Spatula", "Lettuce", "SaltShaker", "Fork", "Spoon"]
    for i, t in enumerate(small):
        x = -1.6 + (i % 9) * 0.35
        add(t, (x, 0.96, 2.1) if i < 9 else (0.0 + (i % 9) * 0.12, 0.82, -0.5 + 0.1 * (i % 3)),
            (0.1, 0.12, 0.1))
    reachable = {(x, z) for x in range(-6, 7) for z in range(-6, 6)}
    scene = Scene("FloorPlanBench", reachable, {o.object_id: o for o in objs}, (-2.6, 2.6, -2.6, 2.6))
    poses = [AgentPose(x * 0.25, z * 0.25, rot, hor) for x in range(-5, 6, 2) for z in range(-5, 5, 2)
             for rot in (0, 90, 180, 270) for hor in (0, 30, 60)]
    return scene, poses


def alfred_runs(split: str, n: int):
    """n trajectories of a split spread evenly, with their scenes."""
    from stages.alfred import iter_split, locate
    from stages.world import load_alfred_scene

    trajs = list(iter_split(locate(ALFRED), split))
    step = max(1, len(trajs) // n)
    picked = trajs[::step][:n]
    return [(t, load_alfred_scene(t, ALFRED)) for t in picked]


def bench_render_only(renderer, cases) -> tuple[float, float, float, int]:
    """(wall frames/s, CPU-time frames/s, median wall ms per frame, frames) over each case's poses."""
    times = []
    cpu0 = time.process_time()
    for scene, poses in cases:
        for p in poses:
            t0 = time.perf_counter()
            renderer.render(scene, p)
            times.append(time.perf_counter() - t0)
    cpu = time.process_time() - cpu0
    return len(times) / sum(times), len(times) / cpu, 1e3 * statistics.median(times), len(times)


def load_note() -> str:
    """The 1-minute load average against the core count: figures under load are pessimistic."""
    load = os.getloadavg()[0]
    return f"load average {load:.1f} on {os.cpu_count()} cores" + (" (shared: wall figures pessimistic)" if load > 1.5 else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="valid_seen")
    ap.add_argument("--trajectories", type=int, default=20)
    ap.add_argument("--png", type=Path, default=None, help="write a few frames (RGB | overlay | depth) here")
    args = ap.parse_args(argv)

    from stages.world.render import Renderer, overlay

    renderer = Renderer(width=300, height=300, fov=60.0)
    warm, _ = synthetic_kitchen()
    renderer.render(warm, warm.start or next(iter(synthetic_kitchen()[1])))  # JIT warm-up

    print(load_note())
    scene, poses = synthetic_kitchen()
    fps, cpu_fps, med, n = bench_render_only(renderer, [(scene, poses)])
    print(f"render, synthetic kitchen ({len(scene.objects)} boxes): {fps:.0f} frames/s wall, {cpu_fps:.0f} CPU-time, "
          f"over {n} frames (median {med:.2f} ms), {fps / THOR_STEPS_PER_S:.0f}x AI2-THOR's 22/s")

    status = 0
    if (ALFRED / "json_2.1.0").is_dir():
        from stages.world import Simulator
        from stages.world.replay import replay_trajectory

        runs = alfred_runs(args.split, args.trajectories)
        # Poses along each expert trajectory (replayed once to collect them).
        cases = []
        for traj, sc in runs:
            seen = []
            replay_trajectory(traj, ALFRED, sim=Simulator(sc, renderer=renderer),
                              on_step=lambda sim, t, a, res, seen=seen: seen.append(
                                  type(sim.pose)(sim.pose.x, sim.pose.z, sim.pose.rotation, sim.pose.horizon, sim.pose.y)))
            cases.append((sc, seen))
        n_obj = statistics.mean(len(sc.objects) for sc, _ in cases)
        fps, cpu_fps, med, n = bench_render_only(renderer, cases)
        print(f"render, {len(cases)} ALFRED {args.split} scenes (mean {n_obj:.0f} objects) along expert "
              f"trajectories: {fps:.0f} frames/s wall, {cpu_fps:.0f} CPU-time, over {n} frames (median {med:.2f} ms), "
              f"{fps / THOR_STEPS_PER_S:.0f}x AI2-THOR's 22/s")

        # Env steps: the expert replay with a full frame rendered after every step.
        steps = 0
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        for traj, sc in runs:
            sim = Simulator(sc, renderer=renderer)
            replay_trajectory(traj, ALFRED, sim=sim, on_step=lambda sim, t, a, r: sim.render())
            steps += sim.state.steps
        wall = time.perf_counter() - t0
        cpu = time.process_time() - cpu0
        sps = steps / wall
        print(f"world env steps (expert replay, dynamics + 300x300 RGB/instance/depth every step): "
              f"{sps:.0f} steps/s wall, {steps / cpu:.0f} CPU-time, over {steps} steps (bar 300, goal 1000), "
              f"{sps / THOR_STEPS_PER_S:.0f}x AI2-THOR's 22/s; {load_note()}")
        status = 0 if sps >= 300 else 1

        if args.png is not None:
            import matplotlib.image as mpimg

            args.png.mkdir(parents=True, exist_ok=True)
            for sc, seen in cases[:6]:
                for j in (0, len(seen) // 2, len(seen) - 1):
                    f = renderer.render(sc, seen[j])
                    d = (np.clip(f.depth / 5.0, 0, 1)[..., None].repeat(3, 2) * 255).astype(np.uint8)
                    mpimg.imsave(args.png / f"{sc.floor_plan}_{j:03d}.png", np.concatenate([f.rgb, overlay(f), d], 1))
            print(f"frames written to {args.png}")
    else:
        print(f"no ALFRED copy at {ALFRED}: only the synthetic scene was measured")
    return status


if __name__ == "__main__":
    sys.exit(main())
