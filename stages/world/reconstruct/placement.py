"""Placement rules: where a scene's movable objects rest and what holds them.

Each rule changes the dict of a scene's objects in place; :data:`SCENE_RULES` in ``build`` lists
them, with the other scene rules, in the order they run.
"""

from __future__ import annotations

import numpy as np

from stages.alfred.records import Trajectory
from stages.world.reconstruct.boxes import _footprint_distance, _is_container, _overlap_fraction
from stages.world.scene import WorldObject

# Movable receptacles that hold things in or on them (ALFRED's movable receptacles).
MOVABLE_HOLDERS = frozenset({"Bowl", "Box", "Cup", "Mug", "Pan", "Plate", "Pot"})
MIN_OVERLAP_SCALE = 0.4  # two overlapping boxes shrink to touch, to no less than this share of their size
FLOOR_GAP = 0.001  # what lay under the floor lies this far above it
# A loose object at most CONTAINER_REACH below a container's floor lies in it; the floor comes down to
# CONTAINER_FLOOR_GAP under it.
CONTAINER_REACH, CONTAINER_FLOOR_GAP = 0.15, 0.01
# Containment (infer_containment): an object with LEANING_OVERLAP of its box inside a movable holder is
# in it; in a container, its centre is CONTAINER_INSET inside the box's footprint, at most CONTAINER_BELOW
# under its floor, and its bottom CONTAINER_TOP_INSET under its top; on a surface, its centre is over
# the footprint widened by SURFACE_OVERHANG and its bottom within SURFACE_GAP of the top (a fixed surface
# scores FIXED_SURFACE_PENALTY worse than a movable one). Containers rank before holders, holders
# before surfaces (CONTAINER_RANK, HOLDER_RANK).
LEANING_OVERLAP = 0.1
CONTAINER_INSET, CONTAINER_BELOW, CONTAINER_TOP_INSET = 0.03, 0.05, 0.03
SURFACE_OVERHANG, SURFACE_GAP = 0.06, 0.12
FIXED_SURFACE_PENALTY = 0.01
CONTAINER_RANK, HOLDER_RANK = -1.0, -0.5
# An object sunk at most REST_DEPTH into its surface rests REST_LIFT above its top.
REST_DEPTH, REST_LIFT = 0.06, 0.002
# An unsupported object (bottom above ON_FLOOR) lies on the surface within SETTLE_REACH horizontally and
# SETTLE_GAP vertically.
ON_FLOOR, SETTLE_REACH, SETTLE_GAP = 0.1, 0.3, 0.12
# What lies below TUB_FLOOR within TUB_REACH of a bathtub's basin lies in it; the tub grows to TUB_PAD past it.
TUB_FLOOR, TUB_REACH, TUB_PAD = 0.25, 0.3, 0.02


def separate_overlaps(objects: dict[str, WorldObject], min_scale: float = MIN_OVERLAP_SCALE, static: bool = False) -> None:
    """Shrink movable objects (``static=True``: fixtures of one type) whose boxes interpenetrate until they only touch.

    An overlap means our typical extents are too big for where the poses put them (a knife beside a
    lettuce); shrinking along the axis on which they are furthest apart keeps every position and lets
    each be seen."""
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


def separate_overlapping_movables(objects: dict[str, WorldObject]) -> None:
    """AI2-THOR's physics never lets two objects overlap: overlapping movable boxes shrink until they touch."""
    separate_overlaps(objects)


def lift_above_floor(objects: dict[str, WorldObject]) -> None:
    """Nothing movable lies under the floor: a cloth whose pose is its centre at y = 0 lies on the floor."""
    for o in objects.values():
        if not o.static and o.lo[1] < 0.0:
            o.center = o.center + np.array([0.0, FLOOR_GAP - o.lo[1], 0.0])


def grow_tubs_to_what_lies_at_their_floor(objects: dict[str, WorldObject], reach: float = TUB_REACH,
                                          floor: float = TUB_FLOOR) -> None:
    """Nothing is dropped behind a tub in AI2-THOR: what lies low just outside one lies in its (grown) basin."""
    for basin in [o for o in objects.values() if o.static and o.object_type == "BathtubBasin"]:
        tub = objects.get("|".join(basin.object_id.split("|")[:4]))
        for o in objects.values():
            if o.static or o.parent is not None or o.lo[1] >= floor:
                continue
            d = _footprint_distance(basin, o.center[0], o.center[2])
            if d == 0.0 or d > reach:  # in it already, or too far
                continue
            for b in (basin, tub):  # both grow horizontally to hold it
                if b is None:
                    continue
                lo, hi = b.lo.copy(), b.hi.copy()
                for a in (0, 2):
                    lo[a] = min(lo[a], o.lo[a] - TUB_PAD)
                    hi[a] = max(hi[a], o.hi[a] + TUB_PAD)
                b.set_bounds(lo, hi)
            o.parent = basin.object_id


def _holding_score(o: WorldObject, r: WorldObject, contained: bool) -> float | None:
    """How well receptacle ``r`` (``contained``: a container) holds ``o`` (lower is better; containers, then
    holders, then surfaces), or None."""
    lo, hi = r.lo, r.hi
    if not r.static and r.object_type in MOVABLE_HOLDERS and not o.receptacle:
        # A spoon leaning in a cup or a knife lying across a plate has its pivot off the
        # holder's footprint; a box overlap AI2-THOR's physics would not allow says it is in it.
        frac = _overlap_fraction(o, r)
        if frac >= LEANING_OVERLAP:
            return HOLDER_RANK - frac
    c = o.center
    # Inside a container: the centre well within its box (boxes are generous guesses);
    # on a surface: the centre over its footprint.
    pad = -CONTAINER_INSET if contained else SURFACE_OVERHANG
    if not (lo[0] - pad <= c[0] <= hi[0] + pad and lo[2] - pad <= c[2] <= hi[2] + pad):
        return None
    if contained:
        # Inside means its bottom is below the container's top: a CD lying on a
        # nightstand is on it, not in its drawer.
        if not (lo[1] - CONTAINER_BELOW <= c[1] and o.lo[1] <= hi[1] - CONTAINER_TOP_INSET):
            return None
        return CONTAINER_RANK - float(np.prod(r.size))  # the smallest container holding it wins
    gap = o.lo[1] - hi[1]
    if not -SURFACE_GAP <= gap <= SURFACE_GAP:
        return None
    return abs(gap) + (0.0 if not r.static else FIXED_SURFACE_PENALTY)  # a plate on a counter beats the counter


def _rest_on_parents(objects: dict[str, WorldObject], placed: list[WorldObject]) -> None:
    """Lift each object sunk into its surface onto the surface's top, carrying what is in or on it."""
    children: dict[str, list[WorldObject]] = {}
    for o in placed:
        children.setdefault(o.parent, []).append(o)
    for o in placed:
        r = objects[o.parent]
        if not _is_container(r.object_type) and r.hi[1] - REST_DEPTH <= o.lo[1] < r.hi[1]:
            # Pose heights are a few cm off our box tops, and an object sunk into its support would be
            # hidden by it (deeper means our top is wrong).
            lift = np.array([0.0, r.hi[1] - o.lo[1] + REST_LIFT, 0.0])
            todo, seen = [o], set()
            while todo:
                x = todo.pop()
                if x.object_id in seen:
                    continue
                seen.add(x.object_id)
                x.center = x.center + lift
                todo.extend(children.get(x.object_id, []))


def infer_containment(objects: dict[str, WorldObject]) -> None:
    """Each movable object is in the container holding its centre, else on the receptacle right under it."""
    recs = [(o, _is_container(o.object_type)) for o in objects.values() if o.receptacle]
    placed: list[WorldObject] = []
    for o in objects.values():
        if o.static or o.parent is not None:
            continue
        best: tuple[float, WorldObject] | None = None
        for r, contained in recs:
            if r is o or r.object_id == o.object_id:
                continue
            score = _holding_score(o, r, contained)
            if score is not None and (best is None or score < best[0]):
                best = (score, r)
        if best is not None:
            o.parent = best[1].object_id
            placed.append(o)
    # Parents are decided first, from the poses as they are (a mug raised onto its table before the
    # spoon in it was looked at would leave the spoon behind); then each rests on its surface.
    _rest_on_parents(objects, placed)


def lower_containers_to_contents(objects: dict[str, WorldObject], reach: float = CONTAINER_REACH) -> None:
    """A loose object just below a cabinet's, drawer's or safe's floor lies in it: the floor comes down to hold it."""
    # Our box's floor is guessed from the type table, the object's pose is AI2-THOR's; left as it was,
    # the floor would hide the object when the container is open.
    boxes = [o for o in objects.values() if o.static and o.openable and _is_container(o.object_type)]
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
        blo[1] = o.lo[1] - CONTAINER_FLOOR_GAP
        b.set_bounds(blo, bhi)
        o.parent = b.object_id


def free_what_is_taken_from_closed(objects: dict[str, WorldObject], traj: Trajectory,
                                   aliases: dict[str, str]) -> None:
    """AI2-THOR lets nothing be taken out of a closed container: what is taken before it is opened was not in it."""
    # Freed, it is then cut clear of the container's box like any furniture.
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


def basins_hold_what_lies_in_sinks(objects: dict[str, WorldObject]) -> None:
    """AI2-THOR's receptacle in a sink or tub is its basin (``Sink|...|SinkBasin``): what lies in one is in it."""
    for o in objects.values():
        p = objects.get(o.parent) if o.parent else None
        if o.static or p is None or p.object_type not in ("Sink", "Bathtub"):
            continue
        basin = f"{p.object_id}|{p.object_type}Basin"
        if basin in objects:
            o.parent = basin


def settle_unsupported(objects: dict[str, WorldObject], reach: float = SETTLE_REACH, gap: float = SETTLE_GAP) -> None:
    """Nothing movable floats in AI2-THOR: an unsupported object lies on the nearest fixed surface at its height."""
    # A fixed, non-openable receptacle whose top is at the object's bottom and whose footprint is
    # within ``reach`` (our surfaces are cut-back guesses).
    surfaces = [r for r in objects.values() if r.static and r.receptacle and not r.openable
                and not _is_container(r.object_type)]
    for o in objects.values():
        if o.static or o.parent is not None or o.lo[1] < ON_FLOOR:
            continue
        c = o.center
        best = None
        for r in surfaces:
            if abs(o.lo[1] - r.hi[1]) > gap:
                continue
            d = _footprint_distance(r, c[0], c[2])
            if d <= reach and (best is None or (d, abs(o.lo[1] - r.hi[1])) < best[0]):
                best = ((d, abs(o.lo[1] - r.hi[1])), r)
        if best is not None:
            o.parent = best[1].object_id
