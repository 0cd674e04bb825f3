"""Scene rules that add one trajectory's objects to its floor plan's fixtures and set their initial states."""

from __future__ import annotations

import numpy as np

from stages.alfred.records import Trajectory
from stages.errors import MtrackError
from stages.world.objects import TYPES, id_position, object_id, type_info, type_of_id, unknown_type_message
from stages.world.reconstruct.boxes import _center_from_anchor, _oriented_extent, _recording_type_warnings
from stages.world.reconstruct.index import _trajectory_ids
from stages.world.scene import WorldObject

# How far (metres) a pose-derived id may be from a trajectory's id of the same type and still match.
ID_MATCH_TOL = 0.021


def add_posed_objects(objects: dict[str, WorldObject], traj: Trajectory, warnings: list[str]) -> None:
    """The movable objects are where the trajectory's object_poses put them, ids formed the way AI2-THOR forms them."""
    with _recording_type_warnings():  # unknown types are said here, once per scene
        for op in traj.scene.object_poses:
            t = op.object_type
            if t not in TYPES:
                warnings.append(unknown_type_message(traj.path, t, f"object pose '{op.object_name}'"))
            info = type_info(t)
            oid = object_id(t, *op.position)
            if oid in objects:
                warnings.append(f"{traj.path}: two objects share objectId '{oid}' (field 'scene.object_poses'); kept the first")
                continue
            size = _oriented_extent(info.extent, op.rotation[1])
            objects[oid] = WorldObject(
                object_id=oid, object_type=t, center=_center_from_anchor(op.position, size, info.anchor), size=size,
                pickupable=info.pickupable or not info.static, receptacle=info.receptacle, openable=info.openable,
                toggleable=info.toggleable, sliceable=info.sliceable, static=False,
                appearance=len(objects), yaw=float(op.rotation[1]),
            )


def _nearest_posed(objects: dict[str, WorldObject], object_type: str, pos: np.ndarray) -> str | None:
    """The movable object of ``object_type`` whose id is nearest ``pos``, within ID_MATCH_TOL."""
    best = None
    for k, o in objects.items():
        if o.object_type == object_type and not o.static:
            d = float(np.abs(np.array(id_position(k)) - pos).max())
            if d <= ID_MATCH_TOL and (best is None or d < best[0]):
                best = (d, k)
    return best[1] if best is not None else None


def add_what_the_actions_name(objects: dict[str, WorldObject], traj: Trajectory, aliases: dict[str, str],
                              warnings: list[str]) -> None:
    """Every objectId the expert acts on exists in AI2-THOR: matched by type within rounding, else placed at its id."""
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
        near = _nearest_posed(objects, t, pos)
        if near is not None:
            o = objects.pop(near)
            o.object_id = oid
            objects[oid] = o
            continue
        info = type_info(t, warn=False)
        size = np.array(info.extent, dtype=np.float64)
        objects[oid] = WorldObject(object_id=oid, object_type=t, center=_center_from_anchor(tuple(pos), size, info.anchor),
                                   size=size, pickupable=info.pickupable, receptacle=info.receptacle,
                                   openable=info.openable, toggleable=info.toggleable, sliceable=info.sliceable,
                                   static=info.static, appearance=len(objects))
        warnings.append(f"{traj.path}: objectId '{oid}' is in no object pose or layout; placed at its id position")


def open_what_starts_open(objects: dict[str, WorldObject]) -> None:
    """AI2-THOR's default states: laptops and boxes start open, everything else closed."""
    for o in objects.values():
        o.is_open = type_info(o.object_type, warn=False).starts_open


def apply_object_toggles(objects: dict[str, WorldObject], traj: Trajectory) -> None:
    """The trajectory's object_toggles switch every toggleable object of a type on or off."""
    for tog in traj.scene.object_toggles:
        t = tog.get("objectType")
        for o in objects.values():
            if o.object_type == t and o.toggleable:
                o.is_on = bool(tog.get("isOn", False))


def dirty_what_can_be_dirty(objects: dict[str, WorldObject], traj: Trajectory) -> None:
    """ALFRED's dirty_and_empty scenes start with every dirtyable object dirty."""
    if traj.scene.dirty_and_empty:
        for o in objects.values():
            if type_info(o.object_type, warn=False).dirtyable:
                o.is_dirty = True
