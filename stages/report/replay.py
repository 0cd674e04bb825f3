"""Replaying a recorded evaluation episode in the world, with no agent: the steps table's actions
and masks (stages/evaluate/recorded.py) drive a fresh simulator built as the runner built it.

Every step's outcome (success, the object acted on, the pose after it) and the episode's result
(success, step count) must come out as recorded; the first difference is an error naming the
steps table, the step and the field, never a video of another episode.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from stages.actions import STOP, is_interaction
from stages.artifacts import read_table
from stages.errors import MtrackError
from stages.evaluate.recorded import rle_decode
from stages.evaluate.schemas import EPISODES, STEPS
from stages.world.params import WorldParams

RUN_INFO = "run.json"  # as stages.evaluate.runner.RUN_INFO (not imported: the runner loads torch)
_POSE_TOL = 1e-6


@dataclass
class Episode:
    """One recorded episode: its episodes row, its steps in order and the run's spec."""

    run_dir: Path
    row: dict[str, Any]
    steps: pd.DataFrame
    spec: dict[str, Any]

    @property
    def task(self) -> str:
        return str(self.row["task"])

    @property
    def repeat_idx(self) -> int:
        return int(self.row["repeat_idx"])


@dataclass
class ReplayedStep:
    """The frame an action was taken on (before it), and the recorded row of that action."""

    t: int
    rgb: np.ndarray  # (H, W, 3) uint8
    instance: np.ndarray  # (H, W) int32 indices into object_ids, -1 for background
    object_ids: list[str]
    row: dict[str, Any]
    mask: np.ndarray | None  # the executed interaction's mask
    subtask: int  # the plan's subtask when the action was taken (a row's own is the one after it)


def read_spec(run_dir: Path) -> dict[str, Any]:
    """The run's spec from its run.json (the world settings and the ALFRED root it ran on)."""
    from stages.artifacts import read_json_file

    info = run_dir / RUN_INFO
    if not info.is_file():
        raise MtrackError(f"{info}: no such file (the folder is not an `mtrack evaluate` run's)")
    doc = read_json_file(info)
    if not isinstance(doc, dict) or not isinstance(doc.get("spec"), dict):
        raise MtrackError(f"{info}: field 'spec' is missing: not a run.json written by mtrack evaluate")
    return doc["spec"]


def match_task(run_dir: Path, episodes: pd.DataFrame, task: str, repeat_idx: int | None) -> dict[str, Any]:
    """The episodes row of ``task`` (its full id or a substring of one task's id) and ``repeat_idx``
    (optional when the task has one episode in the run)."""
    tasks = sorted(set(episodes["task"].astype(str)))
    hits = [t for t in tasks if t == task] or [t for t in tasks if task in t]
    where = run_dir / "episodes.parquet"
    if not hits:
        raise MtrackError(f"{where}: no episode of task '{task}' (the run has {len(tasks)} tasks, e.g. {tasks[0]})")
    if len(hits) > 1:
        raise MtrackError(f"{where}: '{task}' matches {len(hits)} tasks ({', '.join(hits[:3])}, ...): give more of it")
    rows = episodes[episodes["task"] == hits[0]]
    if repeat_idx is None:
        if len(rows) > 1:
            reps = ", ".join(str(int(r)) for r in rows["repeat_idx"])
            raise MtrackError(f"{where}: task {hits[0]} has episodes with repeat_idx {reps}: pass --repeat")
        return rows.iloc[0].to_dict()
    pick = rows[rows["repeat_idx"] == repeat_idx]
    if pick.empty:
        reps = ", ".join(str(int(r)) for r in rows["repeat_idx"])
        raise MtrackError(f"{where}: task {hits[0]} has no repeat_idx {repeat_idx} (it has {reps})")
    return pick.iloc[0].to_dict()


def load_episode(run_dir: str | Path, task: str, repeat_idx: int | None = None,
                 episodes: pd.DataFrame | None = None, steps: pd.DataFrame | None = None) -> Episode:
    """One episode of a run folder; ``episodes`` and ``steps`` (its tables, read once by a caller that
    renders many) are read from the folder when not given."""
    run_dir = Path(run_dir)
    if episodes is None:
        episodes = read_table(run_dir / "episodes.parquet", EPISODES)
    row = match_task(run_dir, episodes, task, repeat_idx)
    if steps is None:
        steps = read_table(run_dir / "steps.parquet", STEPS)
    mine = steps[(steps["task"] == row["task"]) & (steps["repeat_idx"] == row["repeat_idx"])]
    return Episode(run_dir, row, mine.sort_values("t", kind="stable").reset_index(drop=True), read_spec(run_dir))


def world_params(spec: dict[str, Any]) -> WorldParams:
    names = {f.name for f in fields(WorldParams)}
    return WorldParams(**{k: v for k, v in (spec.get("world") or {}).items() if k in names})


def _diverged(ep: Episode, t: int, field: str, recorded: Any, replayed: Any) -> MtrackError:
    return MtrackError(
        f"{ep.run_dir / 'steps.parquet'}: field '{field}' of {ep.task} repeat {ep.repeat_idx} step {t} is "
        f"{recorded!r}, the replay gives {replayed!r}: the world no longer replays this run (re-run `mtrack evaluate "
        "--fresh` with this mtrack)"
    )


def replay(ep: Episode, alfred: str | Path | None = None) -> Iterator[ReplayedStep]:
    """Yield each step's frame as the agent saw it, checking every outcome against the recording;
    after the last step, the episode's success and step count are checked too."""
    from stages.alfred.reader import load_trajectory, locate
    from stages.world import Simulator, load_alfred_scene
    from stages.world.goals import final_score

    if ep.row.get("crashed"):
        raise MtrackError(f"{ep.run_dir / 'episodes.parquet'}: {ep.task} repeat {ep.repeat_idx} crashed during the "
                          f"evaluation ({str(ep.row.get('error', ''))[:120]}): there is no recorded episode to replay")
    missing = [c for c in ("mask", "fed", "checklist") if c not in ep.steps.columns]
    if missing:
        raise MtrackError(f"{ep.run_dir / 'steps.parquet'}: column '{missing[0]}' is missing (re-run `mtrack evaluate`)")
    root_path = alfred if alfred is not None else ep.spec.get("alfred")
    try:
        root = locate(root_path)
    except MtrackError as exc:
        raise MtrackError(f"{ep.run_dir / RUN_INFO}: field 'spec.alfred' ({root_path}) is not readable here ({exc}); "
                          "pass --alfred") from exc
    split = str(ep.row["split"])
    traj = load_trajectory(root.traj_path(split, ep.task), split, ep.task)
    p = world_params(ep.spec)
    sim = Simulator(load_alfred_scene(traj, root.root), width=p.width, height=p.height, fov=p.fov,
                    max_steps=p.max_steps, max_fails=p.max_fails, visibility_distance=p.visibility_distance)
    shape = (sim.height, sim.width)
    agent_steps = 0
    subtask = 0
    for i, row in enumerate(ep.steps.to_dict("records")):
        t = int(row["t"])
        if t != i:
            raise _diverged(ep, i, "t", t, i)
        if sim.done:
            raise _diverged(ep, t, "t", t, f"the episode over after {i} steps")
        frame = sim.render()
        action = str(row["action"])
        try:
            mask = rle_decode(row["mask"], shape) if is_interaction(action) else None
        except ValueError as exc:
            raise MtrackError(f"{ep.run_dir / 'steps.parquet'}: field 'mask' of step {t}: {exc}") from exc
        yield ReplayedStep(t, frame.rgb, frame.instance, list(frame.object_ids), row, mask, subtask)
        subtask = int(row["subtask"])
        res = sim.step(action, mask=mask)
        if action != STOP:
            agent_steps += 1
        recorded_obj = row["object_id"] if isinstance(row["object_id"], str) and row["object_id"] else None
        for field, want, got in (("success", bool(row["success"]), bool(res.success)),
                                 ("object_id", recorded_obj, res.object_id or None)):
            if want != got:
                raise _diverged(ep, t, field, want, got)
        pose = sim.pose
        for field, got in (("agent_x", pose.x), ("agent_z", pose.z), ("rotation", pose.rotation),
                           ("horizon", pose.horizon)):
            if not math.isclose(float(row[field]), float(got), abs_tol=_POSE_TOL):
                raise _diverged(ep, t, field, row[field], got)
    score = final_score(sim, traj, agent_steps)
    for field, want, got in (("steps", int(ep.row["steps"]), agent_steps),
                             ("success", bool(ep.row["success"]), bool(score.success))):
        if want != got:
            raise MtrackError(
                f"{ep.run_dir / 'episodes.parquet'}: field '{field}' of {ep.task} repeat {ep.repeat_idx} is {want!r}, "
                f"the replay of its steps gives {got!r} (re-run `mtrack evaluate --fresh` with this mtrack)"
            )
