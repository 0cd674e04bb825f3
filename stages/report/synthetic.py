"""Synthetic evaluation runs that follow the evaluate contract, with known injected failures.

For the report's benchmark (timing on 1,000 episodes, and a sanity check of the error classifier
before real perturbed-agent runs exist) and for end-to-end tests. A tiny grid world: the agent
walks 0.25 m steps in a walled room between objects; each task alternates GotoLocation and an
interaction, as ALFRED plans do. A failed episode carries exactly one injected failure:

- ``collision``: it walks into the nearest wall and keeps pressing MoveAhead (ALFRED's 10 failures end it);
- ``wrong_object``: at an interaction it touches a similar object beside the target, then carries on;
- ``wander``: on the way to a target it loops back and forth until the step limit;
- ``moved_on_early``: it skips an interaction and heads for the next subtask's target.

Nothing here is a measurement of a real agent; bench/bench_report.py says so when it uses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from stages.actions import is_interaction
from stages.artifacts import write_json, write_table
from stages.evaluate.recorded import unrecorded
from stages.report.inputs import EPISODES, METRICS_SCHEMA, STEPS, Plan
from stages.world.goals import episode_success

INJECTIONS = ("collision", "wrong_object", "wander", "moved_on_early")
_TYPES = ("Apple", "Mug", "Pen", "Knife", "Bowl", "Potato", "Egg", "Tomato")
_SIMILAR = {"Apple": "Tomato", "Mug": "Cup", "Pen": "Pencil", "Knife": "ButterKnife", "Bowl": "Plate",
            "Potato": "Apple", "Egg": "Potato", "Tomato": "Apple"}
_RECEPS = ("CounterTop", "Fridge", "Microwave", "SinkBasin", "Cabinet", "Shelf")
_HEADINGS = {0: (0.0, 1.0), 90: (1.0, 0.0), 180: (0.0, -1.0), 270: (-1.0, 0.0)}


@dataclass
class SyntheticConfig:
    episodes: int = 1000
    fail_rate: float = 0.6  # share of episodes that get one injected failure
    room: float = 6.0  # metres; square room [0, room]^2
    max_steps: int = 200
    max_fails: int = 10
    reach: float = 1.0  # the scripted agent stops this close to a target


class _Episode:
    """One scripted episode being rolled out, recording steps in the contract's columns."""

    def __init__(self, rng: np.random.Generator, cfg: SyntheticConfig, plan: list[tuple[str, str]],
                 objects: dict[str, tuple[float, float]]):
        self.rng, self.cfg, self.plan, self.objects = rng, cfg, plan, objects
        self.x = float(rng.integers(4, int(cfg.room / 0.25) - 4)) * 0.25
        self.z = float(rng.integers(4, int(cfg.room / 0.25) - 4)) * 0.25
        self.rot, self.hor = int(rng.choice([0, 90, 180, 270])), 30
        self.k = 0  # ground-truth current subtask
        self.rows: list[dict] = []
        self.fails = 0

    @property
    def done(self) -> bool:
        return len(self.rows) >= self.cfg.max_steps or self.fails >= self.cfg.max_fails

    def _dist(self, k: int) -> float:
        if k >= len(self.plan):
            return math.nan
        ox, oz = self.objects[self.plan[k][1]]
        return math.hypot(ox - self.x, oz - self.z)

    def _advance(self) -> None:
        # A GotoLocation subtask is done as soon as the agent stands within reach of its target.
        while self.k < len(self.plan) and self.plan[self.k][0] == "GotoLocation" and (
            self._dist(self.k) <= self.cfg.reach + 1e-9
        ):
            self.k += 1

    def step(self, action: str, object_id: str | None = None, ok: bool = True) -> None:
        if self.done:
            return
        self._advance()
        k = self.k
        if action == "MoveAhead":
            dx, dz = _HEADINGS[self.rot]
            nx, nz = self.x + 0.25 * dx, self.z + 0.25 * dz
            ok = 0.0 <= nx <= self.cfg.room and 0.0 <= nz <= self.cfg.room
            if ok:
                self.x, self.z = nx, nz
        elif action == "RotateLeft":
            self.rot = (self.rot - 90) % 360
        elif action == "RotateRight":
            self.rot = (self.rot + 90) % 360
        if not ok:
            self.fails += 1
        if is_interaction(action) and ok and k < len(self.plan):
            # The interaction subtask completes when its own target is touched.
            if self.plan[k][0] != "GotoLocation" and object_id == self.plan[k][1]:
                self.k += 1
        self._advance()
        d = self._dist(self.k)
        # Like stages/evaluate, a row holds the state after its action: the subtask now current.
        self.rows.append({
            "t": len(self.rows), "subtask": min(self.k, len(self.plan) - 1), "action": action, "object_id": object_id, "success": bool(ok),
            "error": "" if ok else "blocked", "rank": 0, "rejected": [], "milestone": "", "verdict": "",
            "agent_x": self.x, "agent_z": self.z, "rotation": self.rot, "horizon": self.hor,
            "target_distance": d, "target_reachable": bool(d <= 1.5 and action != "MoveAhead" or d <= 1.0),
            "next_target_distance": self._dist(self.k + 1),
        })

    def face(self, tx: float, tz: float) -> None:
        dx, dz = tx - self.x, tz - self.z
        want = (90 if dx > 0 else 270) if abs(dx) > abs(dz) else (0 if dz > 0 else 180)
        while self.rot != want and not self.done:
            self.step("RotateRight" if (want - self.rot) % 360 <= 180 else "RotateLeft")

    def walk_to(self, obj: str) -> None:
        tx, tz = self.objects[obj]
        while math.hypot(tx - self.x, tz - self.z) > self.cfg.reach and not self.done:
            self.face(tx, tz)
            self.step("MoveAhead")


def _episode(
    rng: np.random.Generator, cfg: SyntheticConfig, idx: int, injected: str | None
) -> tuple[dict, list[dict], dict[int, frozenset[str]]]:
    kind = rng.choice(["pick_and_place_simple", "pick_heat_then_place_in_recep", "pick_two_obj_and_place"])
    n_pairs = 2 if kind == "pick_and_place_simple" else 3
    objs: dict[str, tuple[float, float]] = {}
    plan: list[tuple[str, str]] = []
    for j in range(n_pairs):
        typ = _TYPES[int(rng.integers(len(_TYPES)))] if j % 2 == 0 else _RECEPS[int(rng.integers(len(_RECEPS)))]
        oid = f"{typ}|{j}|{idx}"
        objs[oid] = (float(rng.uniform(0.3, cfg.room - 0.3)), float(rng.uniform(0.3, cfg.room - 0.3)))
        plan += [("GotoLocation", oid), ("PickupObject" if j % 2 == 0 else "PutObject", oid)]
    ep = _Episode(rng, cfg, plan, objs)
    # Where the failure strikes: an interaction subtask for wrong object / moving on (not the last,
    # so there is a next subtask), a navigation subtask for collision and wandering.
    inter = [k for k in range(len(plan) - 1) if plan[k][0] != "GotoLocation"]
    nav = [k for k in range(len(plan)) if plan[k][0] == "GotoLocation"]
    at = int(rng.choice(inter if injected in ("wrong_object", "moved_on_early") else nav)) if injected else -1
    k = 0
    while k < len(plan) and not ep.done:
        action, target = plan[k]
        if k == at and injected == "collision":
            walls = {0: cfg.room - ep.z, 90: cfg.room - ep.x, 180: ep.z, 270: ep.x}
            rot = min(walls, key=walls.get)
            dx, dz = _HEADINGS[rot]
            ep.face(ep.x + dx, ep.z + dz)
            while not ep.done:
                ep.step("MoveAhead")
            break
        if k == at and injected == "wander":
            # Go a little of the way, turn to face the room's centre, then pace back and forth.
            ep.face(cfg.room / 2, cfg.room / 2)
            loop = ["MoveAhead", "MoveAhead", "RotateRight", "RotateRight"]
            while not ep.done:
                for a in loop:
                    ep.step(a)
            break
        if action == "GotoLocation":
            ep.walk_to(target)
        elif k == at and injected == "wrong_object":
            tx, tz = objs[target]
            typ = target.split("|", 1)[0]
            ep.step(action, f"{_SIMILAR.get(typ, 'Vase')}|x|{idx}")  # touches the look-alike instead
        elif k == at and injected == "moved_on_early":
            pass  # believes the subtask done and goes on
        else:
            ep.face(*objs[target])
            ep.step(action, target)
        k += 1
    if not ep.done:
        ep.step("Stop")
    rows = ep.rows
    gc_total = len([p for p in plan if p[0] != "GotoLocation"])
    gc_met = sum(1 for kk in range(min(ep.k, len(plan))) if plan[kk][0] != "GotoLocation")
    success = episode_success(gc_met, gc_total)
    expert = max(1, int(sum(1 for r in rows if r["action"] != "Stop") * (1.0 if success else 0.7)))
    steps = sum(1 for r in rows if r["action"] != "Stop")
    plw = min(1.0, expert / max(steps, 1))
    episode = {
        "task": f"synthetic/trial_{idx:05d}", "repeat_idx": 0, "task_type": str(kind), "success": bool(success),
        "gc_met": gc_met, "gc_total": gc_total, "expert_length": expert, "steps": steps,
        "failed_actions": ep.fails, "plw_sr": float(success) * plw, "plw_gc": gc_met / gc_total * plw,
        "subtasks_total": len(plan), "subtasks_completed": min(ep.k, len(plan)), "crashed": False, "error": "",
        "injected": [injected] if injected else [],
    }
    targets = {k: frozenset() if a == "GotoLocation" else frozenset({(a, o.split("|", 1)[0])})
               for k, (a, o) in enumerate(plan)}
    return episode, rows, targets


def make_run(out_dir: str | Path, cfg: SyntheticConfig, seed: int = 0, split: str = "valid_unseen",
             agent: str = "perturbed", tracker: str = "none", perception: str = "oracle") -> tuple[Path, Plan]:
    """Write one synthetic run (episodes, steps, metrics) to ``out_dir``; return it and its plan targets."""
    rng = np.random.default_rng(seed)
    run = f"{split}-{agent}-{tracker}-{perception}"
    episodes, steps, plan = [], [], {}
    for i in range(cfg.episodes):
        injected = str(rng.choice(INJECTIONS)) if rng.random() < cfg.fail_rate else None
        ep, rows, plan[f"synthetic/trial_{i:05d}"] = _episode(rng, cfg, i, injected)
        ep.update(run=run, split=split, agent=agent, tracker=tracker, perception=perception)
        episodes.append(ep)
        for r in rows:
            r.update(run=run, task=ep["task"], repeat_idx=0)
        steps += rows
    out = Path(out_dir)
    ep_df = pd.DataFrame(episodes)
    write_table(ep_df, out / "episodes.parquet", EPISODES, params={"synthetic": seed})
    step_df = pd.DataFrame(steps)
    write_table(step_df.assign(**unrecorded(len(step_df))), out / "steps.parquet", STEPS, params={"synthetic": seed})
    sr = float(ep_df["success"].mean())
    gc = float(ep_df["gc_met"].sum() / ep_df["gc_total"].sum())
    w = ep_df["expert_length"].to_numpy(float)
    plwsr = float((ep_df["plw_sr"] * w).sum() / w.sum())
    plwgc = float((ep_df["plw_gc"] * w).sum() / w.sum())
    metrics = {"run": run, "n": len(ep_df)}
    for key, v in (("SR", sr), ("GC", gc), ("PLWSR", plwsr), ("PLWGC", plwgc)):
        half = 1.96 * math.sqrt(max(v * (1 - v), 1e-9) / len(ep_df))
        metrics[key] = {"value": v, "lo": max(0.0, v - half), "hi": min(1.0, v + half)}
    write_json(metrics, out / "metrics.json", METRICS_SCHEMA)
    return out, plan
