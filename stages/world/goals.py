"""Goal conditions of ALFRED's 7 task types and its four metrics, in one place the evaluator reuses.

``goal_conditions`` follows ALFRED's ``env/tasks.py goal_conditions_met`` condition for condition,
including its quirks: objects match a target by substring of their objectId (so "Sink" matches
"Sink|...|SinkBasin"), a sliced target becomes "<Type>Sliced", containment is AI2-THOR's direct
``receptacleObjectIds``, and heated / cooled / cleaned come from the episode's sets (as ALFRED's
``thor_env`` keeps them), not from object temperatures. Metrics follow ``models/eval/eval_task.py``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

from stages.alfred.records import TASK_TYPES, PddlParams

# ALFRED's goal-condition counts per task type, and what a sliced target adds (see goal_total).
GOAL_COUNTS: dict[str, tuple[int, int]] = {
    "pick_and_place_simple": (1, 1),
    "pick_two_obj_and_place": (2, 2),
    "look_at_obj_in_light": (2, 1),
    "pick_clean_then_place_in_recep": (3, 1),
    "pick_heat_then_place_in_recep": (3, 1),
    "pick_cool_then_place_in_recep": (3, 1),
    "pick_and_place_with_movable_recep": (3, 1),
}


class WorldState(Protocol):
    """What goal checking reads from a Simulator."""

    held: str | None

    def receptacle_object_ids(self, object_id: str) -> list[str]: ...
    def is_visible(self, object_id: str) -> bool: ...


def _with(sim, name: str, prop: str) -> list:
    """ALFRED's get_objects_with_name_and_prop: ``name in objectId`` and the property is true."""
    if not name:
        return []
    return [o for o in sim.scene.objects.values() if not o.removed and name in o.object_id and getattr(o, prop)]


def _sliced_target(pddl: PddlParams) -> str:
    return pddl.object_target + ("Sliced" if pddl.object_sliced else "")


def goal_total(task_type: str, pddl: PddlParams) -> int:
    """How many goal conditions the task has: a function of the task alone, known before any step
    (so an episode that crashes still counts as a failure on all of them)."""
    if task_type not in GOAL_COUNTS:
        raise ValueError(f"unknown task type '{task_type}' (known: {', '.join(TASK_TYPES)})")
    base, sliced_extra = GOAL_COUNTS[task_type]
    return base + (sliced_extra if "Sliced" in _sliced_target(pddl) else 0)


def goal_conditions(sim, task_type: str, pddl: PddlParams) -> tuple[int, int]:
    """(met, total) goal conditions of the task in the simulator's current state."""
    ts = goal_total(task_type, pddl)
    obj = _sliced_target(pddl)
    sliced = "Sliced" in obj
    st = sim.state
    s = 0
    pick = _with(sim, obj, "pickupable")
    pick_ids = [p.object_id for p in pick]

    def n_sliced() -> int:
        return len([p for p in pick_ids if "Sliced" in p])

    if task_type == "look_at_obj_in_light":
        if sliced:
            s += n_sliced() >= 1
        if sim.held is not None and sim.held in pick_ids:
            s += 1
        toggles = _with(sim, pddl.toggle_target, "toggleable")
        if any(t.is_on and sim.is_visible(t.object_id) for t in toggles):
            s += 1
        return int(s), ts

    recs = _with(sim, pddl.parent_target, "receptacle")
    contents = {r.object_id: set(sim.receptacle_object_ids(r.object_id)) for r in recs}

    if task_type == "pick_two_obj_and_place":
        if sliced:
            s += min(n_sliced(), 2)
        best = max((sum(1 for p in pick_ids if p in c) for c in contents.values()), default=0)
        return int(s + min(best, 2)), ts

    if sliced:
        s += n_sliced() >= 1

    if task_type == "pick_and_place_simple":
        s += any(p in c for p in pick_ids for c in contents.values())
        return int(s), ts

    if task_type == "pick_and_place_with_movable_recep":
        movables = _with(sim, pddl.mrecep_target, "pickupable")
        mcontents = {m.object_id: set(sim.receptacle_object_ids(m.object_id)) for m in movables}
        pickup_in_place = [p for p in pick_ids for m in movables if p in mcontents[m.object_id]]
        movable_in_place = [m for m in movables for c in contents.values() if m.object_id in c]
        s += len(pickup_in_place) > 0
        s += len(movable_in_place) > 0
        s += any(any(p in mcontents[m.object_id] for p in pick_ids) and m.parent in contents for m in movables)
        return int(s), ts

    done = {"pick_clean_then_place_in_recep": st.cleaned, "pick_heat_then_place_in_recep": st.heated,
            "pick_cool_then_place_in_recep": st.cooled}[task_type]
    in_place = [p for p in pick_ids for c in contents.values() if p in c]
    changed = [p for p in pick_ids if p in done]
    s += len(in_place) > 0
    s += len(changed) > 0
    s += any(p in changed for p in in_place)
    return int(s), ts


def episode_success(met: int, total: int) -> bool:
    """ALFRED's success rule, the one the env, the runner and the report share: every goal condition
    of the task holds when the episode ends, however it ends (Stop, the failure limit or the step
    limit). An episode whose conditions were never counted (``total`` 0: it crashed) did not succeed."""
    return total > 0 and met == total


def final_score(sim, traj, steps: int) -> EpisodeScore:
    """The score of an episode that has ended in ``sim``: success, goal conditions, L* and ``steps``."""
    met, total = goal_conditions(sim, traj.task_type, traj.pddl)
    return EpisodeScore(episode_success(met, total), met, total, traj.expert_length, steps)


# --- metrics ------------------------------------------------------------------------------

@dataclass(frozen=True)
class EpisodeScore:
    """One episode's figures for the metrics: success, goal conditions, L* and agent steps t."""

    success: bool
    gc_met: int
    gc_total: int
    expert_length: int  # L*: len(plan.low_actions)
    steps: int  # t: agent actions, Stop excluded

    @property
    def path_weight(self) -> float:
        """min(1, L*/t); t = 0 counts as a perfect path (ALFRED divides by zero there)."""
        if self.steps <= 0:
            return 1.0
        return min(1.0, self.expert_length / self.steps)

    @property
    def gc_ratio(self) -> float:
        return self.gc_met / self.gc_total if self.gc_total else 0.0

    @property
    def plw_sr(self) -> float:
        return float(self.success) * self.path_weight

    @property
    def plw_gc(self) -> float:
        return self.gc_ratio * self.path_weight


def episode_metrics(episodes: Iterable[EpisodeScore] | Sequence[EpisodeScore]) -> dict[str, float]:
    """SR, GC (ratio of sums), PLWSR and PLWGC (L*-weighted), as ALFRED's eval_task computes them."""
    eps = list(episodes)
    if not eps:
        return {"n": 0, "SR": 0.0, "GC": 0.0, "PLWSR": 0.0, "PLWGC": 0.0}
    n = len(eps)
    total_l = sum(e.expert_length for e in eps)
    gc_total = sum(e.gc_total for e in eps)
    return {
        "n": n,
        "SR": sum(e.success for e in eps) / n,
        "GC": sum(e.gc_met for e in eps) / gc_total if gc_total else 0.0,
        "PLWSR": sum(e.plw_sr * e.expert_length for e in eps) / total_l if total_l else 0.0,
        "PLWGC": sum(e.plw_gc * e.expert_length for e in eps) / total_l if total_l else 0.0,
    }
