"""Fixture rules: the floor plan's fixtures placed from their ids, then fitted to each other.

Each rule changes the dict of fixtures (objectId -> box) in place; :data:`FIXTURE_RULES` in
``build`` lists them in the order they run.
"""

from __future__ import annotations

import math

import numpy as np

from stages.world.objects import TYPES, id_position, unknown_type_message
from stages.world.reconstruct.boxes import (
    _footprint_distance,
    _is_container,
    _overlaps,
    _recording_type_warnings,
)
from stages.world.reconstruct.index import FloorPlanIndex
from stages.world.reconstruct.pivots import fixture_from_id
from stages.world.reconstruct.placement import separate_overlaps
from stages.world.scene import WorldObject

LONG_SURFACES = frozenset({"CounterTop", "DiningTable", "Desk", "Dresser", "TVStand"})
# A long surface grows to the spot LONG_SURFACE_AHEAD in front of an expert who used it from farther
# than LONG_SURFACE_FAR from its box.
LONG_SURFACE_FAR, LONG_SURFACE_AHEAD = 1.0, 0.55
DUPLICATE_ID_TOL = 0.011  # ids of one type this close (metres, per axis) are one object
FURNITURE_WITH_DRAWERS = frozenset({"Dresser", "Desk", "SideTable", "TVStand", "CoffeeTable", "Cart", "DiningTable",
                                    "Shelf"})
FURNITURE_SLAB = 0.05  # furniture holding drawers is only its top slab, this thick
REST_GAP = 0.001  # what is stood on a surface clears it by this much
FAUCET_REACH = 0.6  # a faucet serves the sink or tub below it within this horizontal distance
# Countertop appliances: they stand on the surface under them.
APPLIANCES = frozenset({"Microwave", "CoffeeMachine", "Toaster"})
VANITY_CABINET = 0.2  # a cabinet ends below a basin when it reaches at least this far under the basin's floor
COUNTER_PART_MIN = 0.1  # a counter keeps a part beside its sink only as wide and deep as this
MIN_EXTENT = 0.01  # no box is thinner than this


def place_fixtures_at_their_ids(objs: dict[str, WorldObject], index: FloorPlanIndex, problems: list[str]) -> None:
    """Every fixture id of the floor plan is a box at AI2-THOR's pivot (an id with no position is a problem)."""
    with _recording_type_warnings():
        for oid, poses in sorted(index.static_ids.items()):
            try:
                objs[oid] = fixture_from_id(oid, poses, index.pose_points)
            except ValueError as exc:
                problems.append(f"{index.floor_plan}: objectId '{oid}' cannot be placed ({exc})")


def basins_imply_their_sinks(objs: dict[str, WorldObject], index: FloorPlanIndex) -> None:
    """A basin implies its sink or bathtub (the parent part carries the faucet-side geometry)."""
    with _recording_type_warnings():
        for oid in list(objs):
            parts = oid.split("|")
            if len(parts) == 5 and parts[4] in ("SinkBasin", "BathtubBasin"):
                root = "|".join(parts[:4])
                if root not in objs:
                    objs[root] = fixture_from_id(root, index.static_ids.get(oid, []), index.pose_points)


def report_unknown_types(objs: dict[str, WorldObject], index: FloorPlanIndex, problems: list[str]) -> None:
    """A fixture type the extent table lacks gets the default box, and the floor plan says so."""
    problems += [unknown_type_message(index.floor_plan, o.object_type, f"objectId '{k}'")
                 for k, o in objs.items() if o.object_type not in TYPES]


def merge_duplicate_ids(objs: dict[str, WorldObject], index: FloorPlanIndex, aliases: dict[str, str]) -> None:
    """Ids of one type within a centimetre name one object (files disagree in the last digit): the most used stays."""
    # e.g. Ottoman|-00.58|+00.01|+01.05 and Ottoman|-00.58|+00.00|+01.05; the others become aliases
    uses = {k: len(v) for k, v in index.static_ids.items()}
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


def separate_same_type_fixtures(objs: dict[str, WorldObject]) -> None:
    """AI2-THOR's fixtures of one type never interpenetrate (two side-by-side cabinets only touch)."""
    separate_overlaps(objs, static=True)


def long_surfaces_reach_where_experts_used_them(objs: dict[str, WorldObject], index: FloorPlanIndex) -> None:
    """A long surface (an L-shaped counter is one object) reaches every spot an expert used it from."""
    # Grown to the point LONG_SURFACE_AHEAD ahead of each such pose when the box is farther than
    # LONG_SURFACE_FAR from it.
    for oid, o in objs.items():
        if o.object_type not in LONG_SURFACES:
            continue
        for x, z, rot, _ in index.static_ids.get(oid, []):
            if _footprint_distance(o, x, z) <= LONG_SURFACE_FAR:
                continue
            lo, hi = o.lo, o.hi
            px = x + LONG_SURFACE_AHEAD * round(math.sin(math.radians(rot)))
            pz = z + LONG_SURFACE_AHEAD * round(math.cos(math.radians(rot)))
            o.set_bounds(np.array([min(lo[0], px), lo[1], min(lo[2], pz)]),
                         np.array([max(hi[0], px), hi[1], max(hi[2], pz)]))


def cut_sinks_out_of_counters(objs: dict[str, WorldObject]) -> None:
    """AI2-THOR's counters have a hole for the sink: a counter keeps its largest part that covers no sink."""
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


def end_cabinets_below_basins(objs: dict[str, WorldObject]) -> None:
    """A vanity cabinet (or drawer) under a sink ends where the basin begins: the basin's contents are not in it."""
    basins = [o for o in objs.values() if o.object_type == "SinkBasin"]
    for c in objs.values():
        if c.object_type not in ("Cabinet", "Drawer"):
            continue
        for b in basins:
            lo, hi = c.lo.copy(), c.hi.copy()
            if not (b.lo[0] < hi[0] and lo[0] < b.hi[0] and b.lo[2] < hi[2] and lo[2] < b.hi[2]):
                continue
            if c.object_type == "Cabinet" and lo[1] + VANITY_CABINET < b.lo[1] < hi[1]:
                hi[1] = b.lo[1]  # its top comes down to the basin's floor
                c.set_bounds(lo, hi)
            elif c.object_type == "Drawer" and lo[1] < b.lo[1] < hi[1] and hi[1] - b.lo[1] <= lo[1]:
                # Too shallow to cut: a vanity drawer is below the basin, so it goes down by the overlap.
                c.center = c.center - np.array([0.0, hi[1] - b.lo[1], 0.0])


def open_up_furniture_with_drawers(objs: dict[str, WorldObject]) -> None:
    """Drawers and cabinets are parts of dressers and desks: furniture holding any is only its top slab."""
    parts = [o for o in objs.values() if o.object_type in ("Drawer", "Cabinet", "Safe")]
    for f in objs.values():
        if f.object_type in FURNITURE_WITH_DRAWERS and any(_overlaps(f, d) for d in parts):
            top = f.hi[1]
            h = min(FURNITURE_SLAB, f.size[1])
            f.center = np.array([f.center[0], top - h / 2, f.center[2]])
            f.size = np.array([f.size[0], h, f.size[2]])


def stand_burners_on_counters(objs: dict[str, WorldObject]) -> None:
    """A stove burner sits on top of the counter around it."""
    counters = [o for o in objs.values() if o.object_type == "CounterTop"]
    for b in objs.values():
        if b.object_type != "StoveBurner":
            continue
        for c in counters:
            if _overlaps(b, c) and b.lo[1] < c.hi[1]:
                b.center = b.center + np.array([0.0, c.hi[1] - b.lo[1] + REST_GAP, 0.0])


def stand_appliances_on_surfaces(objs: dict[str, WorldObject]) -> None:
    """AI2-THOR's appliances stand on the surface under them, not sunk into it (what is put in would be hidden)."""
    surfaces = [o for o in objs.values() if o.receptacle and o.object_type not in APPLIANCES
                and not _is_container(o.object_type)]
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


def stand_faucets_on_sinks(objs: dict[str, WorldObject], reach: float = FAUCET_REACH) -> None:
    """A faucet stands on the sink or tub it serves (a wall-mounted one's id is well above the rim)."""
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
        lo[1] = s.hi[1]  # its box reaches down to the rim of the nearest one below it
        f.set_bounds(lo, hi)


def no_inverted_boxes(objs: dict[str, WorldObject]) -> None:
    """Every box keeps some thickness, however much the rules before it cut."""
    for o in objs.values():
        o.size = np.maximum(o.size, MIN_EXTENT)


def number_fixture_appearances(objs: dict[str, WorldObject]) -> None:
    """Each fixture instance has its own appearance seed (its colour and texture), by id."""
    for i, oid in enumerate(sorted(objs)):
        objs[oid].appearance = i
