"""Fixtures: each placed from its objectId, then fitted to the fixtures around it."""

from __future__ import annotations

import math

import numpy as np

from stages.world.objects import (
    BOTTOM,
    TOP,
    TYPES,
    id_position,
    type_info,
    type_of_id,
)
from stages.world.reconstruct.boxes import _center_from_anchor, _oriented_extent, _overlaps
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

LONG_SURFACES = frozenset({"CounterTop", "DiningTable", "Desk", "Dresser", "TVStand"})
# A long surface grows to the spot LONG_SURFACE_AHEAD in front of an expert who used it from farther
# than LONG_SURFACE_FAR from its box.
LONG_SURFACE_FAR, LONG_SURFACE_AHEAD = 1.0, 0.55
DUPLICATE_ID_TOL = 0.011  # ids of one type this close (metres, per axis) are one object
FURNITURE_WITH_DRAWERS = frozenset({"Dresser", "Desk", "SideTable", "TVStand", "CoffeeTable", "Cart", "DiningTable",
                                    "CounterTop", "Shelf"})
FURNITURE_SLAB = 0.05  # furniture holding drawers is only its top slab, this thick
REST_GAP = 0.001  # what is stood on a surface clears it by this much
FAUCET_REACH = 0.6  # a faucet serves the sink or tub below it within this horizontal distance
# Countertop appliances: they stand on the surface under them.
APPLIANCES = frozenset({"Microwave", "CoffeeMachine", "Toaster"})
VANITY_CABINET = 0.2  # a cabinet ends below a basin when it reaches at least this far under the basin's floor
COUNTER_PART_MIN = 0.1  # a counter keeps a part beside its sink only as wide and deep as this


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
    lo, hi, pad = obj.lo, obj.hi, SURFACE_PAD
    inside = (pts[:, 0] >= lo[0] - pad) & (pts[:, 0] <= hi[0] + pad) & (pts[:, 2] >= lo[2] - pad) & (pts[:, 2] <= hi[2] + pad)
    ys = pts[inside, 1]
    ys = ys[(ys > SURFACE_HEIGHTS[0]) & (ys < SURFACE_HEIGHTS[1])]
    if len(ys) == 0:
        return None
    return float(np.median(ys[ys <= np.percentile(ys, SURFACE_PERCENTILE) + SURFACE_SPREAD]))


def _make_static(oid: str, poses: list[tuple[float, float, int, int]], pts: np.ndarray) -> WorldObject:
    t = type_of_id(oid)
    info = type_info(t)
    pos = id_position(oid)
    if t in ("Sink", "SinkBasin") and pos[1] < PEDESTAL_PIVOT:
        # Pedestal sinks have their pivot on the floor; their rim is at a standard height.
        pos = (pos[0], SINK_RIM, pos[2])
    if t == "SinkBasin":
        # The basin's id carries its parent's position (the rim); the basin sits just below it.
        pos = (pos[0], pos[1] - BASIN_BELOW_RIM, pos[2])
    size = _oriented_extent(info.extent, _static_yaw(poses))
    anchor = info.anchor
    if t in ("Bathtub", "BathtubBasin"):
        # Tubs stand on the floor whatever their id's y (which is often the rim or even negative);
        # their contents lie at 0.05-0.3 m.
        pos, anchor = (pos[0], 0.0, pos[2]), BOTTOM
        size = np.array([size[0], TUB_BASIN_HEIGHT if t == "BathtubBasin" else TUB_HEIGHT, size[2]])
    if anchor == BOTTOM and t in SURFACE_TYPES and t != "Bed" and pos[1] > TOP_PIVOT:
        # Some floor plans' furniture ids carry the top of the object, not its foot.
        size = np.array([size[0], min(size[1], pos[1]), size[2]])
        anchor = TOP
    if t == "CounterTop" and len(pts):
        # The counter's surface: where the objects over its footprint rest, if just below its id.
        lo, hi = pos[0] - size[0] / 2, pos[0] + size[0] / 2
        zlo, zhi = pos[2] - size[2] / 2, pos[2] + size[2] / 2
        on = (pts[:, 0] >= lo) & (pts[:, 0] <= hi) & (pts[:, 2] >= zlo) & (pts[:, 2] <= zhi)
        ys = pts[on, 1]
        ys = ys[(ys >= pos[1] - COUNTER_BELOW) & (ys <= pos[1] + COUNTER_ABOVE)]
        if len(ys) >= COUNTER_MIN_POINTS:
            pos = (pos[0], float(np.percentile(ys, COUNTER_PERCENTILE)), pos[2])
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
        if top is not None and pos[1] + SURFACE_MIN_RISE < top <= pos[1] + SURFACE_MAX_GROWTH * info.extent[1]:
            obj.size = np.array([size[0], top - pos[1], size[2]])
            obj.center = np.array([pos[0], pos[1] + obj.size[1] / 2, pos[2]])
    return obj


def _reach_from_interactions(objs: dict[str, WorldObject], poses: dict[str, list[tuple[float, float, int, int]]]) -> None:
    """Long surfaces (an L-shaped counter is one object) reach every spot an expert of this floor
    plan interacted with them from: grow the footprint to the point LONG_SURFACE_AHEAD ahead of each
    such agent pose when our box is more than LONG_SURFACE_FAR from it."""
    for oid, o in objs.items():
        if o.object_type not in LONG_SURFACES:
            continue
        for x, z, rot, _ in poses.get(oid, []):
            lo, hi = o.lo, o.hi
            dx = max(lo[0] - x, x - hi[0], 0.0)
            dz = max(lo[2] - z, z - hi[2], 0.0)
            if math.hypot(dx, dz) <= LONG_SURFACE_FAR:
                continue
            px = x + LONG_SURFACE_AHEAD * round(math.sin(math.radians(rot)))
            pz = z + LONG_SURFACE_AHEAD * round(math.cos(math.radians(rot)))
            nlo = np.array([min(lo[0], px), lo[1], min(lo[2], pz)])
            nhi = np.array([max(hi[0], px), hi[1], max(hi[2], pz)])
            o.set_bounds(nlo, nhi)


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
                if b not in aliases and np.abs(np.array(id_position(b)) - pa).max() <= DUPLICATE_ID_TOL:
                    aliases[b] = a
    for b in aliases:
        del objs[b]
    return aliases


def _open_up_furniture(objs: dict[str, WorldObject]) -> None:
    """Drawers and cabinets are parts of dressers and desks; a solid furniture box would hide
    them. Furniture that holds any reduces to its top slab (what things are put on); stove
    burners sit on top of the counter around them."""
    parts = [o for o in objs.values() if o.object_type in ("Drawer", "Cabinet", "Safe")]
    for f in objs.values():
        if f.object_type in FURNITURE_WITH_DRAWERS and f.object_type != "CounterTop" and any(_overlaps(f, d) for d in parts):
            top = f.hi[1]
            h = min(FURNITURE_SLAB, f.size[1])
            f.center = np.array([f.center[0], top - h / 2, f.center[2]])
            f.size = np.array([f.size[0], h, f.size[2]])
    counters = [o for o in objs.values() if o.object_type == "CounterTop"]
    for b in objs.values():
        if b.object_type != "StoveBurner":
            continue
        for c in counters:
            if _overlaps(b, c) and b.lo[1] < c.hi[1]:
                b.center = b.center + np.array([0.0, c.hi[1] - b.lo[1] + REST_GAP, 0.0])


def _stand_faucets_on_sinks(objs: dict[str, WorldObject], reach: float = FAUCET_REACH) -> None:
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
        f.set_bounds(lo, hi)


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
            a.center = a.center + np.array([0.0, lift + REST_GAP, 0.0])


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
            if c.object_type == "Cabinet" and lo[1] + VANITY_CABINET < b.lo[1] < hi[1]:
                hi[1] = b.lo[1]
                c.set_bounds(lo, hi)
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
            if (best[1] - best[0]) < COUNTER_PART_MIN or (best[3] - best[2]) < COUNTER_PART_MIN:
                continue
            c.set_span(0, best[0], best[1])
            c.set_span(2, best[2], best[3])
