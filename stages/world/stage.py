"""The world's pipeline stages: expert replay, frame rendering for the detector, and PNG strips.

Artifacts (docs/architecture.md):
  data/world/replay_<split>.parquet (world.replay/v1) and replay_<split>.json (summary);
  data/world/render/<split>/shard_NNNNN.npz + index.parquet (world.frames/v1).

Shard format (read by stages.detect.shards.ShardFrames): an ``np.savez_compressed`` file with
  rgb      (N, H, W, 3) uint8
  instance (N, H, W) int16: per-frame index into that frame's ``object_ids``, -1 = no object
  depth    (N, H, W) float16: z-depth in metres
  meta     a JSON string: a list of N records {key: "<task>/<t>", task, t, object_ids,
           object_types, reachable (bool, within 1.5 m), distance (m), boxes ([x0, y0, x1, y1],
           x1/y1 exclusive), pixels}.
The index has one row per (frame, visible object) with the same facts plus shard and frame
numbers, so a reader can pick frames without opening shards.
"""

from __future__ import annotations

import collections
import io
import json
import os
import random
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from stages.alfred.reader import iter_split, load_trajectory, locate, split_tasks
from stages.alfred.records import Trajectory
from stages.artifacts import Schema, atomic_dir, atomic_path, plain_name, read_table, write_json, write_table
from stages.errors import MtrackError
from stages.progress import track
from stages.world.params import WorldParams
from stages.world.reconstruct import load_alfred_scene
from stages.world.replay import ReplayResult, replay_trajectory
from stages.world.sim import Simulator

REPLAY_SCHEMA = Schema("world.replay", 1, {
    "task": pa.string(), "split": pa.string(), "task_type": pa.string(), "floor_plan": pa.string(),
    "success": pa.bool_(), "n_actions": pa.int32(), "failed_actions": pa.int32(),
    "first_fail_step": pa.int32(), "first_fail_action": pa.string(), "reason": pa.string(),
    "gc_met": pa.int32(), "gc_total": pa.int32(), "warnings": pa.int32(),
})

FRAMES_SCHEMA = Schema("world.frames", 1, {
    "split": pa.string(), "shard": pa.string(), "frame": pa.int32(), "key": pa.string(), "task": pa.string(),
    "t": pa.int32(), "object_index": pa.int32(), "object_id": pa.string(), "object_type": pa.string(),
    "x0": pa.int32(), "y0": pa.int32(), "x1": pa.int32(), "y1": pa.int32(), "pixels": pa.int32(),
    "distance": pa.float64(), "reachable": pa.bool_(),
})

_INT_COLS = ("n_actions", "failed_actions", "first_fail_step", "gc_met", "gc_total", "warnings")


def _sim_kwargs(p: WorldParams) -> dict:
    return dict(width=p.width, height=p.height, fov=p.fov, max_steps=p.max_steps, max_fails=p.max_fails,
                visibility_distance=p.visibility_distance)


def _select(tasks: list[str], p: WorldParams) -> list[str]:
    if p.max_trajectories and len(tasks) > p.max_trajectories:
        rng = random.Random(p.seed)
        keep = set(rng.sample(range(len(tasks)), p.max_trajectories))
        return [t for i, t in enumerate(tasks) if i in keep]
    return tasks


# --- replay -------------------------------------------------------------------------------

def run_replay(params: WorldParams, alfred_root: str | os.PathLike, split: str, out_dir: str | os.PathLike,
               limit: int = 0) -> tuple[Path, dict]:
    """Replay every expert trajectory of ``split``; write the table and its summary. Resumes from
    ``replay_<split>.partial.parquet`` when an earlier run was interrupted."""
    plain_name(split, "--split")  # it names the output files
    if limit < 0:
        raise MtrackError(f"--limit: must be 0 (all) or more, got {limit}")
    root = locate(alfred_root)
    out_dir = Path(out_dir)
    tasks = _select(split_tasks(root, split), params)
    if limit:
        tasks = tasks[:limit]
    # A leave-one-out replay has files of its own, so that it never mixes with the plain one.
    stem = f"replay_{split}" + ("" if params.replay_own_sight_lines else "_leave_one_out")
    partial = out_dir / f".{stem}.partial.parquet"
    rows: list[dict] = []
    if partial.exists():
        rows = read_table(partial, REPLAY_SCHEMA).to_dict("records")
    done = {r["task"] for r in rows}
    todo = [t for t in tasks if t not in done]
    if params.replay_workers > 1 and len(todo) > 1:
        from stages.workers import process_pool

        # Chunks of a few hundred: each worker builds a floor plan's scene once per chunk, and a
        # partial table is saved after every chunk.
        chunks = [todo[k:k + 250] for k in range(0, len(todo), 250)]
        jobs = [(str(root.root), split, c, _sim_kwargs(params), params.replay_own_sight_lines) for c in chunks]
        with process_pool(params.replay_workers) as ex:
            for res in track(ex.map(_replay_chunk, jobs), f"replay {split}", total=len(jobs)):
                rows.extend(res)
                write_table(_frame(rows), partial, REPLAY_SCHEMA, params)
    else:
        for i, task in enumerate(track(todo, f"replay {split}")):
            rows.extend(_replay_chunk((str(root.root), split, [task], _sim_kwargs(params), params.replay_own_sight_lines)))
            if (i + 1) % 250 == 0:
                write_table(_frame(rows), partial, REPLAY_SCHEMA, params)
    df = _frame(rows)
    order = {t: i for i, t in enumerate(tasks)}
    df = df[df["task"].isin(order)].sort_values("task", key=lambda s: s.map(order)).reset_index(drop=True)
    path = write_table(df, out_dir / f"{stem}.parquet", REPLAY_SCHEMA, params, inputs=[root.json_dir / split])
    summary = replay_summary(df)
    write_json({"split": split, "own_sight_lines": params.replay_own_sight_lines, **summary},
               out_dir / f"{stem}.json", "world.replay_summary")
    if partial.exists():
        partial.unlink()
    return path, summary


def _replay_chunk(job: tuple[str, str, list[str], dict, bool]) -> list[dict]:
    """Replay a list of tasks of one split (a worker's unit; results do not depend on the split-up)."""
    root_dir, split, tasks, kwargs, own = job
    root = locate(root_dir)
    return [asdict(replay_trajectory(load_trajectory(root.traj_path(split, t), split, t), root.root,
                                     own_sight_lines=own, **kwargs))
            for t in tasks]


def _frame(rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=list(REPLAY_SCHEMA.columns))
    for c in _INT_COLS:
        df[c] = df[c].astype("int32")
    return df


def failure_kind(reason: str) -> str:
    """A failure reason with object ids and figures taken out, for counting."""
    import re

    k = re.sub(r"'[^']*'", "<obj>", reason)
    return re.sub(r"\d+(\.\d+)?", "N", k)


def replay_summary(df: pd.DataFrame) -> dict:
    n = len(df)
    fails = df[~df["success"]]
    kinds = collections.Counter(
        f"{a}: {failure_kind(r)}" if a else failure_kind(r) for a, r in zip(fails["first_fail_action"], fails["reason"], strict=True)
    )
    by_type = {t: {"n": int(len(g)), "success_rate": float(g["success"].mean())} for t, g in df.groupby("task_type")}
    return {
        "n": n, "successes": int(df["success"].sum()), "success_rate": float(df["success"].mean()) if n else 0.0,
        "top_failures": [{"reason": k, "count": v} for k, v in kinds.most_common(10)],
        "by_task_type": by_type,
    }


# --- frames for the detector ----------------------------------------------------------------

def _frame_record(sim: Simulator, key: str, task: str, t: int) -> tuple[dict, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    f = sim.render()
    vis = sim.visible_objects()
    rec = {
        "key": key, "task": task, "t": t,
        "object_ids": [v.object_id for v in vis],
        "object_types": [v.object_type for v in vis],
        "reachable": [bool(v.reachable) for v in vis],
        "distance": [round(float(v.distance), 4) for v in vis],
        "boxes": [list(v.bbox) for v in vis],
        "pixels": [int(v.pixels) for v in vis],
    }
    return rec, (f.rgb.copy(), f.instance.astype(np.int16), f.depth.astype(np.float16))


def _write_shard(path: Path, recs: list[dict], arrays: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
    buf = io.BytesIO()
    np.savez_compressed(
        buf, rgb=np.stack([a[0] for a in arrays]), instance=np.stack([a[1] for a in arrays]),
        depth=np.stack([a[2] for a in arrays]), meta=np.array(json.dumps(recs)),
    )
    with atomic_path(path, ".npz") as tmp:
        tmp.write_bytes(buf.getvalue())


def run_render(params: WorldParams, alfred_root: str | os.PathLike, split: str, out_dir: str | os.PathLike) -> Path:
    """Render frames along the expert trajectories of ``split`` into shards plus a Parquet index."""
    plain_name(split, "--split")  # it names the output folder
    root = locate(alfred_root)
    tasks = _select(split_tasks(root, split), params)
    # A re-render replaces the whole split (shard numbering depends on params), and only once it is
    # complete: an interrupted or failed render leaves the previous one as it was.
    with atomic_dir(Path(out_dir) / split) as staging:
        _render_into(params, root, split, tasks, staging)
    return Path(out_dir) / split / "index.parquet"


def _render_into(params: WorldParams, root, split: str, tasks: list[str], out: Path) -> Path:
    rows: list[dict] = []
    recs: list[dict] = []
    arrays: list = []
    shard_no = 0

    def flush() -> None:
        nonlocal recs, arrays, shard_no
        if not recs:
            return
        name = f"shard_{shard_no:05d}.npz"
        _write_shard(out / name, recs, arrays)
        for j, rec in enumerate(recs):
            for k, oid in enumerate(rec["object_ids"]):
                x0, y0, x1, y1 = rec["boxes"][k]
                rows.append({"split": split, "shard": name, "frame": j, "key": rec["key"], "task": rec["task"],
                             "t": rec["t"], "object_index": k, "object_id": oid, "object_type": rec["object_types"][k],
                             "x0": x0, "y0": y0, "x1": x1, "y1": y1, "pixels": rec["pixels"][k],
                             "distance": rec["distance"][k], "reachable": rec["reachable"][k]})
        recs, arrays = [], []
        shard_no += 1

    every = max(1, params.render_every)
    for task in track(tasks, f"render {split}"):
        traj = load_trajectory(root.traj_path(split, task), split, task)
        sim = Simulator(load_alfred_scene(traj, root.root), **_sim_kwargs(params))
        from stages.world.replay import expert_mask

        n = len(traj.low_actions)
        for t in range(n + 1):
            # Frame t is the view before action t (the last one after the final action); keep every
            # n-th plus the views the expert interacted in (what the detector must get right).
            a = traj.low_actions[t] if t < n else None
            interact = a is not None and a.object_id is not None
            if t % every == 0 or interact or t == n:
                rec, arr = _frame_record(sim, f"{task}/{t}", task, t)
                recs.append(rec)
                arrays.append(arr)
                if len(recs) >= params.frames_per_shard:
                    flush()
            if a is None:
                break
            if a.object_id is None:
                sim.step(a.action)
            else:
                mask, _ = expert_mask(sim, a)
                if mask is None:
                    sim.state.steps += 1
                    sim.state.failures += 1
                else:
                    sim.step(a.action, mask=mask)
    flush()
    df = pd.DataFrame(rows, columns=list(FRAMES_SCHEMA.columns))
    for c in ("frame", "t", "object_index", "x0", "y0", "x1", "y1", "pixels"):
        df[c] = df[c].astype("int32")
    return write_table(df, out / "index.parquet", FRAMES_SCHEMA, params, inputs=[root.json_dir / split])


# --- a strip for people ---------------------------------------------------------------------

def find_task(root, task: str) -> tuple[str, Trajectory]:
    """The trajectory named ``task`` ("<task dir>/<trial>" or just the task dir) in any split."""
    for split in ("train", "valid_seen", "valid_unseen"):
        d = root.split_dir(split)
        if not d.is_dir():
            continue
        cands = [d / task / "traj_data.json"] if "/" in task else sorted((d / task).glob("*/traj_data.json"))
        for c in cands:
            if c.is_file():
                return split, load_trajectory(c, split)
    raise MtrackError(f"{root.root}: no trajectory '{task}' in train, valid_seen or valid_unseen")


def show(params: WorldParams, alfred_root: str | os.PathLike, task: str, out_path: str | os.PathLike,
         frames: int | None = None) -> Path:
    """A PNG strip of a trajectory: RGB with the segmentation overlaid at evenly spaced steps,
    always including the interaction steps' views (labelled with the action)."""
    if frames is not None and frames < 1:
        raise MtrackError(f"--frames: must be at least 1, got {frames}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stages.world.render import overlay
    from stages.world.replay import expert_mask

    root = locate(alfred_root)
    split, traj = find_task(root, task)
    sim = Simulator(load_alfred_scene(traj, root.root), **_sim_kwargs(params))
    n = len(traj.low_actions)
    k = frames or params.show_frames
    inter = [t for t, a in enumerate(traj.low_actions) if a.object_id]
    wanted = set(inter[: max(k - 2, 1)]) | {0, n}
    for x in np.linspace(0, n, k):
        if len(wanted) >= k:
            break
        wanted.add(int(x))
    shots = []
    for t in range(n + 1):
        if t in wanted:
            label = traj.low_actions[t].discrete if t < n else "end"
            tgt = ""
            if t < n and traj.low_actions[t].object_id:
                a = traj.low_actions[t]
                tgt = (a.receptacle_object_id if a.action == "PutObject" else a.object_id).split("|")[0]
            shots.append((t, f"t={t} {label} {tgt}".strip(), overlay(sim.render())))
        if t == n:
            break
        a = traj.low_actions[t]
        if a.object_id is None:
            sim.step(a.action)
        else:
            m, _ = expert_mask(sim, a)
            if m is not None:
                sim.step(a.action, mask=m)
    cols = len(shots)
    fig, axes = plt.subplots(1, cols, figsize=(2.6 * cols, 3.0), squeeze=False)
    for ax, (_, title, img) in zip(axes[0], shots, strict=True):
        ax.imshow(img)
        ax.set_title(title, fontsize=7)
        ax.axis("off")
    fig.suptitle(f"{traj.task} ({split})", fontsize=8)
    fig.tight_layout()
    out_path = Path(out_path)
    with atomic_path(out_path, ".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return out_path


__all__ = ["FRAMES_SCHEMA", "REPLAY_SCHEMA", "ReplayResult", "find_task", "iter_split", "replay_summary",
           "run_render", "run_replay", "show"]
