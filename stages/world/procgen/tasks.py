"""Tasks: place a floor plan's movable objects, draw one of the 7 task types and plan it.

The planner follows the world's rules (stages/world/sim.py): navigate on the layout grid by
breadth-first search to a pose from which the target is in view and within reach, open closed
containers around pickups and puts, hold a knife to slice, heat in a microwave that is switched
on, cool in a closed fridge, clean in a sink basin under a running faucet. It writes ALFRED's
high_pddl (with planner_action) and low_actions (api_action + discrete_action with bbox/point).
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from stages.world.objects import BOTTOM, CENTER, TOP, object_id, type_info
from stages.world.procgen import vocab as V
from stages.world.procgen.geometry import Box, Pose, best_pose, project_bbox, view_of
from stages.world.procgen.rooms import FloorPlan, Static, q2


@dataclass
class Movable:
    """A pickupable object placed for one task."""

    object_type: str
    name: str  # objectName in object_poses, Type_<8 hex>
    box: Box
    pos: tuple[float, float, float]  # the pose position (the type's anchor on the box)
    parent: Static
    rot_y: float = 0.0

    @property
    def object_id(self) -> str:
        return object_id(self.object_type, *self.pos)


class PlanError(Exception):
    """A task that cannot be planned in this room (another is drawn instead)."""


# --- placing movable objects -----------------------------------------------------------------

def _free_spot(rng: random.Random, parent: Static, ext: tuple[float, float, float], placed: list[Box]) -> Box | None:
    """A spot for a box of extent ``ext`` on or in ``parent`` that overlaps nothing placed."""
    lo, hi = parent.box.lo, parent.box.hi
    sx, sy, sz = ext
    if parent.inside:
        base = lo[1] + 0.01
        if parent.object_type == "Fridge":
            base = rng.choice((0.9, 1.2))
    else:
        base = hi[1]
    if base + sy > 2.3:
        return None
    for _ in range(12):
        mx, mz = (hi[0] - lo[0] - sx) / 2, (hi[2] - lo[2] - sz) / 2
        if mx < 0 or mz < 0:
            return None
        cx = (lo[0] + hi[0]) / 2 + rng.uniform(-mx, mx) * 0.9
        cz = (lo[2] + hi[2]) / 2 + rng.uniform(-mz, mz) * 0.9
        if parent.facing is not None and not parent.inside:
            # keep objects towards the front edge, where the agent stands
            d = {0: (2, -1), 180: (2, 1), 90: (0, -1), 270: (0, 1)}[parent.facing]
            k, sgn = d
            edge = lo[k] if sgn < 0 else hi[k]
            half = (sz if k == 2 else sx) / 2
            depth = half + 0.05 + rng.uniform(0.0, 0.15)
            if k == 2:
                cz = edge - sgn * depth
            else:
                cx = edge - sgn * depth
        cx, cz = q2(cx), q2(cz)
        b = Box(cx, base + sy / 2, cz, sx, sy, sz)
        if any(b.overlaps(p, 0.04) for p in placed):
            continue
        return b
    return None


def _anchor_pos(otype: str, box: Box) -> tuple[float, float, float]:
    a = type_info(otype).anchor
    y = {BOTTOM: box.lo[1], CENTER: box.cy, TOP: box.hi[1]}[a]
    return (q2(box.cx), q2(y), q2(box.cz))


def _snap(otype: str, box: Box) -> tuple[Box, tuple[float, float, float]]:
    """Snap the pose to 2 decimals and rebuild the box from it, as the world will."""
    pos = _anchor_pos(otype, box)
    sx, sy, sz = box.sx, box.sy, box.sz
    a = type_info(otype).anchor
    cy = {BOTTOM: pos[1] + sy / 2, CENTER: pos[1], TOP: pos[1] - sy / 2}[a]
    return Box(pos[0], cy, pos[2], sx, sy, sz), pos


def allowed_parents(fp: FloorPlan, otype: str, for_start: bool) -> list[Static]:
    """Statics of ``fp`` where ``otype`` may rest (at the start, or put there by a task)."""
    out = []
    places = set(V.PLACES.get(otype, ()))
    for s in fp.statics:
        t = s.object_type
        if s.pose is None or not (s.surface or s.inside) or s.role:
            continue
        if t in V.PARENT_ONLY:
            if otype not in V.PARENT_ONLY[t]:
                continue
        elif t not in places and not (not for_start and t in V.PARENTS[fp.kind]):
            continue
        if otype in V.NOT_INSIDE.get(t, ()):
            continue
        if for_start and t == "GarbageCan":
            continue
        out.append(s)
    return out


def populate(fp: FloorPlan, rng: random.Random, required: list[tuple[str, Static | None]], n_extra: int) -> list[Movable]:
    """Place the task's required objects (type, forced parent or None) and ``n_extra`` others."""
    placed_boxes: list[Box] = []
    out: list[Movable] = []
    counts: dict[str, int] = {}

    def put(otype: str, parent: Static | None) -> Movable | None:
        cands = [parent] if parent is not None else allowed_parents(fp, otype, for_start=True)
        rng.shuffle(cands)
        ext = type_info(otype).extent
        for p in cands[:6]:
            near = Box(p.box.cx, p.box.cy + 0.5, p.box.cz, p.box.sx + 0.1, p.box.sy + 1.2, p.box.sz + 0.1)
            others = [b for b in placed_boxes if b.overlaps(near)]
            others += [s.box for s in fp.statics if s is not p and not s.inside and s.object_type != "StoveBurner"
                       and s.box.overlaps(near)]
            b = _free_spot(rng, p, ext, others)
            if b is None:
                continue
            b, pos = _snap(otype, b)
            k = counts.get(otype, 0)
            counts[otype] = k + 1
            name = f"{otype}_{rng.getrandbits(32):08x}"
            m = Movable(otype, name, b, pos, p, float(rng.choice((0, 180))))
            placed_boxes.append(b)
            out.append(m)
            return m
        return None

    for otype, parent in required:
        if put(otype, parent) is None:
            raise PlanError(f"no room for a {otype}")
    pool = list(V.ROOM_OBJECTS[fp.kind])
    for _ in range(n_extra):
        put(rng.choice(pool), None)
    return out


# --- low-level planning ----------------------------------------------------------------------

_NAV_API = {
    "MoveAhead": ({"action": "MoveAhead", "forceAction": True, "moveMagnitude": 0.25}, "MoveAhead_25"),
    "RotateLeft": ({"action": "RotateLeft", "forceAction": True}, "RotateLeft_90"),
    "RotateRight": ({"action": "RotateRight", "forceAction": True}, "RotateRight_90"),
    "LookUp": ({"action": "LookUp", "forceAction": True}, "LookUp_15"),
    "LookDown": ({"action": "LookDown", "forceAction": True}, "LookDown_15"),
}
_STEP = {0: (0, 1), 90: (1, 0), 180: (0, -1), 270: (-1, 0)}


def bfs_path(cells: set[tuple[int, int]], start: tuple[int, int, int], goal: tuple[int, int, int]) -> list[str]:
    """Shortest MoveAhead/Rotate sequence from (i, j, rotation) to ``goal`` on the grid."""
    if start == goal:
        return []
    prev: dict[tuple[int, int, int], tuple[tuple[int, int, int], str]] = {start: (start, "")}
    dq = deque([start])
    while dq:
        s = dq.popleft()
        i, j, r = s
        di, dj = _STEP[r]
        for nxt, act in (((i + di, j + dj, r), "MoveAhead"), ((i, j, (r + 90) % 360), "RotateRight"),
                         ((i, j, (r - 90) % 360), "RotateLeft")):
            if nxt in prev or (act == "MoveAhead" and (nxt[0], nxt[1]) not in cells):
                continue
            prev[nxt] = (s, act)
            if nxt == goal:
                acts = []
                cur = nxt
                while cur != start:
                    cur, a = prev[cur]
                    acts.append(a)
                return acts[::-1]
            dq.append(nxt)
    raise PlanError(f"no path from {start} to {goal}")


def coord(otype: str, box: Box) -> list[Any]:
    """ALFRED's coordinateObjectId: [Type, [x*4, x*4, z*4, z*4, y*4, y*4]] (quarter-metre units)."""
    x, y, z = box.cx * 4, box.cy * 4, box.cz * 4
    return [otype, [round(x, 6), round(x, 6), round(z, 6), round(z, 6), round(y, 6), round(y, 6)]]


@dataclass
class Plan:
    """The expert being built: pose, what it holds, high_pddl and low_actions so far."""

    fp: FloorPlan
    pose: Pose
    high: list[dict] = field(default_factory=list)
    low: list[dict] = field(default_factory=list)
    segments: list[dict] = field(default_factory=list)  # per GotoLocation: turns and steps (for language)

    @property
    def hi_idx(self) -> int:
        return len(self.high)

    def _nav(self, act: str) -> None:
        api, disc = _NAV_API[act]
        self.low.append({"api_action": dict(api), "discrete_action": {"action": disc, "args": {}},
                         "high_idx": self.hi_idx})

    def goto(self, target: Pose, arg: str, what: str, where: str | None = None) -> None:
        """A GotoLocation subgoal to ``target`` (BFS on the grid, then tilt to its horizon)."""
        p = self.pose
        acts = bfs_path(self.fp.cells, (p.i, p.j, p.rotation), (target.i, target.j, target.rotation))
        for a in acts:
            self._nav(a)
        self._look(target.horizon)
        self.segments.append({"high_idx": self.hi_idx, "acts": acts, "target": what, "where": where or what,
                              "start": (p.i, p.j, p.rotation), "end": (target.i, target.j, target.rotation)})
        self.high.append({"discrete_action": {"action": "GotoLocation", "args": [arg]},
                          "high_idx": self.hi_idx,
                          "planner_action": {"action": "GotoLocation", "location": target.loc()}})
        self.pose = Pose(target.i, target.j, target.rotation, target.horizon)

    def _look(self, horizon: int) -> None:
        h = self.pose.horizon
        while h < horizon:
            self._nav("LookDown")
            h += 15
        while h > horizon:
            self._nav("LookUp")
            h -= 15
        self.pose = Pose(self.pose.i, self.pose.j, self.pose.rotation, h)

    def face(self, box: Box) -> None:
        """Tilt so that ``box`` is in view from the current cell (within this subgoal)."""
        v = view_of(box, self.pose.i, self.pose.j, self.pose.rotation)
        if v is None:
            raise PlanError("target not in view from the planned pose")
        self._look(v[0])

    def act(self, action: str, oid: str, box: Box, receptacle: str | None = None, extra: dict | None = None) -> None:
        """One interaction low action on ``oid`` (the receptacle's box for PutObject)."""
        self.face(box)
        api: dict[str, Any] = {"action": action, "objectId": oid}
        if action == "PutObject":
            api = {"action": "PutObject", "forceAction": True, "objectId": oid, "placeStationary": True,
                   "receptacleObjectId": receptacle}
        if extra:
            api.update(extra)
        bbox, point = project_bbox(box, self.pose)
        self.low.append({"api_action": api, "discrete_action": {"action": action, "args": {"bbox": bbox, "point": point}},
                         "high_idx": self.hi_idx})

    def subgoal(self, action: str, args: list[str], planner_action: dict) -> None:
        self.high.append({"discrete_action": {"action": action, "args": args}, "high_idx": self.hi_idx,
                          "planner_action": planner_action})

    def end(self) -> None:
        self.high.append({"discrete_action": {"action": "NoOp", "args": []}, "high_idx": self.hi_idx,
                          "planner_action": {"action": "End", "value": 1}})


# --- task specs and expansion ----------------------------------------------------------------

@dataclass
class TaskSpec:
    task_type: str
    object_target: str
    parent_target: str = ""
    toggle_target: str = ""
    mrecep_target: str = ""
    object_sliced: bool = False

    def dir_name(self, scene_num: int) -> str:
        obj = self.object_target + ("Sliced" if self.object_sliced else "")
        mre = self.mrecep_target or "None"
        last = self.toggle_target if self.task_type == "look_at_obj_in_light" else self.parent_target
        return f"{self.task_type}-{obj}-{mre}-{last}-{scene_num}"


@dataclass
class PlannedTask:
    spec: TaskSpec
    plan: Plan
    objects: list[Movable]
    start: Pose
    toggles: list[dict]
    # what the language writer needs: per real subgoal, the objects involved
    roles: dict[str, Any]


def _pose_for_movable(fp: FloorPlan, m: Movable, others: list[Movable]) -> Pose:
    """Where to stand to pick ``m`` up: furniture and the other objects must not hide it."""
    blockers = [s.box for s in fp.statics if s is not m.parent and s.object_type not in ("StoveBurner",)]
    blockers += [o.box for o in others if o is not m and o.box is not m.parent.box]
    p = best_pose(m.box, fp.cells, blockers, m.parent.facing)
    if p is None:
        raise PlanError(f"{m.object_type} on {m.parent.object_type} cannot be seen from any cell")
    return p


def _types_with_pose(fp: FloorPlan, types: tuple[str, ...] | set[str]) -> list[Static]:
    return [s for s in fp.statics if s.object_type in types and s.pose is not None and not s.role]


def sample_spec(fp: FloorPlan, task_type: str, rng: random.Random, sliced: bool) -> TaskSpec:
    """Draw the task's arguments for ``task_type`` from what this room offers."""
    kind = fp.kind
    have = {s.object_type for s in fp.statics if s.pose is not None and not s.role}
    parents = [p for p in V.PARENTS[kind] if p in have]

    def fits(obj: str) -> list[str]:
        """Parents that take ``obj`` (holders only take their own kind, small containers no big things)."""
        return [p for p in parents if (p not in V.PARENT_ONLY or obj in V.PARENT_ONLY[p])
                and obj not in V.NOT_INSIDE.get(p, ())]

    if task_type == "look_at_obj_in_light":
        lamps = [t for t in V.LAMPS if t in have]
        if not lamps or kind not in V.LOOKABLE:
            raise PlanError("no lamp")
        return TaskSpec(task_type, rng.choice(V.LOOKABLE[kind]), toggle_target=rng.choice(lamps))
    if task_type in ("pick_heat_then_place_in_recep", "pick_cool_then_place_in_recep"):
        if kind != V.KITCHEN:
            raise PlanError("heating and cooling are kitchen tasks")
        pool = V.HEATABLE if "heat" in task_type else V.COOLABLE
        if sliced:
            pool = tuple(t for t in pool if t in V.SLICEABLE)
        src = "Microwave" if "heat" in task_type else "Fridge"
        obj = rng.choice(pool)
        ok = [p for p in fits(obj) if p != src]
        if not ok:
            raise PlanError(f"nowhere to put a {obj}")
        return TaskSpec(task_type, obj, rng.choice(ok), object_sliced=sliced)
    if task_type == "pick_clean_then_place_in_recep":
        if kind not in V.CLEANABLE:
            raise PlanError("no sink")
        pool = V.CLEANABLE[kind]
        if sliced:
            pool = tuple(t for t in pool if t in V.SLICEABLE)
        obj = rng.choice(pool)
        ok = [p for p in fits(obj) if p != "SinkBasin"]
        if not ok:
            raise PlanError(f"nowhere to put a {obj}")
        return TaskSpec(task_type, obj, rng.choice(ok), object_sliced=sliced)
    if task_type == "pick_and_place_with_movable_recep":
        if kind not in V.MRECEPS:
            raise PlanError("no movable receptacles here")
        mrec = rng.choice(V.MRECEPS[kind])
        pool = [t for t in V.MRECEP_CARRIES[mrec] if t in V.ROOM_OBJECTS[kind] or t in V.SLICEABLE]
        if sliced:
            pool = [t for t in pool if t in V.SLICEABLE]
        if not pool:
            raise PlanError("nothing to carry")
        ok_parents = [p for p in parents if mrec not in V.NOT_INSIDE.get(p, ()) and p not in V.PARENT_ONLY
                      and p not in ("Drawer", "GarbageCan", "Microwave")]
        return TaskSpec(task_type, rng.choice(pool), rng.choice(ok_parents), mrecep_target=mrec,
                        object_sliced=sliced)
    pool = [t for t in V.ROOM_OBJECTS[kind] if t not in V.MRECEPS.get(kind, ()) or rng.random() < 0.3]
    if sliced:
        pool = list(V.SLICEABLE)
    obj = rng.choice(pool)
    ok = fits(obj)
    if not ok:
        raise PlanError(f"nowhere to put a {obj}")
    return TaskSpec(task_type, obj, rng.choice(ok), object_sliced=sliced)


def plan_task(fp: FloorPlan, spec: TaskSpec, rng: random.Random, n_extra: int) -> PlannedTask:
    """Place objects for ``spec`` in ``fp`` and write its expert plan (raises PlanError)."""
    st = spec
    required: list[tuple[str, Static | None]] = []
    surfaces_only = lambda t: [s for s in allowed_parents(fp, t, True) if not s.inside]  # noqa: E731
    if st.object_sliced:
        knife = rng.choice(V.KNIVES)
        required.append((knife, rng.choice(surfaces_only(knife) or [None])))
        required.append((st.object_target, rng.choice(surfaces_only(st.object_target) or [None])))
    else:
        required.append((st.object_target, None))
    if st.task_type == "pick_two_obj_and_place" and not st.object_sliced:
        required.append((st.object_target, None))
    if st.mrecep_target:
        required.append((st.mrecep_target, rng.choice(surfaces_only(st.mrecep_target) or [None])))
    objs = populate(fp, rng, required, n_extra)
    by_type: dict[str, list[Movable]] = {}
    for m in objs:
        by_type.setdefault(m.object_type, []).append(m)
    # the required ones are the first placed of their type
    target = by_type[st.object_target][0]
    if target.parent.object_type == st.parent_target and st.task_type != "look_at_obj_in_light":
        raise PlanError("the object already sits in its goal receptacle")

    start_cell = rng.choice(sorted(fp.cells))
    start = Pose(start_cell[0], start_cell[1], rng.choice((0, 90, 180, 270)), 30)
    plan = Plan(fp, start)
    roles: dict[str, Any] = {"subgoals": []}

    def note(**kw: Any) -> None:
        roles["subgoals"].append(kw)

    def recep_of(m: Movable) -> Static:
        return m.parent

    def goto_static(s: Static, arg: str | None = None) -> None:
        assert s.pose is not None
        plan.goto(s.pose, arg or s.object_type.lower(), s.object_type)
        plan.segments[-1]["near"] = _static_neighbour(fp, s, s.pose)
        note(kind="goto", target=s.object_type, static=s)

    def goto_movable(m: Movable, arg: str) -> None:
        pose = _pose_for_movable(fp, m, objs)
        plan.goto(pose, arg, m.object_type, m.parent.object_type)
        plan.segments[-1]["near"] = _static_neighbour(fp, m.parent, pose)
        note(kind="goto", target=arg, static=m.parent, movable=m)

    def open_if(s: Static) -> bool:
        if type_info(s.object_type).openable:
            plan.act("OpenObject", s.object_id, s.box)
            return True
        return False

    def close(s: Static) -> None:
        plan.act("CloseObject", s.object_id, s.box)

    def pickup(m: Movable, oid: str | None = None, from_static: Static | None = None, box: Box | None = None) -> None:
        rec = from_static or recep_of(m)
        opened = open_if(rec) if from_static is None else False
        oid = oid or m.object_id
        plan.act("PickupObject", oid, box or m.box)
        if opened:
            close(rec)
        plan.subgoal("PickupObject", [m.object_type.lower()],
                     {"action": "PickupObject", "coordinateObjectId": coord(m.object_type, m.box),
                      "coordinateReceptacleObjectId": coord(rec.object_type, rec.box), "forceVisible": True,
                      "objectId": oid})
        note(kind="pickup", obj=m.object_type, recep=rec.object_type, sliced="Sliced_" in oid,
             near=_neighbour(m, objs, plan.pose))

    def put(m: Movable, oid: str, s: Static | Movable, s_box: Box, s_id: str, s_type: str) -> None:
        opened = isinstance(s, Static) and open_if(s)
        plan.act("PutObject", oid, s_box, receptacle=s_id)
        if opened:
            close(s)  # type: ignore[arg-type]
        plan.subgoal("PutObject", [m.object_type.lower(), s_type.lower()],
                     {"action": "PutObject", "coordinateObjectId": coord(m.object_type, m.box),
                      "coordinateReceptacleObjectId": coord(s_type, s_box), "forceVisible": True,
                      "objectId": oid, "receptacleObjectId": s_id})
        note(kind="put", obj=m.object_type, recep=s_type, sliced="Sliced_" in oid)

    def choose_parent(exclude: Static | None) -> Static:
        cands = [s for s in _types_with_pose(fp, {st.parent_target}) if s is not exclude]
        if not cands:
            raise PlanError(f"no {st.parent_target} to put into")
        return rng.choice(cands)

    obj_id = target.object_id
    obj_box = target.box
    if st.object_sliced:
        knife = next(m for m in objs if m.object_type in V.KNIVES)
        goto_movable(knife, recep_of(knife).object_type.lower())
        pickup(knife)
        goto_movable(target, st.object_target.lower())
        plan.act("SliceObject", target.object_id, target.box)
        plan.subgoal("SliceObject", [st.object_target.lower()],
                     {"action": "SliceObject", "coordinateObjectId": coord(st.object_target, target.box),
                      "forceVisible": True, "objectId": target.object_id})
        note(kind="slice", obj=st.object_target)
        back = recep_of(knife)
        goto_static(back)
        put(knife, knife.object_id, back, back.box, back.object_id, back.object_type)
        n = max(type_info(st.object_target).slices, 1)
        obj_id = f"{target.object_id}|{st.object_target}Sliced_{n // 2}"
        goto_movable(target, recep_of(target).object_type.lower())
        pickup(target, obj_id, box=_slice_box(target, n))
    else:
        goto_movable(target, recep_of(target).object_type.lower())
        pickup(target)

    if st.task_type == "look_at_obj_in_light":
        lamp = rng.choice(_types_with_pose(fp, {st.toggle_target}))
        goto_static(lamp)
        plan.act("ToggleObjectOn", lamp.object_id, lamp.box)
        plan.subgoal("ToggleObject", [lamp.object_type.lower()],
                     {"action": "ToggleObject", "coordinateObjectId": coord(lamp.object_type, lamp.box),
                      "coordinateReceptacleObjectId": coord(lamp.object_type, lamp.box), "forceVisible": True,
                      "objectId": lamp.object_id})
        note(kind="toggle", obj=lamp.object_type)
        toggles = [{"isOn": False, "objectType": lamp.object_type}]
    else:
        toggles = []
        if st.task_type == "pick_heat_then_place_in_recep":
            mw = rng.choice(_types_with_pose(fp, {"Microwave"}))
            goto_static(mw)
            plan.act("OpenObject", mw.object_id, mw.box)
            plan.act("PutObject", obj_id, mw.box, receptacle=mw.object_id)
            plan.act("CloseObject", mw.object_id, mw.box)
            plan.act("ToggleObjectOn", mw.object_id, mw.box)
            plan.act("ToggleObjectOff", mw.object_id, mw.box)
            plan.act("OpenObject", mw.object_id, mw.box)
            plan.act("PickupObject", obj_id, mw.box)
            plan.act("CloseObject", mw.object_id, mw.box)
            plan.subgoal("HeatObject", [st.object_target.lower()],
                         {"action": "HeatObject", "coordinateReceptacleObjectId": coord("Microwave", mw.box),
                          "forceVisible": True, "objectId": mw.object_id})
            note(kind="heat", obj=st.object_target)
        elif st.task_type == "pick_cool_then_place_in_recep":
            fr = rng.choice(_types_with_pose(fp, {"Fridge"}))
            goto_static(fr)
            plan.act("OpenObject", fr.object_id, fr.box)
            plan.act("PutObject", obj_id, fr.box, receptacle=fr.object_id)
            plan.act("CloseObject", fr.object_id, fr.box)
            plan.act("OpenObject", fr.object_id, fr.box)
            plan.act("PickupObject", obj_id, fr.box)
            plan.act("CloseObject", fr.object_id, fr.box)
            plan.subgoal("CoolObject", [st.object_target.lower()],
                         {"action": "CoolObject", "coordinateReceptacleObjectId": coord("Fridge", fr.box),
                          "forceVisible": True, "objectId": fr.object_id})
            note(kind="cool", obj=st.object_target)
        elif st.task_type == "pick_clean_then_place_in_recep":
            basin = rng.choice(_types_with_pose(fp, {"SinkBasin"}))
            faucet = min(_types_with_pose(fp, {"Faucet"}) or fp.by_type("Faucet"),
                         key=lambda f: (f.box.cx - basin.box.cx) ** 2 + (f.box.cz - basin.box.cz) ** 2)
            goto_static(basin)
            plan.act("PutObject", obj_id, basin.box, receptacle=basin.object_id)
            plan.act("ToggleObjectOn", faucet.object_id, faucet.box)
            plan.act("ToggleObjectOff", faucet.object_id, faucet.box)
            plan.act("PickupObject", obj_id, basin.box)
            plan.subgoal("CleanObject", [st.object_target.lower()],
                         {"action": "CleanObject", "cleanObjectId": obj_id,
                          "coordinateObjectId": coord(st.object_target, obj_box),
                          "coordinateReceptacleObjectId": coord("SinkBasin", basin.box), "forceVisible": True,
                          "objectId": basin.object_id})
            note(kind="clean", obj=st.object_target)

        if st.task_type == "pick_and_place_with_movable_recep":
            mrec = by_type[st.mrecep_target][0]
            goto_movable(mrec, st.mrecep_target.lower())
            put(target, obj_id, mrec, mrec.box, mrec.object_id, st.mrecep_target)
            plan.act("PickupObject", mrec.object_id, mrec.box)
            plan.subgoal("PickupObject", [st.mrecep_target.lower()],
                         {"action": "PickupObject", "coordinateObjectId": coord(st.mrecep_target, mrec.box),
                          "coordinateReceptacleObjectId": coord(mrec.parent.object_type, mrec.parent.box),
                          "forceVisible": True, "objectId": mrec.object_id})
            note(kind="pickup", obj=st.mrecep_target, recep=mrec.parent.object_type, sliced=False, carrying=True)
            dest = choose_parent(mrec.parent)
            goto_static(dest)
            put(mrec, mrec.object_id, dest, dest.box, dest.object_id, dest.object_type)
        else:
            dest = choose_parent(target.parent)
            goto_static(dest)
            put(target, obj_id, dest, dest.box, dest.object_id, dest.object_type)
            if st.task_type == "pick_two_obj_and_place":
                if st.object_sliced:
                    n = max(type_info(st.object_target).slices, 1)
                    second_id = f"{target.object_id}|{st.object_target}Sliced_{n // 2 - 1}"
                    goto_movable(target, recep_of(target).object_type.lower())
                    pickup(target, second_id, box=_slice_box(target, n))
                else:
                    second = by_type[st.object_target][1]
                    if second.parent is dest:
                        raise PlanError("the second object already sits in the goal receptacle")
                    goto_movable(second, recep_of(second).object_type.lower())
                    pickup(second)
                    second_id = second.object_id
                goto_static(dest)
                put(target, second_id, dest, dest.box, dest.object_id, dest.object_type)
    plan.end()
    roles["target"] = target
    return PlannedTask(st, plan, objs, start, toggles, roles)


def _neighbour(m: Movable, objs: list[Movable], pose: Pose) -> tuple[str, str] | None:
    """The nearest other object on the same receptacle and where it is as the agent sees it
    ("left", "right" or "next"), for sentences like "the knife to the left of the salt shaker"."""
    best = None
    for o in objs:
        if o is m or o.parent is not m.parent or o.object_type == m.object_type:
            continue
        d = ((o.box.cx - m.box.cx) ** 2 + (o.box.cz - m.box.cz) ** 2) ** 0.5
        if d < 0.6 and (best is None or d < best[0]):
            best = (d, o)
    if best is None:
        return None
    o = best[1]
    rx, rz = {0: (1, 0), 90: (0, -1), 180: (-1, 0), 270: (0, 1)}[pose.rotation]  # the camera's right
    side = (m.box.cx - o.box.cx) * rx + (m.box.cz - o.box.cz) * rz
    where = "next" if abs(side) < 0.08 else ("right" if side > 0 else "left")
    return o.object_type, where


# Furniture a person would use as a landmark ("the counter to the left of the sink").
LANDMARKS = frozenset({"Fridge", "SinkBasin", "StoveBurner", "Microwave", "CoffeeMachine", "Toaster", "GarbageCan",
                       "Sofa", "ArmChair", "Bed", "Desk", "Dresser", "TVStand", "Television", "FloorLamp", "Toilet",
                       "SideTable", "HousePlant", "Window", "Painting", "DiningTable", "Cart", "Shelf"})


def _static_neighbour(fp: FloorPlan, s: Static, pose: Pose) -> tuple[str, str] | None:
    """The nearest landmark beside static ``s`` (another type, within 1.6 m) and its side as the
    agent at ``pose`` sees it: ("Fridge", "left") means "the counter to the right of the fridge"."""
    best = None
    for o in fp.statics:
        if o.object_type == s.object_type or o.object_type not in LANDMARKS or o.box.overlaps(s.box, 0.05):
            continue
        d = ((o.box.cx - s.box.cx) ** 2 + (o.box.cz - s.box.cz) ** 2) ** 0.5
        if d < 1.6 and (best is None or d < best[0]):
            best = (d, o)
    if best is None:
        return None
    o = best[1]
    rx, rz = {0: (1, 0), 90: (0, -1), 180: (-1, 0), 270: (0, 1)}[pose.rotation]
    side = (s.box.cx - o.box.cx) * rx + (s.box.cz - o.box.cz) * rz
    where = "next" if abs(side) < 0.3 else ("right" if side > 0 else "left")
    return o.object_type, where


def _slice_box(m: Movable, n: int) -> Box:
    """Approximate box of the middle slice (only used for the bbox the expert record carries)."""
    return m.box
