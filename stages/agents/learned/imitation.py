"""The imitation data: every expert trajectory of a split replayed in the world, one row per
expert step with what the policy would have seen and what the expert did.

Built once per split (``mtrack train-agent`` builds what is missing), so a training epoch renders
nothing. Three tables under ``<out>/<split>/``: ``steps.parquet`` (per step: the view's object
table, the thumbnail, the panorama, the previous action, the expert's action and the row of its
target object), ``annotations.parquet`` (per annotation: sentence ids of the goal and the steps)
and ``sentences.parquet`` (per sentence: its frozen encoder features). A trajectory whose expert
replay does not reach the goal in this world is left out and counted.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa

from stages.actions import is_interaction, is_navigation
from stages.agents.learned.features import ACTION_INDEX, NO_ACTION, STOP, object_classes, target_row
from stages.agents.learned.observe import oracle_perceive, oracle_seen, panorama, step_input
from stages.agents.learned.params import ImitationParams
from stages.agents.scripted import shortest_path
from stages.artifacts import Schema, read_arrow, read_metadata, read_table, write_json, write_table
from stages.errors import MtrackError
from stages.progress import track
from stages.threads import set_threads
from stages.workers import deferred, pool_initializer
from stages.world.params import WorldParams

STEPS = Schema("agents.imitation_steps", 1, {
    "task": pa.string(), "t": pa.int32(), "subgoal": pa.int32(), "action": pa.int16(), "target": pa.int16(),
    "prev_action": pa.int16(), "prev_success": pa.bool_(), "classes": pa.binary(), "objects": pa.binary(),
    "frame": pa.binary(), "side_classes": pa.binary(), "side_objects": pa.binary(),
})
ANNOTATIONS = Schema("agents.imitation_annotations", 1, {
    "task": pa.string(), "repeat_idx": pa.int32(), "sentences": pa.list_(pa.int32()),
})
SENTENCES = Schema("agents.imitation_sentences", 1, {
    "id": pa.int32(), "text": pa.string(), "tokens": pa.int32(), "features": pa.binary(),
})
SUMMARY = "agents.imitation_summary"
# The random moves of a detour (no looking up or down: the way back is then rotations and moves).
DETOUR_ACTIONS = ("MoveAhead", "RotateLeft", "RotateRight")


def world_id(root, split: str) -> str:
    """What identifies the world a split's data came from: its trajectories' task names and files."""
    from stages.alfred.reader import split_tasks

    h = hashlib.sha256(split.encode())
    for task in split_tasks(root, split):
        h.update(task.encode())
        h.update(str(root.traj_path(split, task).stat().st_size).encode())
    return h.hexdigest()[:16]


def _target_id(sim, action) -> str | None:
    oid = action.receptacle_object_id if action.action == "PutObject" and action.receptacle_object_id else action.object_id
    if not oid:
        return None
    oid = sim.scene.resolve(oid)
    return oid if oid in sim.scene.objects else None


def record_trajectory(traj, alfred_root, params: ImitationParams, world: WorldParams,
                      class_index: dict[str, int]) -> tuple[list[dict[str, Any]], str]:
    """Replay ``traj`` and record one row per expert step plus the closing Stop; ([], reason)
    when the replay fails in this world."""
    from stages.world import Simulator, load_alfred_scene
    from stages.world.goals import episode_success, goal_conditions
    from stages.world.replay import expert_mask

    sim = Simulator(load_alfred_scene(traj, alfred_root), width=world.width, height=world.height, fov=world.fov,
                    max_steps=10**6, max_fails=10**6, visibility_distance=world.visibility_distance)
    k_of = {sg.high_idx: k for k, sg in enumerate(traj.real_subgoals)}
    last = max(len(traj.real_subgoals) - 1, 0)
    rng = np.random.default_rng(int.from_bytes(hashlib.sha256(f"{params.seed}|{traj.task}".encode()).digest()[:8]))
    rows: list[dict[str, Any]] = []
    prev, ok = NO_ACTION, True

    def emit(name: str, subgoal: int, a=None) -> None:
        """One row: what the policy sees now, and the expert's action ``name`` from here."""
        dets = oracle_perceive(sim)
        side = panorama(sim, oracle_seen)
        x, table = step_input(sim.render().rgb, dets, side, prev, ok, class_index, params.max_objects,
                              params.side_objects, params.frame_size)
        target = -1
        if a is not None and is_interaction(name):
            oid = _target_id(sim, a)
            target = target_row(table, sim.object_mask(oid) if oid else None, params.min_target_iou)
        rows.append({
            "task": traj.task, "t": len(rows), "subgoal": subgoal, "action": ACTION_INDEX[name], "target": target,
            "prev_action": x.prev_action, "prev_success": x.prev_success,
            "classes": x.classes.astype(np.int16).tobytes(), "objects": x.objects.astype(np.float16).tobytes(),
            "frame": x.frame.tobytes(), "side_classes": x.side_classes.astype(np.int16).tobytes(),
            "side_objects": x.side_objects.astype(np.float16).tobytes(),
        })

    for t, a in enumerate([*traj.low_actions, None]):  # None: the closing Stop
        name = "Stop" if a is None else a.action
        if name not in ACTION_INDEX:
            return [], f"unknown action '{name}'"
        subgoal = last if a is None else min(k_of.get(a.high_idx, last), last)
        if a is not None and is_navigation(name) and params.recovery and rng.random() < params.recovery:
            # A detour (DART-style noise): off the expert's path by a few random moves, then the
            # shortest way back, labelled with the expert's actions; a blocked move teaches turning.
            emit(name, subgoal, a)
            home = sim.pose.key()
            for _ in range(int(rng.integers(1, params.recovery_max + 1))):
                noise = DETOUR_ACTIONS[int(rng.integers(len(DETOUR_ACTIONS)))]
                res = sim.step(noise)
                prev, ok = ACTION_INDEX[noise], bool(res.success)
            back = shortest_path(sim.pose.key(), home, sim.scene.reachable)
            if sim.pose.key() != home and not back:
                return [], f"step {t}: no way back from a detour"
            for b in back:
                emit(b, subgoal)
                res = sim.step(b)
                prev, ok = ACTION_INDEX[b], bool(res.success)
                if not res.success:
                    return [], f"step {t}: detour's way back failed ({res.error})"
        emit(name, subgoal, a)
        if a is None:
            break
        if is_interaction(name):
            mask, err = expert_mask(sim, a)
            if mask is None:
                return [], f"step {t}: {err}"
            res = sim.step(name, mask=mask)
        else:
            res = sim.step(name)
        prev, ok = ACTION_INDEX[name], bool(res.success)
        if not res.success:
            return [], f"step {t}: {name} failed ({res.error})"
    met, total = goal_conditions(sim, traj.task_type, traj.pddl)
    if not episode_success(met, total):
        return [], f"goal conditions {met}/{total} after the replay"
    return rows, ""


@dataclass(frozen=True)
class _Job:
    alfred: str
    split: str
    params: ImitationParams
    world: WorldParams


_JOB: _Job | None = None


def _init(job: _Job) -> None:
    global _JOB  # one job description per worker process
    set_threads(1)
    _JOB = job


def _record(task: str) -> tuple[str, list[dict[str, Any]], str]:
    from stages.alfred.reader import load_trajectory, locate

    assert _JOB is not None
    root = locate(_JOB.alfred)
    classes = object_classes()
    index = {c: i for i, c in enumerate(classes)}
    try:
        traj = load_trajectory(root.traj_path(_JOB.split, task), _JOB.split, task)
        rows, reason = record_trajectory(traj, root.root, _JOB.params, _JOB.world, index)
    except MtrackError as exc:
        return task, [], str(exc)
    return task, rows, reason


def tasks_for(root, split: str, params: ImitationParams) -> list[str]:
    from stages.alfred.reader import split_tasks

    tasks = list(split_tasks(root, split))
    if params.max_trajectories and params.max_trajectories < len(tasks):
        rng = np.random.default_rng(params.seed)
        tasks = sorted(rng.choice(tasks, params.max_trajectories, replace=False).tolist())
    return tasks


def build(alfred: str, split: str, params: ImitationParams, world: WorldParams, out_dir: str | Path) -> dict:
    """Build ``out_dir/<split>/`` (steps, annotations, sentences, summary.json)."""
    from stages.agents.learned.language import SentenceEncoder
    from stages.alfred.reader import load_trajectory, locate

    root = locate(alfred)
    out = Path(out_dir) / split
    tasks = tasks_for(root, split, params)
    if not tasks:
        raise MtrackError(f"{root.root}: split '{split}' has no trajectories")
    job = _Job(str(alfred), split, params, world)
    results: list[tuple[str, list, str]] = []
    if params.workers == 1:
        _init(job)
        results = [_record(t) for t in track(tasks, f"imitation data {split}")]
    else:
        with mp.get_context("spawn").Pool(min(params.workers, len(tasks)), initializer=pool_initializer,
                                          initargs=deferred(_init, job)) as pool:
            results = list(track(pool.imap(_record, tasks, chunksize=4), f"imitation data {split}", total=len(tasks)))
    rows = [r for _, rs, _ in results for r in rs]
    kept = [t for t, rs, _ in results if rs]
    dropped = {t: why for t, rs, why in results if not rs}
    if not rows:
        raise MtrackError(f"{root.root}: no expert trajectory of split '{split}' replays in this world")
    # Language: every annotation of every kept trajectory, each sentence encoded once.
    enc = SentenceEncoder(params.encoder, params.max_sentence_tokens)
    sentence_id: dict[str, int] = {}
    ann_rows = []
    for task in kept:
        traj = load_trajectory(root.traj_path(split, task), split, task)
        n = len(traj.real_subgoals)
        for ann in traj.annotations:
            texts = [ann.task_desc, *list(ann.high_descs)[:n]]
            texts += [""] * (n + 1 - len(texts))  # a short annotation: its missing steps are empty
            ann_rows.append({"task": task, "repeat_idx": ann.repeat_idx,
                             "sentences": [sentence_id.setdefault(s, len(sentence_id)) for s in texts]})
    texts = list(sentence_id)
    feats = []
    for i in track(range(0, len(texts), 512), f"sentence features {split}"):
        feats += enc.encode(texts[i : i + 512])
    sent_rows = pd.DataFrame({"id": np.arange(len(texts), dtype=np.int32), "text": texts,
                              "tokens": np.array([len(f) for f in feats], np.int32),
                              "features": [f.tobytes() for f in feats]})
    meta = {"imitation": asdict(params), "world": asdict(world), "world_id": world_id(root, split),
            "split": split, "encoder_width": enc.width}
    inputs = [str(root.root)]
    write_table(sent_rows, out / "sentences.parquet", SENTENCES, params=meta, inputs=inputs)
    write_table(pd.DataFrame(ann_rows), out / "annotations.parquet", ANNOTATIONS, params=meta, inputs=inputs)
    write_table(pd.DataFrame(rows, columns=list(STEPS.columns)), out / "steps.parquet", STEPS, params=meta,
                inputs=inputs)
    summary = {"split": split, "trajectories": len(tasks), "kept": len(kept), "dropped": len(dropped),
               "steps": len(rows), "annotations": len(ann_rows), "sentences": len(texts),
               "dropped_reasons": dict(list(dropped.items())[:50]), "world_id": meta["world_id"]}
    write_json(summary, out / "summary.json", SUMMARY)
    return summary


def check(out_dir: str | Path, split: str, alfred: str, params: ImitationParams) -> Path | None:
    """The split's data folder if it exists and matches (same schema, world and settings), None
    if absent; data from another world or with other settings is an error naming the file."""
    from stages.alfred.reader import locate

    d = Path(out_dir) / split
    f = d / "steps.parquet"
    if not f.exists() or not (d / "summary.json").exists():
        return None
    for name, schema in (("steps.parquet", STEPS), ("annotations.parquet", ANNOTATIONS),
                         ("sentences.parquet", SENTENCES)):
        read_arrow(d / name, schema, columns=[next(iter(schema.columns))])  # schema and version
    meta = read_metadata(f)["params"]
    want = world_id(locate(alfred), split)
    if meta.get("world_id") != want:
        raise MtrackError(f"{f}: field 'world_id' is {meta.get('world_id')}, the world at {alfred} gives {want}: "
                          f"imitation data of another world (delete {d} or pass another --data)")
    def settings(d: dict) -> dict:
        return {k: v for k, v in d.items() if k != "workers"}  # workers do not change the data

    if settings(meta.get("imitation") or {}) != settings(json.loads(json.dumps(asdict(params)))):
        raise MtrackError(f"{f}: field 'imitation' differs from params train_agent.imitation "
                          f"(rebuild with --rebuild-data)")
    return d


def load(d: Path) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    return (read_table(d / "steps.parquet", STEPS), read_table(d / "annotations.parquet", ANNOTATIONS),
            read_table(d / "sentences.parquet", SENTENCES))


__all__ = ["ANNOTATIONS", "SENTENCES", "STEPS", "STOP", "build", "check", "load", "record_trajectory"]
