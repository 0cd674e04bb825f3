"""Ground-truth subtask progress, for the record only (steps.parquet), never shown to the tracker.

Per step it says which plan subtask the agent is really on and how far it is from that
subtask's target and the next one's: what the report's first-fatal-error table reads. A
navigation subtask is done when its target (the first object the next subtask handles) is
visible within reach, or when the next subtask's first interaction happens; an interaction
subtask when its interactions (action and object class, in order) have all succeeded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stages.actions import is_interaction
from stages.alfred.records import Trajectory


@dataclass(frozen=True)
class Need:
    """One interaction a subtask requires: the action and the class of what it acts on."""

    action: str
    object_type: str
    object_id: str


def _type(object_id: str) -> str:
    parts = object_id.split("|")
    return parts[-1].rsplit("_", 1)[0] if len(parts) > 4 else parts[0]


class PlanMonitor:
    """Follows the real subtask from the simulator's state and the executed actions."""

    def __init__(self, traj: Trajectory):
        subgoals = traj.real_subgoals
        k_of = {sg.high_idx: k for k, sg in enumerate(subgoals)}
        self.nav = [sg.action == "GotoLocation" for sg in subgoals]
        self.needs: list[list[Need]] = [[] for _ in subgoals]
        for a in traj.low_actions:
            k = k_of.get(a.high_idx)
            if k is None or not is_interaction(a.action):
                continue
            oid = a.receptacle_object_id if a.action == "PutObject" and a.receptacle_object_id else a.object_id
            if oid:
                self.needs[k].append(Need(a.action, _type(oid), oid))
        self.n = len(subgoals)
        self.k = 0
        self.done_in_k = 0  # needs of subtask k already met

    @property
    def completed(self) -> int:
        return self.k

    def _target_of(self, j: int, pending: int = 0) -> str | None:
        """The object subtask j is about: a navigation subtask's is the next subtask's first one."""
        if j >= self.n:
            return None
        if self.nav[j]:
            return self._target_of(j + 1) if j + 1 < self.n and not self.nav[j + 1] else None
        needs = self.needs[j]
        if not needs:
            return None
        return needs[min(pending, len(needs) - 1)].object_id

    def target(self) -> str | None:
        return self._target_of(self.k, self.done_in_k)

    def next_target(self) -> str | None:
        return self._target_of(self.k + 1)

    @staticmethod
    def _resolve(sim, object_id: str | None) -> str | None:
        """The id in the scene; a slice that does not exist yet stands for its whole object."""
        if object_id is None:
            return None
        if object_id in sim.scene.objects:
            return object_id
        parent = object_id.rsplit("|", 1)[0]
        return parent if parent in sim.scene.objects else None

    def distance(self, sim, object_id: str | None) -> float:
        oid = self._resolve(sim, object_id)
        if oid is None:
            return math.nan
        return float(sim.distance(oid))

    def reachable(self, sim, object_id: str | None) -> bool:
        """Visible within reach; the (costly) visibility test only runs when it is close enough."""
        oid = self._resolve(sim, object_id)
        if oid is None or sim.distance(oid) > sim.visibility_distance:
            return False
        return bool(sim.is_visible(oid))

    def _meets(self, need: Need, action: str, object_type: str | None) -> bool:
        return need.action == action and object_type == need.object_type

    def update(self, sim, action: str, success: bool, object_id: str | None) -> None:
        """Advance with the action just executed (and the state it produced)."""
        if self.k >= self.n:
            return
        otype = sim.scene.objects[object_id].object_type if object_id and object_id in sim.scene.objects else None
        if self.nav[self.k]:
            nxt = self.k + 1
            started_next = (success and is_interaction(action) and nxt < self.n and self.needs[nxt]
                            and self._meets(self.needs[nxt][0], action, otype))
            if started_next or self.reachable(sim, self.target()):
                self.k += 1
                self.done_in_k = 0
                if not started_next:
                    return
            else:
                return
        needs = self.needs[self.k]
        if success and is_interaction(action) and self.done_in_k < len(needs) and \
                self._meets(needs[self.done_in_k], action, otype):
            self.done_in_k += 1
        if self.done_in_k >= len(needs):
            self.k += 1
            self.done_in_k = 0
