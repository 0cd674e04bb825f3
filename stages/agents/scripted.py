"""Scripted agents that follow the expert plan: ``expert``, and ``perturbed`` with seeded failures.

They stand in for learned agents, so they obey the same limits: the subtask they work on comes
only from the instruction they are fed and their own memory. Fed the whole instruction (tracker
``none``) they count subtasks themselves, which is what lets "moving on early" happen; fed one
step at a time they cannot move past it. They use a world handle only the way a policy uses its
eyes and legs: the pixels of the object they mean (their masks), their pose and the floor grid
(to walk back onto the plan after a detour).

The perturbed agent commits the failures the paper names, each with a seeded probability:
moving on before finishing an interaction subtask, picking a similar wrong object, wandering in
a loop, and walking into obstacles. Failures that actually happen are listed in ``injected`` as
``"<kind>@<t>:<subtask>"``.
"""

from __future__ import annotations

import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stages.actions import STOP, is_interaction, is_navigation
from stages.agents.params import AgentParams
from stages.agents.protocol import Candidate, Instruction, Observation, Task

MOVED_ON, WRONG_OBJECT, WANDER, COLLISION = "moved_on_early", "wrong_object", "wander", "collision"

# The property an object needs for each interaction (a wrong object must be a plausible one).
_NEEDS = {
    "PickupObject": "pickupable", "PutObject": "receptacle", "OpenObject": "openable",
    "CloseObject": "openable", "ToggleObjectOn": "toggleable", "ToggleObjectOff": "toggleable",
    "SliceObject": "sliceable",
}
_WANDER_LOOPS = (
    ("RotateLeft", "RotateLeft", "RotateLeft", "RotateLeft"),
    ("RotateLeft", "MoveAhead", "RotateRight", "RotateRight", "MoveAhead", "RotateLeft"),
    ("MoveAhead", "RotateRight", "RotateRight", "MoveAhead", "RotateRight", "RotateRight"),
    ("LookDown", "LookUp"),
)
_LOOK_AROUND = ("RotateLeft", "RotateLeft", "RotateLeft", "RotateLeft", "LookDown", "LookUp", "LookUp", "LookDown")


@dataclass(frozen=True)
class PlanAction:
    """One expert low action, tagged with the subtask (real subgoal index) it belongs to."""

    idx: int
    subtask: int
    action: str
    object_id: str | None
    receptacle_id: str | None

    @property
    def target(self) -> str | None:
        return self.receptacle_id if self.action == "PutObject" and self.receptacle_id else self.object_id


def shortest_path(start: tuple[int, int, int, int], goal: tuple[int, int, int, int],
                  cells: set[tuple[int, int]], hmin: int = -30, hmax: int = 60, limit: int = 60000) -> list[str]:
    """Navigation actions from pose ``start`` to ``goal`` (grid x, grid z, rotation, horizon), by BFS."""
    if start == goal:
        return []
    prev: dict[tuple, tuple] = {start: (None, "")}
    todo = deque([start])
    while todo and len(prev) < limit:
        s = todo.popleft()
        x, z, r, h = s
        dx = round(np.sin(np.radians(r)))
        dz = round(np.cos(np.radians(r)))
        nxt = [("RotateLeft", (x, z, (r - 90) % 360, h)), ("RotateRight", (x, z, (r + 90) % 360, h))]
        if (x + dx, z + dz) in cells:
            nxt.append(("MoveAhead", (x + dx, z + dz, r, h)))
        if h - 15 >= hmin:
            nxt.append(("LookUp", (x, z, r, h - 15)))
        if h + 15 <= hmax:
            nxt.append(("LookDown", (x, z, r, h + 15)))
        for a, n in nxt:
            if n in prev:
                continue
            prev[n] = (s, a)
            if n == goal:
                path = []
                while prev[n][0] is not None:
                    n, a2 = prev[n]
                    path.append(a2)
                return path[::-1]
            todo.append(n)
    return []


class ScriptedAgent:
    """Follows the expert plan subtask by subtask; ``perturbed=True`` injects the paper's failures."""

    def __init__(self, params: AgentParams, perturbed: bool = False,
                 similarity: Callable[[str, str], float] | None = None):
        self.params = params
        self.perturbed = perturbed
        self.name = "perturbed" if perturbed else "expert"
        # How alike two class labels are (WordNet WUP in practice): which wrong object tempts it.
        self.similarity = similarity
        self.injected: list[str] = []

    # --- episode ------------------------------------------------------------------------
    def reset(self, task: Task) -> None:
        traj = task.trajectory
        self.world = task.world
        self.sentences = list(traj.annotation(task.repeat_idx).high_descs)
        subgoals = traj.real_subgoals
        k_of = {sg.high_idx: k for k, sg in enumerate(subgoals)}
        self.kinds = [sg.action for sg in subgoals]
        self.plan: list[list[PlanAction]] = [[] for _ in subgoals]
        for i, a in enumerate(traj.low_actions):
            k = k_of.get(a.high_idx, len(subgoals) - 1)
            self.plan[k].append(PlanAction(i, k, a.action, a.object_id, a.receptacle_object_id))
        self.n = len(subgoals)
        self.rng = random.Random(f"{self.params.seed}|{task.task}|{task.repeat_idx}")
        self.k = 0
        self.queue: deque[PlanAction] = deque(self.plan[0] if self.plan else ())
        self.routine: deque[tuple[str, str]] = deque()  # (action, kind) of an injected or look-around routine
        self.home: tuple | None = None  # pose to walk back to before resuming the plan
        self.path: list[str] = []
        self.skipped: deque[PlanAction] | None = None
        self.skip_at: dict[int, int] = {}
        self.decided: set[int] = set()
        self.injected = []
        self.last: list[Candidate] = []
        self.since_progress = 0
        self.allowed_start = 0
        self.t = 0
        self._before = self._pose()

    def state(self) -> np.ndarray | None:
        return None

    # --- memory -------------------------------------------------------------------------
    def _feedback(self, obs: Observation) -> None:
        """Update memory with what the executed candidate (``obs.last_rank``) did."""
        if not self.last or obs.last_rank is None or obs.last_rank >= len(self.last):
            return
        top = self.last[0]
        if top.note and top.note[0] == "plan" and obs.last_rank != 0 and self.queue and \
                self.queue[0].subtask < self.k and self.queue[0].idx == top.note[1]:
            # The tracker refused a leftover of the previous subtask: let that action go.
            self.queue.popleft()
        c = self.last[obs.last_rank]
        kind = c.note[0] if c.note else "alt"
        if kind in ("plan", "wrong"):
            if self.queue and self.queue[0].idx == c.note[1]:
                self.queue.popleft()
            self.since_progress = 0
            if kind == "wrong":
                self.injected.append(f"{WRONG_OBJECT}@{obs.t - 1}:{self.k}")
        elif kind == "routine":
            if self.routine:
                self.routine.popleft()
        elif kind == "home":
            if self.path:
                self.path.pop(0)
        if kind in ("routine", "alt") and is_navigation(c.action) and self.home is None:
            self.home = self._before  # a detour: walk back here before resuming the plan

    def _allowed(self, instruction: Instruction) -> range:
        """Which subtasks the instruction covers: all of them, or the fed sentences' indices."""
        fed = list(instruction.steps)
        if not fed or fed == self.sentences:
            return range(0, self.n)
        starts = [i for i in range(len(self.sentences)) if self.sentences[i : i + len(fed)] == fed]
        later = [i for i in starts if i >= self.allowed_start]
        start = (later or starts or [self.allowed_start])[0]
        self.allowed_start = start
        end = start + len(fed)
        # The last sentence also covers subtasks a short annotation has no sentence for.
        return range(start, self.n if end >= len(self.sentences) else min(end, self.n))

    def _switch(self, k: int) -> None:
        """Start subtask ``k``, first finishing what is left of the current one (walking on toward
        k's object, closing the fridge it opened): an agent finishes the routine it is in."""
        carry = [a for a in self.queue if a.subtask < k]
        self.k = k
        self.queue = deque(carry + self.plan[k])
        self.skipped = None
        self.since_progress = 0

    # --- acting -------------------------------------------------------------------------
    def act(self, obs: Observation, instruction: Instruction) -> list[Candidate]:
        self._feedback(obs)
        self.t = obs.t
        self._before = self._pose()
        self.since_progress += 1
        if self.since_progress > self.params.patience:
            return self._propose(Candidate(STOP, None, 1.0, ("stop",)))
        allowed = self._allowed(instruction)
        if self.k < allowed.start:
            self._switch(allowed.start)
        if self.routine:
            return self._propose(Candidate(self.routine[0][0], None, 0.9, ("routine",)))
        if self.home is not None:
            here = self._pose()
            if here == self.home or here is None:
                self.home, self.path = None, []
            else:
                if not self.path:
                    self.path = shortest_path(here, self.home, self.world.scene.reachable)
                if self.path:
                    return self._propose(Candidate(self.path[0], None, 0.9, ("home",)))
                self.home = None  # unreachable: carry on from here
        while True:
            if not self.queue:
                c = self._subtask_done(allowed)
                if c is not None:
                    return self._propose(c)
                continue
            a = self.queue[0]
            if self.perturbed and a.subtask == self.k:
                c = self._perturb(a)
                if c is not None:
                    return c
                if not self.queue:  # it just decided to move on
                    continue
            return self._propose(self._plan_candidate(self.queue[0]))

    def _subtask_done(self, allowed: range) -> Candidate | None:
        """Its memory says subtask k is finished: move on if the instruction allows, else wait."""
        if self.k + 1 < self.n and self.k + 1 in allowed:
            if self.skipped is not None:
                self.injected.append(f"{MOVED_ON}@{self.t}:{self.k}")
            self._switch(self.k + 1)
            return None
        if self.skipped is not None:
            if self.k + 1 >= self.n and self.k in allowed and len(allowed) == self.n:
                # Fed everything and believing the last subtask done: it stops early.
                self.injected.append(f"{MOVED_ON}@{self.t}:{self.k}")
                self.skipped = None
                return Candidate(STOP, None, 1.0, ("stop",))
            # Still told to do this subtask: it was not done after all; resume it.
            self.queue, self.skipped = self.skipped, None
            return None
        if self.k + 1 >= self.n:
            return Candidate(STOP, None, 1.0, ("stop",))
        # Done by its own account but not moved on: look around where it stands, then wait.
        self.routine.extend((a, "look") for a in _LOOK_AROUND)
        return Candidate(self.routine[0][0], None, 0.9, ("routine",))

    def _plan_candidate(self, a: PlanAction) -> Candidate:
        if not is_interaction(a.action):
            return Candidate(a.action, None, 0.9, ("plan", a.idx))
        return Candidate(a.action, self._mask(a.target), 0.9, ("plan", a.idx))

    def _propose(self, top: Candidate) -> list[Candidate]:
        """The top candidate, then alternatives down to n_candidates (navigation, low scores)."""
        out = [top]
        extra = [x for x in ("RotateLeft", "RotateRight", "MoveAhead", "LookDown", "LookUp") if x != top.action]
        score = 0.05
        for x in extra[: self.params.n_candidates - 1]:
            out.append(Candidate(x, None, score, ("alt",)))
            score *= 0.8
        self.last = out
        return out

    # --- world handle -------------------------------------------------------------------
    def _pose(self):
        pose = getattr(self.world, "pose", None)
        return pose.key() if pose is not None else None

    def _mask(self, object_id: str | None) -> np.ndarray:
        if object_id is None or object_id not in self.world.scene.objects:
            return np.zeros((self.world.height, self.world.width), dtype=bool)
        return self.world.object_mask(object_id)

    # --- failures -----------------------------------------------------------------------
    def _perturb(self, a: PlanAction) -> list[Candidate] | None:
        """Maybe replace the next plan action by a failure; returns candidates when it does."""
        p, rng = self.params, self.rng
        interaction_subtask = self.kinds[self.k] != "GotoLocation"
        plan_k = self.plan[self.k]
        if interaction_subtask and plan_k and a.idx == plan_k[0].idx and -self.k - 1 not in self.decided:
            self.decided.add(-self.k - 1)
            if rng.random() < p.p_move_on:
                self.skip_at[self.k] = plan_k[rng.randrange(len(plan_k))].idx
        if self.skip_at.get(self.k) == a.idx:
            del self.skip_at[self.k]
            self.skipped = deque(self.queue)
            self.queue.clear()
            return None
        if a.idx in self.decided:
            return None
        self.decided.add(a.idx)
        if is_navigation(a.action):
            u = rng.random()
            if u < p.p_collide:
                if self._collide():
                    self.injected.append(f"{COLLISION}@{self.t}:{self.k}")
                    self.decided.discard(a.idx)  # the plan action still comes after the detour
                    return self._propose(Candidate(self.routine[0][0], None, 0.9, ("routine",)))
            elif u < p.p_collide + p.p_wander:
                loop = _WANDER_LOOPS[rng.randrange(len(_WANDER_LOOPS))]
                cycles = 10_000 if rng.random() < p.p_wander_endless else rng.randint(3, max(3, p.wander_max))
                cycles = min(cycles, p.patience // len(loop) + 2)
                self.routine.extend((x, WANDER) for x in loop * cycles)
                self.injected.append(f"{WANDER}@{self.t}:{self.k}")
                self.decided.discard(a.idx)
                return self._propose(Candidate(self.routine[0][0], None, 0.9, ("routine",)))
            return None
        if is_interaction(a.action) and rng.random() < p.p_wrong_object:
            wrong = self._similar_wrong_object(a)
            if wrong is not None:
                right = self._plan_candidate(a)
                top = Candidate(a.action, self._mask(wrong), 0.6, ("wrong", a.idx, wrong))
                right.score = 0.3
                out = self._propose(top)
                out.insert(1, right)
                self.last = out[: max(self.params.n_candidates, 2)]
                return self.last
        return None

    def _collide(self) -> bool:
        """Queue a turn toward a blocked cell and 1..collide_max moves into it; False if none is near."""
        x, z, r, _ = self._pose()
        cells = self.world.scene.reachable
        for turn, acts in ((0, ()), (90, ("RotateRight",)), (-90, ("RotateLeft",)), (180, ("RotateRight", "RotateRight"))):
            rr = (r + turn) % 360
            dx, dz = round(np.sin(np.radians(rr))), round(np.cos(np.radians(rr)))
            if (x + dx, z + dz) not in cells:
                n = self.rng.randint(1, max(1, self.params.collide_max))
                self.routine.extend((a, COLLISION) for a in (*acts, *("MoveAhead",) * n))
                return True
        return False

    def _similar_wrong_object(self, a: PlanAction) -> str | None:
        """A visible object of another class that the action could apply to, the most similar first."""
        target = a.target
        if target is None or target not in self.world.scene.objects:
            return None
        ttype = self.world.scene.objects[target].object_type
        prop = _NEEDS.get(a.action)
        best: tuple[float, float, str] | None = None
        for v in self.world.visible_objects():
            o = self.world.scene.objects.get(v.object_id)
            if o is None or v.object_type == ttype or o.held or (prop and not getattr(o, prop, False)):
                continue
            if v.object_id == getattr(self.world, "held", None):
                continue
            sim = self.similarity(ttype, v.object_type) if self.similarity else 0.0
            key = (sim, -v.distance, v.object_id)
            if best is None or key > best:
                best = key
        return best[2] if best else None
