"""Rebuild an ALFRED floor plan as a :class:`~stages.world.scene.Scene` for one trajectory.

Sources, in the order they are used:
  1. ``layouts/FloorPlanN-layout.npy``: the navigable 0.25 m grid (no layout: an error naming it);
  2. the floor plan's static objects: every objectId of a non-pickupable type in
     ``FloorPlanN-openable.json`` and in any trajectory of that floor plan (objectIds encode
     positions), each with the agent poses from which it was interacted with (used to orient it);
  3. the trajectory's own ``object_poses`` (the movable objects, ids rebuilt the way AI2-THOR
     forms them), ``object_toggles``, ``dirty_and_empty`` and ``init_action``.
Parts 1-2 are built once per floor plan and cached in memory; containment (what is in or on
what) is inferred from the boxes. Problems go to ``Scene.warnings`` or raise
:class:`~stages.errors.MtrackError`, never a silent wrong scene.
"""

from __future__ import annotations

import functools
import json
import math
import os
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stages.alfred.reader import locate
from stages.alfred.records import Trajectory
from stages.errors import MtrackError
from stages.world.objects import (
    BOTTOM,
    CENTER,
    DEFAULT_EXTENT,
    TOP,
    TYPES,
    UnknownTypeWarning,
    id_position,
    object_id,
    type_info,
    type_of_id,
)
from stages.world.render.camera import CAMERA_HEIGHT
from stages.world.scene import GRID, AgentPose, Scene, WorldObject

NAV_TURNS = {"RotateLeft": -90, "RotateRight": 90}
LOOKS = {"LookUp": -15, "LookDown": 15}
# How far (metres) a pose-derived id may be from a trajectory's id of the same type and still match.
ID_MATCH_TOL = 0.021


@dataclass
class FloorPlanIndex:
    """The part of a floor plan shared by all its trajectories (built once, then cached)."""

    floor_plan: str
    reachable: frozenset[tuple[int, int]]  # layout cells plus cells expert paths stood on
    bounds: tuple[float, float, float, float]
    static_ids: dict[str, list[tuple[float, float, int, int]]]  # id -> agent poses (x, z, rot, hor)
    pose_points: np.ndarray  # (N, 4) movable objects over all its trajectories: x, bottom y, z, half width
    sources: list[str] = field(default_factory=list)
    # (N, 6) expert camera x, y, z and the centre of the not-yet-moved movable object it interacted with
    sight_lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    agent_y: float = 0.9  # the agent's y in this floor plan (init_action's, median over its trajectories)
    # the same lines by the task_id of the trajectory they come from (for leave-one-out scenes)
    sight_lines_by_task: dict[str, np.ndarray] = field(default_factory=dict)

    def sight_lines_without(self, task_id: str | None) -> np.ndarray:
        """The sight lines of every trajectory of the floor plan except ``task_id``'s."""
        if task_id is None or task_id not in self.sight_lines_by_task:
            return self.sight_lines
        rest = [v for k, v in self.sight_lines_by_task.items() if k != task_id]
        return np.unique(np.concatenate(rest), axis=0) if rest else np.zeros((0, 6))


def _layout_path(layouts: Path, floor_plan: str, kind: str) -> Path:
    return layouts / f"{floor_plan}-{kind}"


def _walk(doc: dict) -> Iterable[tuple[dict, float, float, int, int]]:
    """(api_action, x, z, rotation, horizon) for each low action of one expert trajectory, with the
    pose dead-reckoned from init_action (expert navigation always succeeds) after that action."""
    init = doc["scene"]["init_action"]
    x, z = float(init["x"]), float(init["z"])
    rot, hor = int(round(init["rotation"])) % 360, int(round(init["horizon"]))
    for a in doc["plan"]["low_actions"]:
        api = a["api_action"]
        act = api["action"]
        if act == "MoveAhead":
            x += GRID * round(math.sin(math.radians(rot)))
            z += GRID * round(math.cos(math.radians(rot)))
        elif act in NAV_TURNS:
            rot = (rot + NAV_TURNS[act]) % 360
        elif act in LOOKS:
            hor += LOOKS[act]
        yield api, x, z, rot, hor


def _expert_poses(doc: dict, cells: set[tuple[int, int]] | None = None) -> Iterable[tuple[str, tuple[float, float, int, int]]]:
    """(objectId, agent pose) for each interaction of one expert trajectory; the cells it stands
    on go to ``cells``."""
    init = doc["scene"]["init_action"]
    if cells is not None:
        cells.add((round(float(init["x"]) / GRID), round(float(init["z"]) / GRID)))
    for api, x, z, rot, hor in _walk(doc):
        act = api["action"]
        if act == "MoveAhead":
            if cells is not None:
                cells.add((round(x / GRID), round(z / GRID)))
        elif act not in NAV_TURNS and act not in LOOKS:
            for key in ("objectId", "receptacleObjectId"):
                oid = api.get(key)
                if oid:
                    yield oid, (x, z, rot, hor)


def _sight_lines(doc: dict, with_moved: bool = False) -> Iterable:
    """(camera x, y, z, target centre x, y, z) for each interaction of one expert trajectory with a
    movable object it has not moved yet (AI2-THOR only lets the expert act on what it sees, so
    that line of sight was clear); the target's centre is its id's pivot placed by its type's anchor.
    ``with_moved``: each line comes with the ids the trajectory had moved before it."""
    y = float(doc["scene"]["init_action"].get("y", 0.9)) + CAMERA_HEIGHT
    moved: set[str] = set()
    for api, x, z, _, _ in _walk(doc):
        act = api["action"]
        if act == "MoveAhead" or act in NAV_TURNS or act in LOOKS:
            continue
        oid = api.get("receptacleObjectId") if act == "PutObject" else api.get("objectId")
        info = TYPES.get(type_of_id(oid)) if isinstance(oid, str) else None
        if info is not None and info.pickupable and "Sliced_" not in oid and oid not in moved:
            try:
                pos = id_position(oid)
            except ValueError:
                pos = None
            if pos is not None:
                c = _center_from_anchor(pos, np.asarray(info.extent, dtype=np.float64), info.anchor)
                line = (x, y, z, float(c[0]), float(c[1]), float(c[2]))
                yield (line, frozenset(moved)) if with_moved else line
        if act in ("PickupObject", "SliceObject") and isinstance(api.get("objectId"), str):
            moved.add(api["objectId"])


@functools.lru_cache(maxsize=64)
def floor_plan_index(json_dir: str, layouts_dir: str, floor_plan: str, scene_num: int) -> FloorPlanIndex:
    """Build (once) the shared part of ``floor_plan`` from its layout files and all its trajectories."""
    layouts = Path(layouts_dir)
    lay = _layout_path(layouts, floor_plan, "layout.npy")
    if not lay.is_file():
        raise MtrackError(f"{lay}: no layout for floor plan '{floor_plan}' (field 'scene.floor_plan')")
    try:
        cells = np.load(lay)
    except (OSError, ValueError) as exc:
        raise MtrackError(f"{lay}: not a readable layout array ({exc})") from exc
    if cells.ndim != 2 or cells.shape[1] != 2 or len(cells) == 0:
        raise MtrackError(f"{lay}: expected an (N, 2) array of x, z grid positions, got shape {cells.shape}")
    layout_cells = {(round(float(x) / GRID), round(float(z) / GRID)) for x, z in cells}
    # ALFRED's layouts are conservative: about half of the expert paths step one cell beyond them
    # (AI2-THOR's own reachability is finer). Cells an expert of this floor plan stood on are
    # navigable by demonstration, so the grid is the layout plus those cells.
    expert_cells: set[tuple[int, int]] = set()

    static: dict[str, list[tuple[float, float, int, int]]] = {}
    opn = _layout_path(layouts, floor_plan, "openable.json")
    sources = [str(lay)]
    if opn.is_file():
        sources.append(str(opn))
        try:
            doc = json.loads(opn.read_text())
        except json.JSONDecodeError as exc:
            raise MtrackError(f"{opn}: not valid JSON (line {exc.lineno}: {exc.msg})") from exc
        for oid, pose in doc.items():
            if isinstance(pose, list) and len(pose) == 4:
                static.setdefault(oid, []).append((float(pose[0]), float(pose[1]), int(pose[2]) % 360, int(pose[3])))
            else:
                static.setdefault(oid, [])
    points: list[tuple[float, float, float]] = []
    by_task: dict[str, list[tuple[float, ...]]] = {}  # sight lines by the task_id they come from
    agent_ys: list[float] = []
    for tp in sorted(Path(json_dir).glob(f"*/*-{scene_num}/*/traj_data.json")):
        try:
            doc = json.loads(tp.read_bytes())
        except (OSError, json.JSONDecodeError):
            continue  # a broken trajectory is reported when it is itself loaded
        if doc.get("scene", {}).get("floor_plan") != floor_plan:
            continue
        for op in doc["scene"].get("object_poses", []):
            p = op["position"]
            info = TYPES.get(op["objectName"].split("_", 1)[0])
            ext = info.extent if info is not None else (0.2, 0.2, 0.2)
            yb = p["y"] - (ext[1] / 2 if info is not None and info.anchor == CENTER else 0.0)
            points.append((p["x"], yb, p["z"], max(ext[0], ext[2]) / 2))
        by_task.setdefault(str(doc.get("task_id", tp.parent.name)), []).extend(_sight_lines(doc))
        agent_ys.append(float(doc["scene"]["init_action"].get("y", 0.9)))
        for oid, pose in _expert_poses(doc, expert_cells):
            t = type_of_id(oid)
            info = TYPES.get(t)
            if info is not None and info.pickupable:
                continue
            static.setdefault(oid, []).append(pose)
    reachable = frozenset(layout_cells | expert_cells)
    allc = np.array(sorted(reachable), dtype=np.float64) * GRID
    xs, zs = allc[:, 0], allc[:, 1]
    margin = GRID * 1.5
    bounds = (float(xs.min()) - margin, float(xs.max()) + margin, float(zs.min()) - margin, float(zs.max()) + margin)
    # Static objects just outside the navigable area (counters along walls) widen the room.
    for oid in static:
        try:
            x, _, z = id_position(oid)
        except ValueError:
            continue
        bounds = (min(bounds[0], x - 0.3), max(bounds[1], x + 0.3), min(bounds[2], z - 0.3), max(bounds[3], z + 0.3))
    pts = np.unique(np.round(np.asarray(points, dtype=np.float64).reshape(-1, 4), 3), axis=0)
    def unique_lines(ls: list[tuple[float, ...]]) -> np.ndarray:
        return np.unique(np.round(np.asarray(ls, dtype=np.float64).reshape(-1, 6), 3), axis=0)

    sight = unique_lines([line for ls in by_task.values() for line in ls])
    agent_y = float(np.median(agent_ys)) if agent_ys else 0.9
    return FloorPlanIndex(floor_plan, reachable, bounds, static, pts, sources, sight, agent_y,
                          {k: unique_lines(v) for k, v in by_task.items()})


def _oriented_extent(info_extent: tuple[float, float, float], yaw: float) -> np.ndarray:
    """The axis-aligned extent of a box turned by ``yaw`` degrees about y (90-degree steps swap x/z)."""
    sx, sy, sz = info_extent
    r = math.radians(yaw)
    c, s = abs(math.cos(r)), abs(math.sin(r))
    return np.array([sx * c + sz * s, sy, sx * s + sz * c])


def _center_from_anchor(pos: tuple[float, float, float], size: np.ndarray, anchor: str) -> np.ndarray:
    x, y, z = pos
    if anchor == BOTTOM:
        y = y + size[1] / 2
    elif anchor == TOP:
        y = y - size[1] / 2
    return np.array([x, y, z], dtype=np.float64)


def _static_yaw(poses: list[tuple[float, float, int, int]]) -> float:
    """Orientation of a static object: its long side faces the agent that interacted with it."""
    if not poses:
        return 0.0
    rot = poses[0][2] % 180
    return 90.0 if rot == 90 else 0.0


def _surface_top(obj: WorldObject, pts: np.ndarray) -> float | None:
    """Height of a floor-standing surface from the movable objects seen resting on it."""
    if len(pts) == 0:
        return None
    lo, hi = obj.lo, obj.hi
    inside = (pts[:, 0] >= lo[0] - 0.05) & (pts[:, 0] <= hi[0] + 0.05) & (pts[:, 2] >= lo[2] - 0.05) & (pts[:, 2] <= hi[2] + 0.05)
    ys = pts[inside, 1]
    ys = ys[(ys > 0.2) & (ys < 2.2)]
    if len(ys) == 0:
        return None
    return float(np.median(ys[ys <= np.percentile(ys, 30) + 0.05]))


SURFACE_TYPES = frozenset({"ArmChair", "Bed", "Cart", "CoffeeTable", "Desk", "DiningTable", "Dresser", "Ottoman",
                           "SideTable", "Sofa", "TVStand", "Toilet"})


def _make_static(oid: str, poses: list[tuple[float, float, int, int]], pts: np.ndarray) -> WorldObject:
    t = type_of_id(oid)
    info = type_info(t)
    pos = id_position(oid)
    if t in ("Sink", "SinkBasin") and pos[1] < 0.3:
        # Pedestal sinks have their pivot on the floor; their rim is at a standard height.
        pos = (pos[0], 0.85, pos[2])
    if t == "SinkBasin":
        # The basin's id carries its parent's position (the rim); the basin sits just below it.
        pos = (pos[0], pos[1] - 0.12, pos[2])
    size = _oriented_extent(info.extent, _static_yaw(poses))
    anchor = info.anchor
    if t in ("Bathtub", "BathtubBasin"):
        # Tubs stand on the floor whatever their id's y (which is often the rim or even negative);
        # their contents lie at 0.05-0.3 m.
        pos, anchor = (pos[0], 0.0, pos[2]), BOTTOM
        size = np.array([size[0], 0.5 if t == "BathtubBasin" else 0.55, size[2]])
    if anchor == BOTTOM and t in SURFACE_TYPES and t != "Bed" and pos[1] > 0.3:
        # Some floor plans' furniture ids carry the top of the object, not its foot.
        size = np.array([size[0], min(size[1], pos[1]), size[2]])
        anchor = TOP
    if t == "CounterTop" and len(pts):
        # The counter's surface: where the objects over its footprint rest, if just below its id.
        lo, hi = pos[0] - size[0] / 2, pos[0] + size[0] / 2
        zlo, zhi = pos[2] - size[2] / 2, pos[2] + size[2] / 2
        on = (pts[:, 0] >= lo) & (pts[:, 0] <= hi) & (pts[:, 2] >= zlo) & (pts[:, 2] <= zhi)
        ys = pts[on, 1]
        ys = ys[(ys >= pos[1] - 0.45) & (ys <= pos[1] + 0.05)]
        if len(ys) >= 3:
            pos = (pos[0], float(np.percentile(ys, 10)), pos[2])
    center = _center_from_anchor(pos, size, anchor)
    if t in FRONT_PIVOTED and poses and center[1] - size[1] / 2 < WALL_CABINET:
        # The id sits on the door's plane: the box goes back from it, away from the agent.
        x, z = float(np.mean([p[0] for p in poses])), float(np.mean([p[1] for p in poses]))
        axis = 0 if poses[0][2] % 180 == 90 else 2
        away = center[axis] - (x if axis == 0 else z)
        if abs(away) > 1e-6:
            center[axis] += math.copysign(size[axis] / 2, away)
    obj = WorldObject(object_id=oid, object_type=t, center=center, size=size, pickupable=info.pickupable,
                      receptacle=info.receptacle, openable=info.openable, toggleable=info.toggleable,
                      sliceable=info.sliceable, static=True)
    if t in SURFACE_TYPES and anchor == BOTTOM:
        top = _surface_top(obj, pts)
        if top is not None and pos[1] + 0.15 < top <= pos[1] + 1.3 * info.extent[1]:
            obj.size = np.array([size[0], top - pos[1], size[2]])
            obj.center = np.array([pos[0], pos[1] + obj.size[1] / 2, pos[2]])
    return obj


# Openables whose objectId (AI2-THOR's pivot) lies on their front, the plane of the door: base cabinets
# (those standing below WALL_CABINET m; wall cabinets' boxes stay centred on their ids).
FRONT_PIVOTED = frozenset({"Cabinet"})
WALL_CABINET = 1.0

LONG_SURFACES = frozenset({"CounterTop", "DiningTable", "Desk", "Dresser", "TVStand"})


def _reach_from_interactions(objs: dict[str, WorldObject], poses: dict[str, list[tuple[float, float, int, int]]]) -> None:
    """Long surfaces (an L-shaped counter is one object) reach every spot an expert of this floor
    plan interacted with them from: grow the footprint to the point 0.55 m ahead of each such
    agent pose when our box is more than 1 m from it."""
    for oid, o in objs.items():
        if o.object_type not in LONG_SURFACES:
            continue
        for x, z, rot, _ in poses.get(oid, []):
            lo, hi = o.lo, o.hi
            dx = max(lo[0] - x, x - hi[0], 0.0)
            dz = max(lo[2] - z, z - hi[2], 0.0)
            if math.hypot(dx, dz) <= 1.0:
                continue
            px = x + 0.55 * round(math.sin(math.radians(rot)))
            pz = z + 0.55 * round(math.cos(math.radians(rot)))
            nlo = np.array([min(lo[0], px), lo[1], min(lo[2], pz)])
            nhi = np.array([max(hi[0], px), hi[1], max(hi[2], pz)])
            o.center, o.size = (nlo + nhi) / 2, nhi - nlo


def _merge_duplicates(objs: dict[str, WorldObject], uses: dict[str, int]) -> dict[str, str]:
    """Ids of one type within 1 cm of each other are one object (files disagree in the last digit,
    e.g. ``Ottoman|-00.58|+00.01|+01.05`` and ``...|+00.00|...``): keep the most used, alias the rest."""
    aliases: dict[str, str] = {}
    by_type: dict[str, list[str]] = {}
    for oid, o in objs.items():
        by_type.setdefault(o.object_type, []).append(oid)
    for ids in by_type.values():
        ids.sort(key=lambda k: (-uses.get(k, 0), k))
        for i, a in enumerate(ids):
            if a in aliases:
                continue
            pa = np.array(id_position(a))
            for b in ids[i + 1:]:
                if b not in aliases and np.abs(np.array(id_position(b)) - pa).max() <= 0.011:
                    aliases[b] = a
    for b in aliases:
        del objs[b]
    return aliases


@functools.lru_cache(maxsize=64)
def _static_objects(json_dir: str, layouts_dir: str, floor_plan: str, scene_num: int,
                    leave_out: str | None = None) -> tuple[dict[str, WorldObject], tuple[str, ...], dict[str, str]]:
    """The floor plan's fixtures; ``leave_out``: a task_id whose sight lines are not used."""
    idx = floor_plan_index(json_dir, layouts_dir, floor_plan, scene_num)
    objs: dict[str, WorldObject] = {}
    problems: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnknownTypeWarning)
        for oid, poses in sorted(idx.static_ids.items()):
            try:
                objs[oid] = _make_static(oid, poses, idx.pose_points)
            except ValueError as exc:
                problems.append(f"{floor_plan}: objectId '{oid}' cannot be placed ({exc})")
        # A basin implies its sink / bathtub (the parent part carries the faucet-side geometry).
        for oid in list(objs):
            parts = oid.split("|")
            if len(parts) == 5 and parts[4] in ("SinkBasin", "BathtubBasin"):
                root = "|".join(parts[:4])
                if root not in objs:
                    objs[root] = _make_static(root, idx.static_ids.get(oid, []), idx.pose_points)
    del caught  # type_info warns once per process; say it for every floor plan instead
    problems += [_unknown_type(floor_plan, o.object_type, f"objectId '{k}'")
                 for k, o in objs.items() if o.object_type not in TYPES]
    aliases = _merge_duplicates(objs, {k: len(v) for k, v in idx.static_ids.items()})
    separate_overlaps(objs, static=True)
    _reach_from_interactions(objs, idx.static_ids)
    _cut_sinks_out_of_counters(objs)
    _end_cabinets_below_basins(objs)
    _open_up_furniture(objs)
    _stand_appliances_on_surfaces(objs)
    _stand_faucets_on_sinks(objs)
    # Where the movable objects stand (just above their bottoms) over all the floor plan's trajectories.
    keep = idx.pose_points[:, :3] + np.array([0.0, 0.01, 0.0]) if len(idx.pose_points) else None
    _clear_sight_lines(objs, idx.sight_lines_without(leave_out), keep=keep)
    _clear_sight_lines(objs, _fixture_sight_lines(objs, idx.static_ids, idx.agent_y), skip_in_openable=False, keep=keep)
    for o in objs.values():
        o.size = np.maximum(o.size, 0.01)  # never an inverted box
    for i, oid in enumerate(sorted(objs)):
        objs[oid].appearance = i
    return objs, tuple(problems), aliases


FURNITURE_WITH_DRAWERS = frozenset({"Dresser", "Desk", "SideTable", "TVStand", "CoffeeTable", "Cart", "DiningTable",
                                    "CounterTop", "Shelf"})


def _overlaps(a: WorldObject, b: WorldObject) -> bool:
    return bool(np.all(a.lo < b.hi) and np.all(b.lo < a.hi))


def _open_up_furniture(objs: dict[str, WorldObject]) -> None:
    """Drawers and cabinets are parts of dressers and desks; a solid furniture box would hide
    them. Furniture that holds any reduces to its top slab (what things are put on); stove
    burners sit on top of the counter around them."""
    parts = [o for o in objs.values() if o.object_type in ("Drawer", "Cabinet", "Safe")]
    for f in objs.values():
        if f.object_type in FURNITURE_WITH_DRAWERS and f.object_type != "CounterTop" and any(_overlaps(f, d) for d in parts):
            top = f.hi[1]
            h = min(0.05, f.size[1])
            f.center = np.array([f.center[0], top - h / 2, f.center[2]])
            f.size = np.array([f.size[0], h, f.size[2]])
    counters = [o for o in objs.values() if o.object_type == "CounterTop"]
    for b in objs.values():
        if b.object_type != "StoveBurner":
            continue
        for c in counters:
            if _overlaps(b, c) and b.lo[1] < c.hi[1]:
                b.center = b.center + np.array([0.0, c.hi[1] - b.lo[1] + 0.001, 0.0])


def _segment_interval(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, axes=(0, 1, 2)) -> tuple[float, float] | None:
    """The parameter range [t0, t1] within [0, 1] where a + t (b - a) lies inside the slabs of ``axes``."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for k in axes:
        if abs(d[k]) < 1e-12:
            if not lo[k] < a[k] < hi[k]:
                return None
            continue
        u, v = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
        if t0 >= t1:
            return None
    return t0, t1


def _fixture_sight_lines(objs: dict[str, WorldObject], poses: dict[str, list[tuple[float, float, int, int]]],
                         agent_y: float) -> np.ndarray:
    """(N, 6) lines from each pose an expert (or ALFRED's openable list) used a fixture from to the middle
    of the fixture's face towards it (its height's middle): that face was in sight."""
    rows = []
    for oid in sorted(poses):
        o = objs.get(oid)
        if o is None:
            continue
        for x, z, _, _ in sorted(set(poses[oid])):
            cam = np.array([x, agent_y + CAMERA_HEIGHT, z])
            aim = np.clip(cam, o.lo, o.hi)
            aim[1] = o.center[1]
            rows.append((*cam, *aim))
    return np.asarray(rows, dtype=np.float64).reshape(-1, 6)


def _clear_sight_lines(objs: dict[str, WorldObject], lines: np.ndarray, max_cut: float = 0.5,
                       skip_in_openable: bool = True, keep: np.ndarray | None = None) -> None:
    """Every expert interaction saw its target: a fixture's box that the line from the expert's camera
    to a not-yet-moved target crosses is too big there (boxes fill the gaps of AI2-THOR's meshes:
    the space under a shelf, a cabinet's underside). Cut it back from a side, or its bottom up,
    whichever frees the line at the least share of the box, at most ``max_cut``, and never so that one
    of the points ``keep`` (where the floor plan's movable objects stand) falls out of an open-topped
    holder: a garbage can or a basin goes on holding what the trajectories put in it (an openable's
    contents are seen only once it is open, and its box is often what wrongly covers a shelf below).
    A target inside an openable (whose contents move when it opens) or inside the crossing box itself
    says nothing."""
    fixtures = [objs[k] for k in sorted(objs)]
    if not fixtures or len(lines) == 0:
        return
    openable = np.array([o.openable for o in fixtures])
    los = np.array([o.lo for o in fixtures])
    his = np.array([o.hi for o in fixtures])
    for row in lines:
        cam, tgt = row[:3], row[3:]
        holds = np.all(los <= tgt, axis=1) & np.all(tgt <= his, axis=1)
        if skip_in_openable and (holds & openable).any():
            continue
        ray = tgt - cam
        length = float(np.linalg.norm(ray))
        if length < 0.05:
            continue
        end = tgt - ray * (0.02 / length)  # stop short of the target itself
        # Slab test of the segment against every box at once; the few it crosses are cut one by one.
        d = np.where(np.abs(end - cam) < 1e-12, 1e-12, end - cam)
        u, v = (los - cam) / d, (his - cam) / d
        t0 = np.maximum(np.minimum(u, v).max(axis=1), 0.0)
        t1 = np.minimum(np.maximum(u, v).min(axis=1), 1.0)
        for i in np.flatnonzero((t0 < t1) & ~holds):
            o = fixtures[i]
            lo, hi = o.lo, o.hi
            if _segment_interval(cam, end, lo, hi) is None:
                continue
            held = None
            if keep is not None and len(keep) and not o.openable:
                held = keep[np.all((keep >= lo) & (keep <= hi), axis=1)]
            best = None
            for k, side in ((0, 0), (0, 1), (2, 0), (2, 1), (1, 0)):
                others = tuple(j for j in (0, 1, 2) if j != k)
                iv = _segment_interval(cam, end, lo, hi, others)
                if iv is None:
                    continue
                ka = cam[k] + iv[0] * (end[k] - cam[k])
                kb = cam[k] + iv[1] * (end[k] - cam[k])
                if side == 0:
                    new = min(max(ka, kb), hi[k]) + 0.005
                    cut = new - lo[k]
                else:
                    new = max(min(ka, kb), lo[k]) - 0.005
                    cut = hi[k] - new
                frac = cut / max(o.size[k], 1e-9)
                if held is not None and len(held) and (held[:, k] < new if side == 0 else held[:, k] > new).any():
                    continue  # it would no longer hold what stands in it
                if frac < 1.0 and (best is None or frac < best[0]):
                    best = (frac, k, side, new)
            if best is None or best[0] > max_cut:
                continue
            _, k, side, new = best
            lo, hi = lo.copy(), hi.copy()
            (lo if side == 0 else hi)[k] = new
            o.center, o.size = (lo + hi) / 2, hi - lo
            los[i], his[i] = lo, hi


def _unknown_type(where, object_type: str, what: str) -> str:
    """The warning for a type the extent table lacks (it gets the default box)."""
    return f"{where}: unknown object type '{object_type}' ({what}): default extent {DEFAULT_EXTENT} m"


def _stand_faucets_on_sinks(objs: dict[str, WorldObject], reach: float = 0.6) -> None:
    """A faucet stands on the sink or tub it serves: its box reaches down to the rim of the
    nearest one below it (wall-mounted faucets have their id well above the rim)."""
    sinks = [o for o in objs.values() if o.object_type in ("Sink", "Bathtub")]
    for f in objs.values():
        if f.object_type != "Faucet" or not sinks:
            continue
        below = [s for s in sinks if s.hi[1] < f.lo[1]]
        if not below:
            continue
        def floor_distance(s: WorldObject, f: WorldObject = f) -> float:
            return float(np.hypot(*(s.center[[0, 2]] - f.center[[0, 2]])))

        s = min(below, key=floor_distance)
        if floor_distance(s) > reach:
            continue
        lo, hi = f.lo.copy(), f.hi.copy()
        lo[1] = s.hi[1]
        f.center, f.size = (lo + hi) / 2, hi - lo


# Countertop appliances: they stand on the surface under them.
APPLIANCES = frozenset({"Microwave", "CoffeeMachine", "Toaster"})


def _stand_appliances_on_surfaces(objs: dict[str, WorldObject]) -> None:
    """An appliance whose box bottom is sunk into the top of the surface under its centre stands
    on that top instead: AI2-THOR's objects do not interpenetrate, and what is put into a sunk
    microwave would be hidden inside the table."""
    surfaces = [o for o in objs.values() if o.receptacle and o.object_type not in APPLIANCES
                and not (TYPES.get(o.object_type) is not None and TYPES[o.object_type].contained)]
    for a in objs.values():
        if a.object_type not in APPLIANCES:
            continue
        c, bottom = a.center, a.lo[1]
        lift = 0.0
        for s in surfaces:
            lo, hi = s.lo, s.hi
            if lo[0] <= c[0] <= hi[0] and lo[2] <= c[2] <= hi[2] and lo[1] - 1e-6 <= bottom < hi[1] < a.hi[1]:
                lift = max(lift, hi[1] - bottom)
        if lift > 0.0:
            a.center = a.center + np.array([0.0, lift + 0.001, 0.0])


def _end_cabinets_below_basins(objs: dict[str, WorldObject]) -> None:
    """A vanity cabinet under a sink ends where the basin begins: its box top comes down to the
    basin's floor, so what lies in the basin is not inside the cabinet; a drawer there (too shallow
    to cut) goes down below the basin's floor instead."""
    basins = [o for o in objs.values() if o.object_type == "SinkBasin"]
    for c in objs.values():
        if c.object_type not in ("Cabinet", "Drawer"):
            continue
        for b in basins:
            lo, hi = c.lo.copy(), c.hi.copy()
            if not (b.lo[0] < hi[0] and lo[0] < b.hi[0] and b.lo[2] < hi[2] and lo[2] < b.hi[2]):
                continue
            if c.object_type == "Cabinet" and lo[1] + 0.2 < b.lo[1] < hi[1]:
                hi[1] = b.lo[1]
                c.center, c.size = (lo + hi) / 2, hi - lo
            elif c.object_type == "Drawer" and lo[1] < b.lo[1] < hi[1] and hi[1] - b.lo[1] <= lo[1]:
                # A vanity drawer is below the basin, not around its floor: it goes down by the overlap.
                c.center = c.center - np.array([0.0, hi[1] - b.lo[1], 0.0])


def _cut_sinks_out_of_counters(objs: dict[str, WorldObject]) -> None:
    """A counter is one box, but AI2-THOR's counters have a hole for the sink; keep the largest
    part of the counter that does not cover a sink, so the sink and its contents can be seen."""
    sinks = [o for o in objs.values() if o.object_type in ("Sink", "SinkBasin")]
    for c in objs.values():
        if c.object_type != "CounterTop":
            continue
        for s in sinks:
            lo, hi = c.lo.copy(), c.hi.copy()
            slo, shi = s.lo, s.hi
            if slo[0] >= hi[0] or shi[0] <= lo[0] or slo[2] >= hi[2] or shi[2] <= lo[2]:
                continue
            # Candidate boxes: the counter left / right of the sink along x, or before / behind along z.
            cands = [(lo[0], slo[0], lo[2], hi[2]), (shi[0], hi[0], lo[2], hi[2]),
                     (lo[0], hi[0], lo[2], slo[2]), (lo[0], hi[0], shi[2], hi[2])]
            best = max(cands, key=lambda b: max(b[1] - b[0], 0) * max(b[3] - b[2], 0))
            if (best[1] - best[0]) < 0.1 or (best[3] - best[2]) < 0.1:
                continue
            c.center = np.array([(best[0] + best[1]) / 2, c.center[1], (best[2] + best[3]) / 2])
            c.size = np.array([best[1] - best[0], c.size[1], best[3] - best[2]])


def _resolve_root(alfred_root: str | os.PathLike | None, traj: Trajectory) -> tuple[Path, Path]:
    if alfred_root is None:
        # traj_data.json lives at <root>/json_2.1.0/<split>/<task>/<trial>/traj_data.json
        alfred_root = Path(traj.path).parents[4]
    root = locate(alfred_root)
    if root.layouts_dir is None:
        raise MtrackError(f"{root.root}: no layouts/ directory (needed for floor plan '{traj.scene.floor_plan}')")
    return root.json_dir, root.layouts_dir


def load_alfred_scene(traj: Trajectory, alfred_root: str | os.PathLike | None = None,
                      own_sight_lines: bool = True) -> Scene:
    """The scene of ``traj``: its floor plan (cached) with its own objects, toggles and start pose.

    ``own_sight_lines=False`` builds it without the lines of sight of ``traj``'s own expert (only
    the other trajectories' cut the floor plan's boxes, and none cut its movables): a leave-one-out
    scene, to measure how far the reconstruction holds for a trajectory it has not seen.
    """
    json_dir, layouts_dir = _resolve_root(alfred_root, traj)
    fp = traj.scene.floor_plan
    idx = floor_plan_index(str(json_dir), str(layouts_dir), fp, traj.scene.scene_num)
    leave_out = None if own_sight_lines else traj.task_id
    statics, problems, aliases = _static_objects(str(json_dir), str(layouts_dir), fp, traj.scene.scene_num, leave_out)
    objects = {k: _copy_obj(v) for k, v in statics.items()}
    scene_warnings = list(problems)

    # Movable objects from the trajectory's own poses (duplicates of one name are separate copies).
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnknownTypeWarning)
        for op in traj.scene.object_poses:
            t = op.object_type
            if t not in TYPES:
                # Said here as well as by type_info's warning (which Python shows once per process).
                scene_warnings.append(_unknown_type(traj.path, t, f"object pose '{op.object_name}'"))
            info = type_info(t)
            oid = object_id(t, *op.position)
            if oid in objects:
                scene_warnings.append(f"{traj.path}: two objects share objectId '{oid}' (field 'scene.object_poses'); kept the first")
                continue
            size = _oriented_extent(info.extent, op.rotation[1])
            objects[oid] = WorldObject(
                object_id=oid, object_type=t, center=_center_from_anchor(op.position, size, info.anchor), size=size,
                pickupable=info.pickupable or not info.static, receptacle=info.receptacle, openable=info.openable,
                toggleable=info.toggleable, sliceable=info.sliceable, static=False,
                appearance=len(objects), yaw=float(op.rotation[1]),
            )
    del caught  # unknown types are reported above, once per scene

    # Every objectId the trajectory uses must be in the scene: match small rounding differences
    # by type and position; anything else is placed at its id position with a warning.
    for oid in _trajectory_ids(traj):
        if oid in objects or oid in aliases:
            continue
        t = type_of_id(oid)
        if "Sliced_" in oid:
            continue  # pieces appear when their parent is sliced
        try:
            pos = np.array(id_position(oid))
        except ValueError:
            raise MtrackError(f"{traj.path}: objectId '{oid}' cannot be placed (field 'plan.low_actions')") from None
        best = None
        for k, o in objects.items():
            if o.object_type == t and not o.static:
                ip = np.array(id_position(k))
                d = float(np.abs(ip - pos).max())
                if d <= ID_MATCH_TOL and (best is None or d < best[0]):
                    best = (d, k)
        if best is not None:
            o = objects.pop(best[1])
            o.object_id = oid
            objects[oid] = o
            continue
        info = type_info(t, warn=False)
        size = np.array(info.extent, dtype=np.float64)
        objects[oid] = WorldObject(object_id=oid, object_type=t, center=_center_from_anchor(tuple(pos), size, info.anchor),
                                   size=size, pickupable=info.pickupable, receptacle=info.receptacle,
                                   openable=info.openable, toggleable=info.toggleable, sliceable=info.sliceable,
                                   static=info.static, appearance=len(objects))
        scene_warnings.append(f"{traj.path}: objectId '{oid}' is in no object pose or layout; placed at its id position")

    # States: AI2-THOR's defaults, toggles by type, dirty_and_empty, then containment.
    for o in objects.values():
        o.is_open = type_info(o.object_type, warn=False).starts_open
    for tog in traj.scene.object_toggles:
        t = tog.get("objectType")
        for o in objects.values():
            if o.object_type == t and o.toggleable:
                o.is_on = bool(tog.get("isOn", False))
    if traj.scene.dirty_and_empty:
        for o in objects.values():
            if type_info(o.object_type, warn=False).dirtyable:
                o.is_dirty = True
    lift_above_floor(objects)
    grow_tubs_to_what_lies_at_their_floor(objects)
    infer_containment(objects)
    lower_containers_to_contents(objects)
    _free_what_is_taken_from_closed(objects, traj, aliases)
    separate_overlaps(objects)
    if own_sight_lines:
        _clear_trajectory_sight_lines(objects, traj, aliases)
    clear_furniture_from_objects(objects)
    open_tables_above_what_stands_under(objects)
    basins_hold_what_lies_in_sinks(objects)
    settle_unsupported(objects)

    init = traj.scene.init_action
    start = AgentPose(x=float(init["x"]), z=float(init["z"]), rotation=int(round(float(init["rotation"]))) % 360,
                      horizon=int(round(float(init["horizon"]))), y=float(init.get("y", 0.9)))
    if (round(start.x / GRID), round(start.z / GRID)) not in idx.reachable:
        scene_warnings.append(f"{traj.path}: init_action ({start.x}, {start.z}) is not a reachable grid cell")
    # The walls enclose every object (static ones near walls, movable ones on wall shelves).
    bounds = list(idx.bounds)
    for o in objects.values():
        lo, hi = o.lo, o.hi
        bounds = [min(bounds[0], lo[0] - 0.05), max(bounds[1], hi[0] + 0.05),
                  min(bounds[2], lo[2] - 0.05), max(bounds[3], hi[2] + 0.05)]
    return Scene(floor_plan=fp, reachable=set(idx.reachable), objects=objects, bounds=tuple(bounds), start=start,
                 warnings=scene_warnings, aliases=dict(aliases))


def _free_what_is_taken_from_closed(objects: dict[str, WorldObject], traj: Trajectory,
                                    aliases: dict[str, str]) -> None:
    """An object the trajectory picks up (or slices) before it ever opens the closed container our
    boxes put it in is not in that container (AI2-THOR does not let anything be taken out of a closed one):
    it is freed, and the container's box is then cut back from it like any furniture."""
    opened: set[str] = set()
    for a in traj.low_actions:
        oid = aliases.get(a.object_id, a.object_id) if a.object_id else None
        if a.action == "OpenObject" and oid:
            opened.add(oid)
        elif a.action in ("PickupObject", "SliceObject") and oid:
            if "Sliced_" in oid:
                oid = "|".join(oid.split("|")[:4])  # a piece was in whatever its whole was in
            o = objects.get(oid)
            if o is None:
                continue
            p = objects.get(o.parent) if o.parent else None
            if p is not None and p.static and p.openable and not p.is_open and p.object_id not in opened:
                o.parent = None


def _clear_trajectory_sight_lines(objects: dict[str, WorldObject], traj: Trajectory, aliases: dict[str, str]) -> None:
    """The trajectory's own interactions saw their targets past its movable objects too: a movable box
    (not yet moved) that crosses such a line is cut back like a fixture's (our typical extents are
    bigger than many a statue or bottle). What the trajectory handles itself, and what holds
    something, keep their boxes (they are to be seen, or to go on holding)."""
    doc = {"scene": {"init_action": traj.scene.init_action},
           "plan": {"low_actions": [{"api_action": a.api} for a in traj.low_actions]}}
    handled = {aliases.get(i, i) for i in _trajectory_ids(traj)}
    holders = {o.parent for o in objects.values() if o.parent}
    for line, moved in _sight_lines(doc, with_moved=True):
        moved = {aliases.get(m, m) for m in moved}
        movables = {k: o for k, o in objects.items() if not o.static and k not in moved and o.parent not in moved
                    and k not in handled and k not in holders}
        _clear_sight_lines(movables, np.asarray([line], dtype=np.float64))


def _copy_obj(o: WorldObject) -> WorldObject:
    import copy

    c = copy.copy(o)
    c.center = o.center.copy()
    c.size = o.size.copy()
    return c


def _trajectory_ids(traj: Trajectory) -> list[str]:
    out: dict[str, None] = {}
    for a in traj.low_actions:
        for oid in (a.object_id, a.receptacle_object_id):
            if oid:
                out.setdefault(oid, None)
    return list(out)


def separate_overlaps(objects: dict[str, WorldObject], min_scale: float = 0.4, static: bool = False) -> None:
    """Shrink movable objects whose boxes interpenetrate until they only touch.

    AI2-THOR's physics never lets two objects overlap, so an overlap means our typical extents
    are too big for where the poses put them (a knife beside a lettuce); shrinking along the axis
    on which they are furthest apart keeps every position and lets each be seen. With
    ``static=True`` the same goes for furniture of one type (two side-by-side cabinets)."""
    mov = [o for o in objects.values() if o.static == static]
    for i, a in enumerate(mov):
        for b in mov[i + 1:]:
            if a.parent == b.object_id or b.parent == a.object_id:
                continue  # an apple in a bowl is meant to be inside it
            if static and a.object_type != b.object_type:
                continue  # a drawer in a dresser, a sink in a counter: parts, not collisions
            if np.any(np.minimum(a.hi, b.hi) <= np.maximum(a.lo, b.lo)):
                continue
            # Shrink along the horizontal axis on which the centres are furthest apart
            # (relative to the sizes), just enough for the boxes to touch.
            d = np.abs(a.center - b.center)
            half_sum = (a.size + b.size) / 2
            axis = 0 if d[0] / half_sum[0] >= d[2] / half_sum[2] else 2
            scale = max(d[axis] / half_sum[axis], min_scale)
            for o in (a, b):
                o.size = o.size.copy()
                o.size[axis] *= scale


def clear_furniture_from_objects(objects: dict[str, WorldObject], min_keep: float = 0.35) -> None:
    """Cut furniture boxes back where they run into (or, for counters, sinks, drawers and shelves,
    hang over) a movable object or a free-standing receptacle that is not on or in them.

    AI2-THOR's objects never interpenetrate, so a cabinet box that holds part of a cup standing in
    the neighbouring cabinet (one interior, two doors), or a drawer box around what lies in the
    drawer below it, is too big there. Each such static box shrinks, from the side that costs it
    least volume, just enough to clear the object, unless less than ``min_keep`` of it would stay."""
    statics = [o for o in objects.values() if o.static]
    if not statics:
        return
    # The furniture boxes as arrays: a vectorised pre-test per object, then the exact rule on the
    # few candidates (rows are refreshed after each cut).
    s_lo = np.array([s.lo for s in statics])
    s_hi = np.array([s.hi for s in statics])
    hangs = np.array([_hangs_over(s) for s in statics])
    for o in objects.values():
        if (o.static and o.object_type not in FREE_STANDING) or o.removed:
            continue
        keep = _support_chain(objects, o)
        olo, ohi = o.lo, o.hi
        foot = (s_lo[:, 0] < ohi[0]) & (olo[0] < s_hi[:, 0]) & (s_lo[:, 2] < ohi[2]) & (olo[2] < s_hi[:, 2])
        gap = s_lo[:, 1] - ohi[1]
        near = foot & (((s_lo[:, 1] < ohi[1]) & (olo[1] < s_hi[:, 1])) | (hangs & (gap >= -0.02) & (gap <= 1.0)))
        for k in np.flatnonzero(near):
            s = statics[k]
            if s.object_id in keep or s.object_type in TUBS:
                continue
            column = _hangs_over(s) and _overhangs(s, o)
            # A table top is what things are put on: it loses at most 40% to what stands below it.
            keep_at_least = max(min_keep, TABLE_TOP_KEEP) if s.object_type in TABLE_TOPS else min_keep
            if not (column or _overlaps(o, s)):
                continue
            best = None
            for axis in ((0, 2) if column else range(3)):
                # Keep the part of s below / above (or either side of) the object on this axis.
                for lo_side in (True, False):
                    if lo_side:
                        new_lo, new_hi = s.lo[axis], o.lo[axis]
                    else:
                        new_lo, new_hi = o.hi[axis], s.hi[axis]
                    frac = (new_hi - new_lo) / s.size[axis]
                    if frac >= keep_at_least and (best is None or frac > best[0]):
                        best = (frac, axis, new_lo, new_hi)
            if best is None:
                continue
            _, axis, new_lo, new_hi = best
            if column and any(c.parent == s.object_id and not (new_lo <= c.center[axis] <= new_hi)
                              for c in objects.values()):
                continue  # it would strand what stands on it
            c, z = s.center.copy(), s.size.copy()
            c[axis], z[axis] = (new_lo + new_hi) / 2, new_hi - new_lo
            s.center, s.size = c, z
            s_lo[k], s_hi[k] = s.lo, s.hi


# Tubs stand on the floor and are open above: what overlaps them lies in them (drawn by their far
# faces, it shows), so they are never cut back from it.
TUBS = frozenset({"Bathtub", "BathtubBasin"})
TABLE_TOPS = frozenset({"Desk", "DiningTable", "SideTable", "CoffeeTable", "TVStand", "Dresser"})
TABLE_TOP_KEEP = 0.6
# Static receptacles that stand free on the floor, not built into the furniture around them.
FREE_STANDING = frozenset({"GarbageCan", "LaundryHamper"})
# Furniture whose guessed box overhangs what ALFRED's views show below its front edge: counters,
# sinks, shelves, drawers and the tops of tables and desks (an object under a table's edge that an
# expert picks up is in view in AI2-THOR, so the top does not reach over it there).
OVERHANGING = frozenset({"CounterTop", "Drawer", "Shelf", "Sink", "SinkBasin", "Desk", "DiningTable", "SideTable",
                         "CoffeeTable", "TVStand", "Dresser"})


def _hangs_over(s: WorldObject) -> bool:
    """Furniture whose box may reach over what stands below its front edge: the OVERHANGING types and
    cabinets hung just above counter height (their boxes guessed around their door ids)."""
    lo, hi = HUNG_CABINET
    return s.object_type in OVERHANGING or (s.object_type == "Cabinet" and lo <= s.lo[1] < hi)


# A cabinet whose box starts between a counter top's height and 1.5 m is hung over the counter, where
# the agent looks past its front edge; higher wall cabinets are above its view of the counter (cutting
# them back from what stands a metre below hid them from where experts open them).
HUNG_CABINET = (0.9, 1.5)


def _overhangs(s: WorldObject, o: WorldObject, reach: float = 1.0) -> bool:
    """``s`` hangs over ``o``: above it (within ``reach``) with overlapping footprints. AI2-THOR's
    counters, sinks and shelves do not reach over what stands below them the way a box guessed
    from their id does; the agent looking down past their front edge sees it."""
    gap = s.lo[1] - o.hi[1]
    return (-0.02 <= gap <= reach and s.lo[0] < o.hi[0] and o.lo[0] < s.hi[0]
            and s.lo[2] < o.hi[2] and o.lo[2] < s.hi[2])


def _support_chain(objects: dict[str, WorldObject], o: WorldObject) -> set[str]:
    """Ids of what holds ``o`` (parent, its parent, ...) and the roots of child parts
    (a SinkBasin's Sink): furniture that may enclose it."""
    out: set[str] = set()
    p = o.parent
    while p is not None and p not in out:
        out.add(p)
        parts = p.split("|")
        if len(parts) == 5:
            out.add("|".join(parts[:4]))
        q = objects.get(p)
        p = q.parent if q is not None else None
    return out


# Movable receptacles that hold things in or on them (ALFRED's movable receptacles).
MOVABLE_HOLDERS = frozenset({"Bowl", "Box", "Cup", "Mug", "Pan", "Plate", "Pot"})


def _overlap_fraction(o: WorldObject, r: WorldObject) -> float:
    """The share of ``o``'s box volume inside ``r``'s box."""
    d = np.minimum(o.hi, r.hi) - np.maximum(o.lo, r.lo)
    if np.any(d <= 0):
        return 0.0
    return float(np.prod(d) / max(np.prod(o.size), 1e-12))


def lift_above_floor(objects: dict[str, WorldObject]) -> None:
    """Nothing movable lies under the floor: a cloth whose pose is its centre at y = 0 (its box
    half sunk) lies on the floor, where the agent sees it."""
    for o in objects.values():
        if not o.static and o.lo[1] < 0.0:
            o.center = o.center + np.array([0.0, 0.001 - o.lo[1], 0.0])


def lower_containers_to_contents(objects: dict[str, WorldObject], reach: float = 0.15) -> None:
    """A loose object just below the floor of a cabinet, drawer or safe, over its footprint, lies
    in it: our box's floor is guessed from the type table, the object's pose is AI2-THOR's. The
    container's box reaches down to hold it (otherwise its floor would hide the object when it is
    open) and the object is in it."""
    boxes = [o for o in objects.values() if o.static and o.openable and TYPES.get(o.object_type) is not None
             and TYPES[o.object_type].contained]
    for o in objects.values():
        if o.static or o.parent is not None:
            continue
        c = o.center
        best = None
        for b in boxes:
            lo, hi = b.lo, b.hi
            if not (lo[0] <= c[0] <= hi[0] and lo[2] <= c[2] <= hi[2]):
                continue
            drop = lo[1] - o.lo[1]
            if 0.0 < drop <= reach and o.hi[1] < hi[1] and (best is None or drop < best[0]):
                best = (drop, b)
        if best is None:
            continue
        b = best[1]
        blo, bhi = b.lo.copy(), b.hi
        blo[1] = o.lo[1] - 0.01
        b.center, b.size = (blo + bhi) / 2, bhi - blo
        o.parent = b.object_id


def infer_containment(objects: dict[str, WorldObject]) -> None:
    """Set each movable object's ``parent``: the container whose box holds its centre, else the
    highest receptacle whose footprint is under it and whose top is just below its bottom."""
    recs = [o for o in objects.values() if o.receptacle]
    placed: list[WorldObject] = []
    for o in objects.values():
        if o.static or o.parent is not None:
            continue
        c = o.center
        bottom = o.lo[1]
        best: tuple[float, WorldObject] | None = None
        for r in recs:
            if r is o or r.object_id == o.object_id:
                continue
            lo, hi = r.lo, r.hi
            if not r.static and r.object_type in MOVABLE_HOLDERS and not o.receptacle:
                # A spoon leaning in a cup or a knife lying across a plate has its pivot off the
                # holder's footprint; a box overlap AI2-THOR's physics would not allow says it is in it.
                frac = _overlap_fraction(o, r)
                if frac >= 0.1:
                    score = -0.5 - frac
                    if best is None or score < best[0]:
                        best = (score, r)
                    continue
            info = TYPES.get(r.object_type)
            contained = info is not None and info.contained
            # Inside a container: the centre well within its box (boxes are generous guesses);
            # on a surface: the centre over its footprint.
            pad = -0.03 if contained else 0.06
            if not (lo[0] - pad <= c[0] <= hi[0] + pad and lo[2] - pad <= c[2] <= hi[2] + pad):
                continue
            if contained:
                # Inside means its bottom is below the container's top: a CD lying on a
                # nightstand is on it, not in its drawer.
                if not (lo[1] - 0.05 <= c[1] and o.lo[1] <= hi[1] - 0.03):
                    continue
                score = -1.0 - float(np.prod(r.size))  # the smallest container holding it wins
            else:
                gap = bottom - hi[1]
                if not -0.12 <= gap <= 0.12:
                    continue
                score = abs(gap) + (0.0 if not r.static else 0.01)  # a plate on a counter beats the counter
            if best is None or score < best[0]:
                best = (score, r)
        if best is not None:
            o.parent = best[1].object_id
            placed.append(o)
    # Then rest each on its surface (parents decided first, from the poses as they are: a mug raised
    # onto its table before the spoon in it was looked at would leave the spoon behind), carrying
    # what is in or on it.
    children: dict[str, list[WorldObject]] = {}
    for o in placed:
        children.setdefault(o.parent, []).append(o)
    for o in placed:
        r = objects[o.parent]
        info = TYPES.get(r.object_type)
        if not (info is not None and info.contained) and r.hi[1] - 0.06 <= o.lo[1] < r.hi[1]:
            # Rest it on the surface: pose heights are a few cm off our box tops, and an object
            # sunk into its support would be hidden by it (deeper means our top is wrong).
            lift = np.array([0.0, r.hi[1] - o.lo[1] + 0.002, 0.0])
            todo, seen = [o], set()
            while todo:
                x = todo.pop()
                if x.object_id in seen:
                    continue
                seen.add(x.object_id)
                x.center = x.center + lift
                todo.extend(children.get(x.object_id, []))


def basins_hold_what_lies_in_sinks(objects: dict[str, WorldObject]) -> None:
    """What lies in a sink or a tub lies in its basin (AI2-THOR's receptacle there is the basin,
    ``Sink|...|SinkBasin``; our sink box's top is a guess a few cm off the basin's)."""
    for o in objects.values():
        p = objects.get(o.parent) if o.parent else None
        if o.static or p is None or p.object_type not in ("Sink", "Bathtub"):
            continue
        basin = f"{p.object_id}|{p.object_type}Basin"
        if basin in objects:
            o.parent = basin


def settle_unsupported(objects: dict[str, WorldObject], reach: float = 0.3, gap: float = 0.12) -> None:
    """Nothing movable floats in AI2-THOR: a loose object above the floor that our boxes left without
    a support lies on the surface (a fixed, non-openable receptacle) whose top is at its bottom's
    height and whose footprint is nearest to it, within ``reach`` (our surfaces are cut-back guesses)."""
    surfaces = [r for r in objects.values() if r.static and r.receptacle and not r.openable
                and not (TYPES.get(r.object_type) is not None and TYPES[r.object_type].contained)]
    for o in objects.values():
        if o.static or o.parent is not None or o.lo[1] < 0.1:
            continue
        c = o.center
        best = None
        for r in surfaces:
            if abs(o.lo[1] - r.hi[1]) > gap:
                continue
            dx = max(r.lo[0] - c[0], c[0] - r.hi[0], 0.0)
            dz = max(r.lo[2] - c[2], c[2] - r.hi[2], 0.0)
            d = math.hypot(dx, dz)
            if d <= reach and (best is None or (d, abs(o.lo[1] - r.hi[1])) < best[0]):
                best = ((d, abs(o.lo[1] - r.hi[1])), r)
        if best is not None:
            o.parent = best[1].object_id


# Furniture that is a top on legs: what stands under it is seen between the legs.
OPEN_BELOW = frozenset({"Desk", "DiningTable", "SideTable", "CoffeeTable"})
TOP_SLAB = 0.06


def open_tables_above_what_stands_under(objects: dict[str, WorldObject]) -> None:
    """A table or desk is a top on legs: when a movable object stands under its top (a ball under a
    desk, AI2-THOR shows it between the legs), its box is only the top, TOP_SLAB thick."""
    movables = [o for o in objects.values() if not o.static and not o.removed]
    for s in objects.values():
        if not s.static or s.object_type not in OPEN_BELOW:
            continue
        top = s.hi[1] - TOP_SLAB
        if s.lo[1] >= top:
            continue
        for o in movables:
            if o.parent == s.object_id or o.hi[1] > top:
                continue
            if s.lo[0] < o.hi[0] and o.lo[0] < s.hi[0] and s.lo[2] < o.hi[2] and o.lo[2] < s.hi[2]:
                lo, hi = s.lo.copy(), s.hi.copy()
                lo[1] = top
                s.center, s.size = (lo + hi) / 2, hi - lo
                break


def grow_tubs_to_what_lies_at_their_floor(objects: dict[str, WorldObject], reach: float = 0.3,
                                          floor: float = 0.25) -> None:
    """A loose object lying low just outside a bathtub's guessed box lies on the tub's floor (nothing is
    dropped behind a tub in AI2-THOR's scenes; our box is the type's size around the id): the tub and
    its basin grow horizontally to hold it, and it is in the basin."""
    for basin in [o for o in objects.values() if o.static and o.object_type == "BathtubBasin"]:
        tub = objects.get("|".join(basin.object_id.split("|")[:4]))
        for o in objects.values():
            if o.static or o.parent is not None or o.lo[1] >= floor:
                continue
            c = o.center
            dx = max(basin.lo[0] - c[0], c[0] - basin.hi[0], 0.0)
            dz = max(basin.lo[2] - c[2], c[2] - basin.hi[2], 0.0)
            if (dx == 0.0 and dz == 0.0) or math.hypot(dx, dz) > reach:
                continue
            for b in (basin, tub):
                if b is None:
                    continue
                lo, hi = b.lo.copy(), b.hi.copy()
                for a in (0, 2):
                    lo[a] = min(lo[a], o.lo[a] - 0.02)
                    hi[a] = max(hi[a], o.hi[a] + 0.02)
                b.center, b.size = (lo + hi) / 2, hi - lo
            o.parent = basin.object_id

