"""Assembling a scene: the floor plan's fixtures (cached), then one trajectory's objects and states."""

from __future__ import annotations

import functools
import os
import warnings
from pathlib import Path

import numpy as np

from stages.alfred.reader import locate
from stages.alfred.records import Trajectory
from stages.errors import MtrackError
from stages.world.objects import (
    DEFAULT_EXTENT,
    TYPES,
    UnknownTypeWarning,
    id_position,
    object_id,
    type_info,
    type_of_id,
)
from stages.world.reconstruct.boxes import _center_from_anchor, _copy_obj, _oriented_extent
from stages.world.reconstruct.clearance import (
    clear_furniture_from_objects,
    open_tables_above_what_stands_under,
)
from stages.world.reconstruct.fixtures import (
    _cut_sinks_out_of_counters,
    _end_cabinets_below_basins,
    _make_static,
    _merge_duplicates,
    _open_up_furniture,
    _reach_from_interactions,
    _stand_appliances_on_surfaces,
    _stand_faucets_on_sinks,
)
from stages.world.reconstruct.index import DEFAULT_AGENT_Y, _trajectory_ids, floor_plan_index
from stages.world.reconstruct.placement import (
    _free_what_is_taken_from_closed,
    basins_hold_what_lies_in_sinks,
    grow_tubs_to_what_lies_at_their_floor,
    infer_containment,
    lift_above_floor,
    lower_containers_to_contents,
    separate_overlaps,
    settle_unsupported,
)
from stages.world.reconstruct.sight_lines import (
    _clear_sight_lines,
    _clear_trajectory_sight_lines,
    _fixture_sight_lines,
)
from stages.world.scene import GRID, AgentPose, Scene, WorldObject

# How far (metres) a pose-derived id may be from a trajectory's id of the same type and still match.
ID_MATCH_TOL = 0.021
KEEP_ABOVE_BOTTOM = 0.01  # the points a sight-line cut must keep in their holders: just above each pose's bottom
MIN_EXTENT = 0.01  # no box is thinner than this (never an inverted one)
WALL_GAP = 0.05  # the walls stand this far past every object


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
    keep = idx.pose_points[:, :3] + np.array([0.0, KEEP_ABOVE_BOTTOM, 0.0]) if len(idx.pose_points) else None
    _clear_sight_lines(objs, idx.sight_lines_without(leave_out), keep=keep)
    _clear_sight_lines(objs, _fixture_sight_lines(objs, idx.static_ids, idx.agent_y), skip_in_openable=False, keep=keep)
    for o in objs.values():
        o.size = np.maximum(o.size, MIN_EXTENT)
    for i, oid in enumerate(sorted(objs)):
        objs[oid].appearance = i
    return objs, tuple(problems), aliases


def _unknown_type(where, object_type: str, what: str) -> str:
    """The warning for a type the extent table lacks (it gets the default box)."""
    return f"{where}: unknown object type '{object_type}' ({what}): default extent {DEFAULT_EXTENT} m"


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
                      horizon=int(round(float(init["horizon"]))), y=float(init.get("y", DEFAULT_AGENT_Y)))
    if (round(start.x / GRID), round(start.z / GRID)) not in idx.reachable:
        scene_warnings.append(f"{traj.path}: init_action ({start.x}, {start.z}) is not a reachable grid cell")
    # The walls enclose every object (static ones near walls, movable ones on wall shelves).
    bounds = list(idx.bounds)
    for o in objects.values():
        lo, hi = o.lo, o.hi
        bounds = [min(bounds[0], lo[0] - WALL_GAP), max(bounds[1], hi[0] + WALL_GAP),
                  min(bounds[2], lo[2] - WALL_GAP), max(bounds[3], hi[2] + WALL_GAP)]
    return Scene(floor_plan=fp, reachable=set(idx.reachable), objects=objects, bounds=tuple(bounds), start=start,
                 warnings=scene_warnings, aliases=dict(aliases))
