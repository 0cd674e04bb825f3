"""Clearance rules: furniture cut back from the movable objects it does not hold.

AI2-THOR's objects never interpenetrate, and what stands below a counter's or a table's edge is in
view there; our furniture boxes are guesses around their ids, too big in both ways.
"""

from __future__ import annotations

import numpy as np

from stages.world.reconstruct.boxes import _overlaps
from stages.world.scene import WorldObject

# Tubs stand on the floor and are open above: what overlaps them lies in them (drawn by their far
# faces, it shows), so they are never cut back from it.
TUBS = frozenset({"Bathtub", "BathtubBasin"})
MIN_KEEP = 0.35  # a furniture box is cut back from an object only if this share of it stays
# A table top is what things are put on: it keeps at least TABLE_TOP_KEEP when cut.
TABLE_TOPS = frozenset({"Desk", "DiningTable", "SideTable", "CoffeeTable", "TVStand", "Dresser"})
TABLE_TOP_KEEP = 0.6
# Static receptacles that stand free on the floor, not built into the furniture around them.
FREE_STANDING = frozenset({"GarbageCan", "LaundryHamper"})
# Furniture whose guessed box overhangs what ALFRED's views show below its front edge: counters,
# sinks, shelves, drawers and the tops of tables and desks (an object under a table's edge that an
# expert picks up is in view in AI2-THOR, so the top does not reach over it there).
OVERHANGING = frozenset({"CounterTop", "Drawer", "Shelf", "Sink", "SinkBasin", "Desk", "DiningTable", "SideTable",
                         "CoffeeTable", "TVStand", "Dresser"})
# A box hangs over an object when its bottom is at most HANG_REACH above the object's top (or
# HANG_TOUCH below it).
HANG_REACH, HANG_TOUCH = 1.0, 0.02
# A cabinet whose box starts between a counter top's height and 1.5 m is hung over the counter, where
# the agent looks past its front edge; higher wall cabinets are above its view of the counter (cutting
# them back from what stands a metre below hid them from where experts open them).
HUNG_CABINET = (0.9, 1.5)
# Furniture that is a top on legs: what stands under it is seen between the legs; its box is then
# only the top, TOP_SLAB thick.
OPEN_BELOW = frozenset({"Desk", "DiningTable", "SideTable", "CoffeeTable"})
TOP_SLAB = 0.06


def _keep_part(s: WorldObject, o: WorldObject, column: bool, keep_at_least: float) -> tuple[int, float, float] | None:
    """(axis, low, high) of the largest part of ``s`` beside ``o`` (for a ``column`` overhang, beside it
    horizontally), if it keeps at least ``keep_at_least`` of ``s`` along that axis."""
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
    return best[1:] if best is not None else None


def clear_furniture_from_objects(objects: dict[str, WorldObject], min_keep: float = MIN_KEEP) -> None:
    """AI2-THOR's objects never interpenetrate: furniture is cut back from what it does not hold (or overhangs)."""
    # A cabinet box that holds part of a cup standing in the neighbouring cabinet (one interior, two
    # doors), or a drawer box around what lies in the drawer below it, is too big there. Each such box
    # shrinks, from the side that costs it least, just enough to clear the object, unless less than
    # ``min_keep`` of it would stay; counters, sinks, drawers and shelves are also cut back from what
    # stands below their front edge, or from a free-standing receptacle.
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
        near = foot & (((s_lo[:, 1] < ohi[1]) & (olo[1] < s_hi[:, 1])) | (hangs & (gap >= -HANG_TOUCH) & (gap <= HANG_REACH)))
        for k in np.flatnonzero(near):
            s = statics[k]
            if s.object_id in keep or s.object_type in TUBS:
                continue
            column = _hangs_over(s) and _overhangs(s, o)
            keep_at_least = max(min_keep, TABLE_TOP_KEEP) if s.object_type in TABLE_TOPS else min_keep
            if not (column or _overlaps(o, s)):
                continue
            part = _keep_part(s, o, column, keep_at_least)
            if part is None:
                continue
            axis, new_lo, new_hi = part
            if column and any(c.parent == s.object_id and not (new_lo <= c.center[axis] <= new_hi)
                              for c in objects.values()):
                continue  # it would strand what stands on it
            s.set_span(axis, new_lo, new_hi)
            s_lo[k], s_hi[k] = s.lo, s.hi


def _hangs_over(s: WorldObject) -> bool:
    """Furniture whose box may reach over what stands below its front edge: the OVERHANGING types and
    cabinets hung just above counter height (their boxes guessed around their door ids)."""
    lo, hi = HUNG_CABINET
    return s.object_type in OVERHANGING or (s.object_type == "Cabinet" and lo <= s.lo[1] < hi)


def _overhangs(s: WorldObject, o: WorldObject, reach: float = HANG_REACH) -> bool:
    """``s`` hangs over ``o``: above it (within ``reach``) with overlapping footprints. AI2-THOR's
    counters, sinks and shelves do not reach over what stands below them the way a box guessed
    from their id does; the agent looking down past their front edge sees it."""
    gap = s.lo[1] - o.hi[1]
    return (-HANG_TOUCH <= gap <= reach and s.lo[0] < o.hi[0] and o.lo[0] < s.hi[0]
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


def open_tables_above_what_stands_under(objects: dict[str, WorldObject]) -> None:
    """AI2-THOR shows what stands under a table or desk between its legs: its box is then only its top."""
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
                s.set_bounds(lo, hi)
                break
