"""The prepare stage: an ALFRED json_2.1.0 root (real or generated) -> six Parquet tables.

Tables (schemas below): ``tasks`` (one row per trajectory), ``annotations`` (one per splits-file
entry), ``steps`` (one per step sentence of those annotations), ``subgoals`` (high_pddl),
``actions`` (low_actions) and ``objects`` (initial object poses). All tables are built in memory,
written to a temporary directory and only then moved into ``out_dir``, so a failure leaves the
previous artifacts untouched.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa

from stages.alfred.params import PrepareParams
from stages.alfred.reader import (
    AlfredRoot,
    TrajectoryError,
    load_trajectory,
    locate,
    read_splits,
    split_tasks,
)
from stages.alfred.records import Trajectory
from stages.artifacts import Schema, write_json, write_table
from stages.errors import MtrackError
from stages.progress import track

S, I32, F64, B = pa.string(), pa.int32(), pa.float64(), pa.bool_()
LS = pa.list_(pa.string())

TASKS = Schema("prepare.tasks", 1, {
    "task": S, "task_id": S, "split": S, "task_type": S, "floor_plan": S, "scene_num": I32,
    "object_target": S, "parent_target": S, "toggle_target": S, "mrecep_target": S, "object_sliced": B,
    "n_subgoals": I32, "expert_length": I32, "n_annotations": I32, "path": S,
})
ANNOTATIONS = Schema("prepare.annotations", 1, {
    "task": S, "split": S, "repeat_idx": I32, "task_desc": S, "n_steps": I32,
})
STEPS = Schema("prepare.steps", 1, {
    "task": S, "split": S, "repeat_idx": I32, "high_idx": I32, "sentence": S, "action": S, "args": LS,
    "object_id": S, "receptacle_object_id": S,
})
SUBGOALS = Schema("prepare.subgoals", 1, {
    "task": S, "split": S, "high_idx": I32, "action": S, "args": LS, "planner_action": S,
})
ACTIONS = Schema("prepare.actions", 1, {
    "task": S, "split": S, "step": I32, "high_idx": I32, "action": S, "discrete": S, "object_id": S,
    "receptacle_object_id": S,
})
OBJECTS = Schema("prepare.objects", 1, {
    "task": S, "split": S, "object_name": S, "object_type": S,
    "x": F64, "y": F64, "z": F64, "rx": F64, "ry": F64, "rz": F64,
})
SCHEMAS = {s.name.split(".", 1)[1]: s for s in (TASKS, ANNOTATIONS, STEPS, SUBGOALS, ACTIONS, OBJECTS)}
SUMMARY_SCHEMA = "prepare.summary"


@dataclass
class PrepareResult:
    out_dir: Path
    tables: dict[str, Path]
    counts: dict[str, dict[str, int]]  # split -> table -> rows
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (path, error)
    short_annotations: list[str] = field(default_factory=list)  # "path#repeat_idx"
    unknown_fields: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0


class _Columns:
    """Column-wise accumulators: far less memory than a list of row dicts for ~1M rows."""

    def __init__(self, schema: Schema):
        self.schema = schema
        self.cols: dict[str, list] = {c: [] for c in schema.columns}

    def add(self, **row: object) -> None:
        for c, v in self.cols.items():
            v.append(row[c])

    def __len__(self) -> int:
        return len(next(iter(self.cols.values())))

    def table(self) -> pa.Table:
        return pa.table({c: pa.array(v, type=self.schema.columns[c]) for c, v in self.cols.items()},
                        schema=self.schema.arrow)


def _add_trajectory(traj: Trajectory, acc: dict[str, _Columns], n_ann: int) -> None:
    t, sp = traj.task, traj.split
    p = traj.pddl
    acc["tasks"].add(task=t, task_id=traj.task_id, split=sp, task_type=traj.task_type,
                     floor_plan=traj.scene.floor_plan, scene_num=traj.scene.scene_num,
                     object_target=p.object_target, parent_target=p.parent_target,
                     toggle_target=p.toggle_target, mrecep_target=p.mrecep_target,
                     object_sliced=p.object_sliced, n_subgoals=len(traj.real_subgoals),
                     expert_length=traj.expert_length, n_annotations=n_ann, path=traj.path)
    for sg in traj.subgoals:
        acc["subgoals"].add(task=t, split=sp, high_idx=sg.high_idx, action=sg.action, args=list(sg.args),
                            planner_action=json.dumps(sg.planner_action, sort_keys=True))
    for i, la in enumerate(traj.low_actions):
        acc["actions"].add(task=t, split=sp, step=i, high_idx=la.high_idx, action=la.action,
                           discrete=la.discrete, object_id=la.object_id,
                           receptacle_object_id=la.receptacle_object_id)
    for op in traj.scene.object_poses:
        acc["objects"].add(task=t, split=sp, object_name=op.object_name, object_type=op.object_type,
                           x=op.position[0], y=op.position[1], z=op.position[2],
                           rx=op.rotation[0], ry=op.rotation[1], rz=op.rotation[2])


def run(
    params: PrepareParams,
    alfred_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    splits_file: str | os.PathLike | None = None,
    layouts_dir: str | os.PathLike | None = None,
) -> PrepareResult:
    """Read the splits of an ALFRED root and write the prepare tables into ``out_dir``."""
    t0 = time.perf_counter()
    root: AlfredRoot = locate(alfred_dir, splits_file, layouts_dir)
    out_dir = Path(out_dir)
    entries: dict[str, list[tuple[str, int]]]
    if root.splits_file is not None:
        entries = read_splits(root.splits_file, params.splits)
    else:
        # Without a splits file every annotation of every trajectory on disk is used.
        entries = {}
        for sp in params.splits:
            if not root.split_dir(sp).is_dir():
                raise MtrackError(f"{root.split_dir(sp)}: unknown split '{sp}' (no such directory and no splits file)")
            entries[sp] = [(t, -1) for t in split_tasks(root, sp)]

    acc = {name: _Columns(schema) for name, schema in SCHEMAS.items()}
    result = PrepareResult(out_dir=out_dir, tables={}, counts={})
    unknown: Counter[str] = Counter()
    for sp in params.splits:
        by_task: dict[str, list[int]] = defaultdict(list)
        for task, r in entries[sp]:
            by_task[task].append(r)
        before = {k: len(v) for k, v in acc.items()}
        for task, repeats in track(list(by_task.items()), f"prepare {sp}"):
            path = root.traj_path(sp, task)
            try:
                traj = load_trajectory(path, sp, task)
                if repeats == [-1]:
                    repeats = [a.repeat_idx for a in traj.annotations]
                anns = []
                for r in repeats:
                    if not 0 <= r < len(traj.annotations):
                        raise TrajectoryError(path, f"turk_annotations.anns[{r}]",
                                              f"the splits file asks for repeat_idx {r} but the file has "
                                              f"{len(traj.annotations)} annotations")
                    anns.append(traj.annotations[r])
                n_sub = len(traj.real_subgoals)
                for a in anns:
                    if len(a.high_descs) < n_sub:
                        if params.short_annotations == "error":
                            raise TrajectoryError(path, f"turk_annotations.anns[{a.repeat_idx}].high_descs",
                                                  f"{len(a.high_descs)} step sentences for {n_sub} subgoals")
                        result.short_annotations.append(f"{path}#{a.repeat_idx}")
            except TrajectoryError as exc:
                if not params.skip_invalid:
                    raise
                result.skipped.append((str(path), str(exc)))
                continue
            unknown.update(traj.unknown_fields)
            _add_trajectory(traj, acc, len(anns))
            real = traj.real_subgoals
            for a in anns:
                acc["annotations"].add(task=task, split=sp, repeat_idx=a.repeat_idx, task_desc=a.task_desc,
                                       n_steps=len(a.high_descs))
                for j, sentence in enumerate(a.high_descs):
                    sg = real[j] if j < len(real) else None
                    acc["steps"].add(task=task, split=sp, repeat_idx=a.repeat_idx, high_idx=j, sentence=sentence,
                                     action=sg.action if sg else "", args=list(sg.args) if sg else [],
                                     object_id=sg.object_id if sg else None,
                                     receptacle_object_id=sg.receptacle_object_id if sg else None)
        result.counts[sp] = {k: len(v) - before[k] for k, v in acc.items()}
    result.unknown_fields = dict(unknown)

    # Write everything beside out_dir first; move into place only once every table is written.
    out_dir.mkdir(parents=True, exist_ok=True)
    inputs = [os.fspath(root.json_dir)] + [os.fspath(p) for p in (root.splits_file, root.layouts_dir) if p]
    staging = Path(tempfile.mkdtemp(prefix=".prepare-", dir=out_dir))
    try:
        staged = {name: write_table(a.table(), staging / f"{name}.parquet", a.schema, params, inputs)
                  for name, a in acc.items()}
        result.seconds = time.perf_counter() - t0
        write_json(summary(result), staging / "summary.json", SUMMARY_SCHEMA)
        for name, p in staged.items():
            os.replace(p, out_dir / p.name)
            result.tables[name] = out_dir / p.name
        os.replace(staging / "summary.json", out_dir / "summary.json")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return result


def summary(result: PrepareResult) -> dict:
    return {
        "counts": result.counts,
        "skipped": [{"path": p, "error": e} for p, e in result.skipped],
        "short_annotations": result.short_annotations,
        "unknown_fields": result.unknown_fields,
        "seconds": round(result.seconds, 3),
    }
