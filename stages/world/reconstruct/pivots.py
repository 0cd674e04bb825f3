"""A fixture's box from its objectId: the id is AI2-THOR's pivot, which these rules move and resize by type.

The rules of :data:`PIVOT_RULES` act, in order, on a :class:`Pivot`: first on the id's position, the
box's size and which point of the box the position is (its anchor), then, once ``place_box_at_anchor``
has set the centre, on the placed box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stages.world.objects import BOTTOM, TOP, TypeInfo, id_position, type_info, type_of_id
from stages.world.reconstruct.boxes import _center_from_anchor, _oriented_extent
from stages.world.reconstruct.rules import Rule, apply_rules
from stages.world.scene import WorldObject

SURFACE_TYPES = frozenset({"ArmChair", "Bed", "Cart", "CoffeeTable", "Desk", "DiningTable", "Dresser", "Ottoman",
                           "SideTable", "Sofa", "TVStand", "Toilet"})
# Openables whose objectId (AI2-THOR's pivot) lies on their front, the plane of the door: base cabinets
# (those standing below WALL_CABINET m; wall cabinets' boxes stay centred on their ids).
FRONT_PIVOTED = frozenset({"Cabinet"})
WALL_CABINET = 1.0
# Pedestal sinks have their pivot on the floor (below PEDESTAL_PIVOT m); their rim is at SINK_RIM.
PEDESTAL_PIVOT = 0.3
SINK_RIM = 0.85
BASIN_BELOW_RIM = 0.12  # a SinkBasin's id is its sink's rim; the basin sits this much lower
# Tubs stand on the floor; their contents lie at 0.05-0.3 m.
TUB_HEIGHT = 0.55
TUB_BASIN_HEIGHT = 0.5
TOP_PIVOT = 0.3  # a floor-standing surface whose id is higher than this has its top there, not its foot
# A counter's surface is where the objects over its footprint rest: at least COUNTER_MIN_POINTS of
# them between COUNTER_BELOW under and COUNTER_ABOVE over its id, at their COUNTER_PERCENTILE.
COUNTER_BELOW, COUNTER_ABOVE = 0.45, 0.05
COUNTER_MIN_POINTS = 3
COUNTER_PERCENTILE = 10
# A floor-standing surface's top, from what rests on it: the points within SURFACE_PAD of its footprint
# at plausible SURFACE_HEIGHTS, the lowest of them (within SURFACE_SPREAD of their SURFACE_PERCENTILE:
# what stands on the surface, not on things on it); used when it is SURFACE_MIN_RISE above the foot and
# at most SURFACE_MAX_GROWTH times the type's height.
SURFACE_PAD = 0.05
SURFACE_HEIGHTS = (0.2, 2.2)
SURFACE_PERCENTILE, SURFACE_SPREAD = 30, 0.05
SURFACE_MIN_RISE, SURFACE_MAX_GROWTH = 0.15, 1.3


@dataclass
class Pivot:
    """A fixture being placed: its id's position, its box's size and anchor, then (once placed) its centre."""

    object_type: str
    info: TypeInfo
    pos: tuple[float, float, float]
    size: np.ndarray
    anchor: str
    poses: list[tuple[float, float, int, int]]  # the agent poses (x, z, rotation, horizon) it was used from
    points: np.ndarray  # (N, 4) where the floor plan's movable objects stand: x, bottom y, z, half width
    center: np.ndarray | None = None


def _static_yaw(poses: list[tuple[float, float, int, int]]) -> float:
    """Orientation of a static object: its long side faces the agent that interacted with it."""
    if not poses:
        return 0.0
    rot = poses[0][2] % 180
    return 90.0 if rot == 90 else 0.0


def pedestal_sinks_have_a_standard_rim(p: Pivot) -> None:
    """Pedestal sinks have their pivot on the floor; their rim is at a standard height."""
    if p.object_type in ("Sink", "SinkBasin") and p.pos[1] < PEDESTAL_PIVOT:
        p.pos = (p.pos[0], SINK_RIM, p.pos[2])


def basins_sit_below_their_rim(p: Pivot) -> None:
    """A SinkBasin's id carries its parent's position (the rim); the basin sits just below it."""
    if p.object_type == "SinkBasin":
        p.pos = (p.pos[0], p.pos[1] - BASIN_BELOW_RIM, p.pos[2])


def tubs_stand_on_the_floor(p: Pivot) -> None:
    """Tubs stand on the floor whatever their id's y (often the rim, or even negative)."""
    if p.object_type in ("Bathtub", "BathtubBasin"):
        p.pos, p.anchor = (p.pos[0], 0.0, p.pos[2]), BOTTOM
        p.size = np.array([p.size[0], TUB_BASIN_HEIGHT if p.object_type == "BathtubBasin" else TUB_HEIGHT,
                           p.size[2]])


def high_furniture_ids_are_their_top(p: Pivot) -> None:
    """Some floor plans' furniture ids carry the top of the object, not its foot."""
    if p.anchor == BOTTOM and p.object_type in SURFACE_TYPES and p.object_type != "Bed" and p.pos[1] > TOP_PIVOT:
        p.size = np.array([p.size[0], min(p.size[1], p.pos[1]), p.size[2]])
        p.anchor = TOP


def counters_are_where_objects_rest(p: Pivot) -> None:
    """A counter's surface is where the objects over its footprint rest, if just below its id."""
    pts, pos, size = p.points, p.pos, p.size
    if p.object_type != "CounterTop" or not len(pts):
        return
    lo, hi = pos[0] - size[0] / 2, pos[0] + size[0] / 2
    zlo, zhi = pos[2] - size[2] / 2, pos[2] + size[2] / 2
    on = (pts[:, 0] >= lo) & (pts[:, 0] <= hi) & (pts[:, 2] >= zlo) & (pts[:, 2] <= zhi)
    ys = pts[on, 1]
    ys = ys[(ys >= pos[1] - COUNTER_BELOW) & (ys <= pos[1] + COUNTER_ABOVE)]
    if len(ys) >= COUNTER_MIN_POINTS:
        p.pos = (pos[0], float(np.percentile(ys, COUNTER_PERCENTILE)), pos[2])


def place_box_at_anchor(p: Pivot) -> None:
    """AI2-THOR's pivot is a fixed point of the box: its bottom, centre or top by type."""
    p.center = _center_from_anchor(p.pos, p.size, p.anchor)


def base_cabinets_go_back_from_their_door(p: Pivot) -> None:
    """A base cabinet's id sits on its door's plane: the box goes back from it, away from the agent."""
    center, size, poses = p.center, p.size, p.poses
    if p.object_type not in FRONT_PIVOTED or not poses or center[1] - size[1] / 2 >= WALL_CABINET:
        return
    x, z = float(np.mean([q[0] for q in poses])), float(np.mean([q[1] for q in poses]))
    axis = 0 if poses[0][2] % 180 == 90 else 2
    away = center[axis] - (x if axis == 0 else z)
    if abs(away) > 1e-6:
        center[axis] += math.copysign(size[axis] / 2, away)


def _surface_top(lo: np.ndarray, hi: np.ndarray, pts: np.ndarray) -> float | None:
    """Height of a floor-standing surface from the movable objects seen resting on it."""
    if len(pts) == 0:
        return None
    pad = SURFACE_PAD
    inside = (pts[:, 0] >= lo[0] - pad) & (pts[:, 0] <= hi[0] + pad) & (pts[:, 2] >= lo[2] - pad) & (pts[:, 2] <= hi[2] + pad)
    ys = pts[inside, 1]
    ys = ys[(ys > SURFACE_HEIGHTS[0]) & (ys < SURFACE_HEIGHTS[1])]
    if len(ys) == 0:
        return None
    return float(np.median(ys[ys <= np.percentile(ys, SURFACE_PERCENTILE) + SURFACE_SPREAD]))


def surfaces_reach_up_to_what_rests_on_them(p: Pivot) -> None:
    """A floor-standing surface's top is where the floor plan's objects rest on it (the type's height is a guess)."""
    if p.object_type not in SURFACE_TYPES or p.anchor != BOTTOM:
        return
    pos, size = p.pos, p.size
    top = _surface_top(p.center - size / 2, p.center + size / 2, p.points)
    if top is not None and pos[1] + SURFACE_MIN_RISE < top <= pos[1] + SURFACE_MAX_GROWTH * p.info.extent[1]:
        p.size = np.array([size[0], top - pos[1], size[2]])
        p.center = np.array([pos[0], pos[1] + p.size[1] / 2, pos[2]])


PIVOT_RULES: tuple[Rule, ...] = (
    Rule(pedestal_sinks_have_a_standard_rim),
    Rule(basins_sit_below_their_rim),
    Rule(tubs_stand_on_the_floor),
    Rule(high_furniture_ids_are_their_top),
    Rule(counters_are_where_objects_rest),
    Rule(place_box_at_anchor),
    Rule(base_cabinets_go_back_from_their_door),
    Rule(surfaces_reach_up_to_what_rests_on_them),
)


def fixture_from_id(oid: str, poses: list[tuple[float, float, int, int]], points: np.ndarray) -> WorldObject:
    """The fixture ``oid`` as a box: its type's extent turned to face the agents that used it, placed by
    :data:`PIVOT_RULES` (``points``: the floor plan's pose points). A ValueError names an id with no position."""
    t = type_of_id(oid)
    info = type_info(t)
    p = Pivot(t, info, id_position(oid), _oriented_extent(info.extent, _static_yaw(poses)), info.anchor, poses, points)
    apply_rules(PIVOT_RULES, p, None)
    return WorldObject(object_id=oid, object_type=t, center=p.center, size=p.size, pickupable=info.pickupable,
                       receptacle=info.receptacle, openable=info.openable, toggleable=info.toggleable,
                       sliceable=info.sliceable, static=True)
