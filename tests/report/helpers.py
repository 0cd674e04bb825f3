"""Hand-built episodes in the evaluate contract's columns, for the report's tests."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from stages.artifacts import write_json, write_table
from stages.evaluate.recorded import unrecorded
from stages.report.fatal import EpisodeSteps
from stages.report.inputs import EPISODES, METRICS_SCHEMA, STEPS


class Walk:
    """Builds one episode's steps: a tiny agent on a 0.25 m grid with a current and a next target."""

    def __init__(self, target=(3.0, 0.0), next_target=(-3.0, 0.0), x=0.0, z=0.0, rotation=90, subtask=0):
        self.x, self.z, self.rot, self.hor = x, z, rotation, 30
        self.target, self.next_target, self.subtask = target, next_target, subtask
        self.rows: list[dict] = []

    def _dist(self, p):
        return math.nan if p is None else math.hypot(p[0] - self.x, p[1] - self.z)

    def act(self, action, ok=True, object_id=None, n=1, subtask=None):
        for _ in range(n):
            if subtask is not None:
                self.subtask = subtask
            if action == "MoveAhead" and ok:
                dx, dz = {0: (0, 1), 90: (1, 0), 180: (0, -1), 270: (-1, 0)}[self.rot]
                self.x, self.z = self.x + 0.25 * dx, self.z + 0.25 * dz
            elif action == "RotateLeft":
                self.rot = (self.rot - 90) % 360
            elif action == "RotateRight":
                self.rot = (self.rot + 90) % 360
            d = self._dist(self.target)
            self.rows.append({
                "t": len(self.rows), "subtask": self.subtask, "action": action, "object_id": object_id,
                "success": ok, "agent_x": self.x, "agent_z": self.z, "rotation": self.rot, "horizon": self.hor,
                "target_distance": d, "target_reachable": bool(d <= 1.5),
                "next_target_distance": self._dist(self.next_target),
            })
        return self

    def frame(self, task="t/1", repeat_idx=0) -> pd.DataFrame:
        df = pd.DataFrame(self.rows)
        df["task"], df["repeat_idx"] = task, repeat_idx
        return df

    def steps(self) -> EpisodeSteps:
        return EpisodeSteps.from_frame(self.frame())


def episode_row(task="t/1", success=False, **kw) -> dict:
    row = {
        "run": "valid_unseen-perturbed-none-oracle", "split": "valid_unseen", "task": task, "repeat_idx": 0,
        "task_type": "pick_and_place_simple", "agent": "perturbed", "tracker": "none", "perception": "oracle",
        "success": success, "gc_met": 1 if success else 0, "gc_total": 1, "expert_length": 10, "steps": 10,
        "failed_actions": 0, "plw_sr": 1.0 if success else 0.0, "plw_gc": 1.0 if success else 0.0,
        "subtasks_total": 4, "subtasks_completed": 4 if success else 1, "crashed": False, "error": "",
        "injected": [],
    }
    row.update(kw)
    return row


def step_frame(walks: dict[str, Walk], run: str) -> pd.DataFrame:
    frames = []
    for task, w in walks.items():
        df = w.frame(task)
        df["run"] = run
        frames.append(df)
    df = pd.concat(frames, ignore_index=True)
    df["error"], df["milestone"], df["verdict"] = "", "", ""
    df["rank"] = 0
    df["rejected"] = [[] for _ in range(len(df))]
    return df.assign(**unrecorded(len(df)))


def write_run(root: Path, episodes: list[dict], walks: dict[str, Walk] | None = None,
              metrics: dict | None = None, spec: dict | None = None) -> Path:
    """data/evaluate/<run>/ from hand-built rows; metrics.json from the rows unless given; run.json
    (fingerprint 'fp-<run>') where ``spec`` is given."""
    run = episodes[0]["run"]
    out = Path(root) / run
    if spec is not None:
        out.mkdir(parents=True, exist_ok=True)
        first = episodes[0]
        full = {"run": run, "split": first["split"], "agent": first["agent"], "tracker": first["tracker"],
                "perception": first["perception"], **spec}
        (out / "run.json").write_text(json.dumps({"fingerprint": f"fp-{run}", "spec": full}))
    ep = pd.DataFrame(episodes)
    write_table(ep, out / "episodes.parquet", EPISODES)
    steps = step_frame(walks, run) if walks else STEPS.arrow.empty_table()
    write_table(steps, out / "steps.parquet", STEPS)
    if metrics is None:
        sr = float(ep["success"].mean())
        gc = float(ep["gc_met"].sum() / ep["gc_total"].sum())
        w = ep["expert_length"].astype(float)
        pl = float((ep["plw_sr"] * w).sum() / w.sum())
        plg = float((ep["plw_gc"] * w).sum() / w.sum())
        metrics = {"run": run, "n": len(ep)}
        for k, v in (("SR", sr), ("GC", gc), ("PLWSR", pl), ("PLWGC", plg)):
            metrics[k] = {"value": v, "lo": max(0.0, v - 0.1), "hi": min(1.0, v + 0.1)}
    write_json(metrics, out / "metrics.json", METRICS_SCHEMA)
    return out
