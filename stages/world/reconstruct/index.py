"""The part of a floor plan shared by all its trajectories: its grid, fixture ids, object poses and
the experts' lines of sight, read once from the layout files and every trajectory of the floor plan."""

from __future__ import annotations

import functools
import json
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stages.actions import is_navigation
from stages.alfred.records import Trajectory
from stages.errors import MtrackError
from stages.world.objects import (
    CENTER,
    DEFAULT_EXTENT,
    TYPES,
    id_position,
    type_of_id,
)
from stages.world.reconstruct.boxes import _center_from_anchor
from stages.world.render.camera import CAMERA_HEIGHT
from stages.world.scene import GRID

# How each navigation action turns the agent or tilts its camera (degrees), to dead-reckon expert poses.
NAV_TURNS = {"RotateLeft": -90, "RotateRight": 90}
LOOKS = {"LookUp": -15, "LookDown": 15}
DEFAULT_AGENT_Y = 0.9  # the agent's y where a trajectory's init_action gives none (ALFRED's usual one)
# The room reaches this far past the outermost navigable cell, and past a fixture's id beyond it
# (counters along walls stand outside the grid).
ROOM_MARGIN = 1.5 * GRID
FIXTURE_WALL_GAP = 0.3
# Pose points and sight lines are deduplicated at this many decimals (mm: files repeat the same poses).
DEDUP_DECIMALS = 3


@dataclass
class FloorPlanIndex:
    """The part of a floor plan shared by all its trajectories (built once, then cached)."""

    floor_plan: str
    reachable: frozenset[tuple[int, int]]  # layout cells plus cells expert paths stood on
    bounds: tuple[float, float, float, float]
    static_ids: dict[str, list[tuple[float, float, int, int]]]  # id -> agent poses (x, z, rot, hor)
    pose_points: np.ndarray  # (N, 4) movable objects over all its trajectories: x, bottom y, z, half width
    # (N, 6) expert camera x, y, z and the centre of the not-yet-moved movable object it interacted with
    sight_lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    agent_y: float = DEFAULT_AGENT_Y  # the agent's y in this floor plan (init_action's, median over its trajectories)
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
        elif not is_navigation(act):
            for key in ("objectId", "receptacleObjectId"):
                oid = api.get(key)
                if oid:
                    yield oid, (x, z, rot, hor)


def _sight_lines(doc: dict, with_moved: bool = False) -> Iterable:
    """(camera x, y, z, target centre x, y, z) for each interaction of one expert trajectory with a
    movable object it has not moved yet (AI2-THOR only lets the expert act on what it sees, so
    that line of sight was clear); the target's centre is its id's pivot placed by its type's anchor.
    ``with_moved``: each line comes with the ids the trajectory had moved before it."""
    y = float(doc["scene"]["init_action"].get("y", DEFAULT_AGENT_Y)) + CAMERA_HEIGHT
    moved: set[str] = set()
    for api, x, z, _, _ in _walk(doc):
        act = api["action"]
        if is_navigation(act):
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


def read_layout(lay: Path, floor_plan: str) -> np.ndarray:
    """A floor plan's navigable grid: an (N, 2) array of x, z positions, or one error naming the file."""
    if not lay.is_file():
        raise MtrackError(f"{lay}: no layout for floor plan '{floor_plan}' (field 'scene.floor_plan')")
    try:
        cells = np.load(lay)  # allow_pickle stays False: a layout file cannot run code
    except (OSError, ValueError, EOFError) as exc:
        raise MtrackError(f"{lay}: not a readable layout array ({' '.join(str(exc).split())[:160]})") from exc
    if not isinstance(cells, np.ndarray) or cells.ndim != 2 or cells.shape[1] != 2 or len(cells) == 0 \
            or not np.issubdtype(cells.dtype, np.number) or not np.isfinite(cells).all():
        raise MtrackError(f"{lay}: expected an (N, 2) array of finite x, z grid positions, got "
                          f"{getattr(cells, 'shape', type(cells).__name__)} {getattr(cells, 'dtype', '')}")
    return cells


def read_openable(opn: Path) -> dict[str, tuple[float, float, int, int] | None]:
    """AI2-THOR's openable poses (objectId -> x, z, rotation, horizon; None where the file gives none)."""
    from stages.artifacts import read_json_file

    doc = read_json_file(opn)
    if not isinstance(doc, dict):
        raise MtrackError(f"{opn}: expected a mapping of objectId to [x, z, rotation, horizon]")
    out: dict[str, tuple[float, float, int, int] | None] = {}
    for oid, pose in doc.items():
        out[oid] = None
        if isinstance(pose, list) and len(pose) == 4:
            try:
                out[oid] = (float(pose[0]), float(pose[1]), int(pose[2]) % 360, int(pose[3]))
            except (TypeError, ValueError, OverflowError) as exc:
                raise MtrackError(f"{opn}: field '{oid}' is {pose!r}, expected [x, z, rotation, horizon]") from exc
    return out


def check_layouts(layouts_dir: str | os.PathLike, floor_plan: str) -> None:
    """Read a floor plan's layout files as the scene builder will (an evaluation checks them up front)."""
    layouts = Path(layouts_dir)
    read_layout(_layout_path(layouts, floor_plan, "layout.npy"), floor_plan)
    opn = _layout_path(layouts, floor_plan, "openable.json")
    if opn.is_file():
        read_openable(opn)


def layout_stamp(layouts_dir: str | os.PathLike, floor_plan: str) -> tuple:
    """What tells one version of a floor plan's layout files from another (the caches key on it,
    so a layout rewritten in the same process is read again)."""
    out = []
    for name in ("layout.npy", "openable.json"):
        try:
            st = _layout_path(Path(layouts_dir), floor_plan, name).stat()
            out.append((st.st_mtime_ns, st.st_size, st.st_ino))
        except OSError:
            out.append(None)
    return tuple(out)


@functools.lru_cache(maxsize=64)
def floor_plan_index(json_dir: str, layouts_dir: str, floor_plan: str, scene_num: int,
                     stamp: tuple = ()) -> FloorPlanIndex:
    """Build (once per ``stamp``, see :func:`layout_stamp`) the shared part of ``floor_plan`` from its
    layout files and all its trajectories."""
    layouts = Path(layouts_dir)
    lay = _layout_path(layouts, floor_plan, "layout.npy")
    cells = read_layout(lay, floor_plan)
    layout_cells = {(round(float(x) / GRID), round(float(z) / GRID)) for x, z in cells}
    # ALFRED's layouts are conservative: about half of the expert paths step one cell beyond them
    # (AI2-THOR's own reachability is finer). Cells an expert of this floor plan stood on are
    # navigable by demonstration, so the grid is the layout plus those cells.
    expert_cells: set[tuple[int, int]] = set()

    static: dict[str, list[tuple[float, float, int, int]]] = {}
    opn = _layout_path(layouts, floor_plan, "openable.json")
    if opn.is_file():
        for oid, pose in read_openable(opn).items():
            static.setdefault(oid, []).extend([pose] if pose is not None else [])
    points: list[tuple[float, float, float]] = []
    by_task: dict[str, list[tuple[float, ...]]] = {}  # sight lines by the task_id they come from
    agent_ys: list[float] = []
    for tp in sorted(Path(json_dir).glob(f"*/*-{scene_num}/*/traj_data.json")):
        try:
            doc = json.loads(tp.read_bytes())
        except (OSError, ValueError):  # not JSON, not UTF-8
            continue  # a broken trajectory is reported when it is itself loaded
        if not isinstance(doc, dict) or not isinstance(doc.get("scene"), dict) \
                or doc["scene"].get("floor_plan") != floor_plan:
            continue
        for op in doc["scene"].get("object_poses", []):
            p = op["position"]
            info = TYPES.get(op["objectName"].split("_", 1)[0])
            ext = info.extent if info is not None else DEFAULT_EXTENT
            yb = p["y"] - (ext[1] / 2 if info is not None and info.anchor == CENTER else 0.0)
            points.append((p["x"], yb, p["z"], max(ext[0], ext[2]) / 2))
        by_task.setdefault(str(doc.get("task_id", tp.parent.name)), []).extend(_sight_lines(doc))
        agent_ys.append(float(doc["scene"]["init_action"].get("y", DEFAULT_AGENT_Y)))
        for oid, pose in _expert_poses(doc, expert_cells):
            t = type_of_id(oid)
            info = TYPES.get(t)
            if info is not None and info.pickupable:
                continue
            static.setdefault(oid, []).append(pose)
    reachable = frozenset(layout_cells | expert_cells)
    allc = np.array(sorted(reachable), dtype=np.float64) * GRID
    xs, zs = allc[:, 0], allc[:, 1]
    m = ROOM_MARGIN
    bounds = (float(xs.min()) - m, float(xs.max()) + m, float(zs.min()) - m, float(zs.max()) + m)
    # Static objects just outside the navigable area (counters along walls) widen the room.
    for oid in static:
        try:
            x, _, z = id_position(oid)
        except ValueError:
            continue
        g = FIXTURE_WALL_GAP
        bounds = (min(bounds[0], x - g), max(bounds[1], x + g), min(bounds[2], z - g), max(bounds[3], z + g))
    pts = np.unique(np.round(np.asarray(points, dtype=np.float64).reshape(-1, 4), DEDUP_DECIMALS), axis=0)

    def unique_lines(ls: list[tuple[float, ...]]) -> np.ndarray:
        return np.unique(np.round(np.asarray(ls, dtype=np.float64).reshape(-1, 6), DEDUP_DECIMALS), axis=0)

    sight = unique_lines([line for ls in by_task.values() for line in ls])
    agent_y = float(np.median(agent_ys)) if agent_ys else DEFAULT_AGENT_Y
    return FloorPlanIndex(floor_plan, reachable, bounds, static, pts, sight, agent_y,
                          {k: unique_lines(v) for k, v in by_task.items()})


def _trajectory_ids(traj: Trajectory) -> list[str]:
    """Every objectId the trajectory's actions name, in first-use order."""
    out: dict[str, None] = {}
    for a in traj.low_actions:
        for oid in (a.object_id, a.receptacle_object_id):
            if oid:
                out.setdefault(oid, None)
    return list(out)
