"""Floor plans: a rectangular room of one of ALFRED's four kinds, furnished along its walls.

Furniture uses the world's per-type extents (stages/world/objects.py) unrotated, exactly the boxes
the world rebuilds from the objectIds, so the generator and the simulator see the same room.
Each floor plan yields ALFRED's three layout files: the reachable grid, the object types and the
static objects with the pose from which they are interacted with.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from stages.world.objects import BOTTOM, CENTER, TOP, object_id, type_info
from stages.world.procgen.geometry import GRID, Box, Pose, best_pose
from stages.world.procgen.vocab import BATHROOM, BEDROOM, KITCHEN, LIVING, SCENE_BASE
from stages.world.reconstruct import LONG_SURFACES

AGENT_CLEARANCE = 0.25  # a grid point is navigable when this far from walls and furniture footprints


def q2(v: float) -> float:
    """Round to the 2 decimals an objectId keeps, so that id and box agree exactly."""
    return round(v, 2) + 0.0


@dataclass
class Static:
    """A piece of furniture or a fixture with the world's box for its type."""

    object_id: str
    object_type: str
    box: Box
    surface: bool = False  # movable objects may rest on its top
    inside: bool = False  # movable objects may rest inside (a container)
    blocks_floor: bool = True
    role: str = ""  # e.g. "appliance-counter": a counter whose top is taken
    pose: Pose | None = None  # from where the agent interacts with it
    facing: int | None = None  # the agent's rotation when it faces this object's front

    @property
    def top(self) -> float:
        return self.box.hi[1]


@dataclass
class FloorPlan:
    """One generated room: its number, kind, walls, furniture and navigable grid."""

    scene_num: int
    kind: str
    bounds: tuple[float, float, float, float]  # x0, x1, z0, z1
    statics: list[Static] = field(default_factory=list)
    cells: set[tuple[int, int]] = field(default_factory=set)

    @property
    def name(self) -> str:
        return f"FloorPlan{self.scene_num}"

    def by_type(self, object_type: str) -> list[Static]:
        return [s for s in self.statics if s.object_type == object_type]

    def get(self, oid: str) -> Static:
        for s in self.statics:
            if s.object_id == oid:
                return s
        raise KeyError(oid)

    def blockers(self) -> list[Box]:
        return [s.box for s in self.statics]

    def layout_array(self) -> np.ndarray:
        """ALFRED's FloorPlanN-layout.npy: reachable (x, z) positions, float64, sorted by z then x."""
        pts = sorted(self.cells, key=lambda c: (c[1], c[0]))
        return np.array([[i * GRID + 0.0, j * GRID + 0.0] for i, j in pts], dtype=np.float64)

    def objects_json(self, movable_types: set[str]) -> list[str]:
        return sorted({s.object_type for s in self.statics} | movable_types)

    def openable_json(self) -> dict[str, list[float]]:
        """Static object id -> [x, z, rotation, horizon] of its interaction pose (ALFRED's openable.json).

        Every static object is listed (the world rebuilds the room from these ids); one that is never
        interacted with gets the nearest cell facing it, whose rotation tells the world its orientation.
        """
        out = {}
        for s in sorted(self.statics, key=lambda s: s.object_id):
            p = s.pose or self.nominal_pose(s)
            out[s.object_id] = [p.x, p.z, p.rotation, p.horizon]
        return out

    def nominal_pose(self, s: Static) -> Pose:
        rot = s.facing if s.facing is not None else 0
        cell = min(sorted(self.cells), key=lambda c: (c[0] * GRID - s.box.cx) ** 2 + (c[1] * GRID - s.box.cz) ** 2)
        return Pose(cell[0], cell[1], rot, 30)


def make_static(otype: str, cx: float, base_y: float, cz: float, id_parent: str | None = None,
                turned: bool = False, **kw) -> Static:
    """A static object whose box bottom is at ``base_y`` (snapped so that its id rebuilds the same box).

    ``turned``: rotated 90 degrees (x and z extents swapped), as the world turns a static object
    whose interaction pose faces along x.
    """
    info = type_info(otype)
    sx, sy, sz = info.extent
    if turned:
        sx, sz = sz, sx
    cx, cz = q2(cx), q2(cz)
    anchor_y = {BOTTOM: base_y, CENTER: base_y + sy / 2, TOP: base_y + sy}[info.anchor]
    anchor_y = q2(anchor_y)
    cy = {BOTTOM: anchor_y + sy / 2, CENTER: anchor_y, TOP: anchor_y - sy / 2}[info.anchor]
    oid = id_parent + f"|{otype}" if id_parent else object_id(otype, cx, anchor_y, cz)
    return Static(oid, otype, Box(cx, cy, cz, sx, sy, sz), **kw)


# --- room recipes ---------------------------------------------------------------------------

# Wall items: (name, weight); composite modules are built by _module below.
_NS_ITEMS = {
    KITCHEN: ["counter", "counter", "sink", "stove", "microwave", "coffee", "counter", "toaster", "shelf"],
    LIVING: ["sofa", "tvstand", "dresser", "shelf", "sidetable_lamp", "sidetable"],
    BEDROOM: ["bed", "desk_lamp", "dresser", "sidetable_lamp", "shelf", "desk"],
    BATHROOM: ["bathcounter", "sink", "bathtub", "toilet", "towelholder", "shelf"],
}
_EW_ITEMS = {
    KITCHEN: ["fridge", "garbage", "sidetable"],
    LIVING: ["armchair", "floorlamp", "garbage", "sidetable"],
    BEDROOM: ["armchair", "garbage", "sidetable_lamp"],
    BATHROOM: ["toilet", "garbage", "cart"],
}
_REQUIRED = {
    KITCHEN: ["counter", "sink", "stove", "microwave", "fridge", "counter"],
    LIVING: ["sofa", "floorlamp", "sidetable_lamp"],
    BEDROOM: ["bed", "desk_lamp", "dresser"],
    BATHROOM: ["bathcounter", "sink", "toilet", "towelholder"],
}
_DECOR = {KITCHEN: ["window", "painting", "houseplant"], LIVING: ["painting", "window", "houseplant"],
          BEDROOM: ["painting", "window", "houseplant"], BATHROOM: ["painting", "window"]}
_CENTER = {KITCHEN: ["DiningTable"], LIVING: ["CoffeeTable", "Ottoman"], BEDROOM: [], BATHROOM: []}
_SIZE = {KITCHEN: ((5.0, 7.5), (4.5, 7.0)), LIVING: ((4.5, 7.0), (4.0, 6.5)),
         BEDROOM: ((4.0, 6.0), (4.0, 6.0)), BATHROOM: ((3.5, 5.0), (3.25, 4.5))}


def _module(name: str, along: float, wall: str, bounds, rng: random.Random) -> list[Static]:
    """The statics of one wall module whose centre along the wall is ``along``."""
    x0, x1, z0, z1 = bounds

    def place(otype: str, depth_off: float = 0.0, base: float = 0.0, along_off: float = 0.0, **kw) -> Static:
        """Put ``otype`` against the wall: its back at the wall (+depth_off), bottom at ``base``."""
        ex = type_info(otype).extent
        turned = wall in ("E", "W")
        if turned:
            ex = (ex[2], ex[1], ex[0])
        if wall == "N":
            cx, cz = along + along_off, z1 - ex[2] / 2 - depth_off
        elif wall == "S":
            cx, cz = along + along_off, z0 + ex[2] / 2 + depth_off
        elif wall == "E":
            cx, cz = x1 - ex[0] / 2 - depth_off, along + along_off
        else:
            cx, cz = x0 + ex[0] / 2 + depth_off, along + along_off
        st = make_static(otype, cx, base, cz, turned=turned, **kw)
        st.facing = {"N": 0, "S": 180, "E": 90, "W": 270}[wall]
        return st

    out: list[Static] = []
    if name in ("counter", "stove", "microwave", "coffee", "toaster", "bathcounter"):
        top = place("CounterTop", base=0.85, surface=name in ("counter", "bathcounter"),
                    role="" if name in ("counter", "bathcounter") else "appliance-counter")
        out.append(top)
        if rng.random() < 0.7:
            # drawers stick out half their depth so that an open one shows its contents
            out.append(place("Drawer", depth_off=type_info("CounterTop").extent[2] - 0.25, base=0.62,
                             along_off=-0.45, inside=True))
        if rng.random() < 0.7:
            out.append(place("Cabinet", base=1.55, along_off=0.45, inside=True, blocks_floor=False))
        if name == "stove":
            for k in (-0.35, 0.35):
                out.append(place("StoveBurner", depth_off=0.2, base=0.9, along_off=k, surface=True,
                                 blocks_floor=False))
        elif name == "microwave":
            out.append(place("Microwave", depth_off=0.05, base=0.9, along_off=0.2, inside=True, blocks_floor=False))
        elif name == "coffee":
            out.append(place("CoffeeMachine", depth_off=0.1, base=0.9, along_off=0.3, surface=True,
                             blocks_floor=False))
        elif name == "toaster":
            out.append(place("Toaster", depth_off=0.1, base=0.9, along_off=0.3, blocks_floor=False))
    elif name == "sink":
        sink = place("Sink", base=0.65)
        out.append(sink)
        pid = sink.object_id
        basin = make_static("SinkBasin", sink.box.cx, 0.9 - type_info("SinkBasin").extent[1] / 2, sink.box.cz,
                            id_parent=pid, inside=True, blocks_floor=False)
        basin.facing = sink.facing
        out.append(basin)
        out.append(place("Faucet", depth_off=0.0, base=0.9, blocks_floor=False))
    elif name == "fridge":
        out.append(place("Fridge", inside=True))
    elif name == "garbage":
        out.append(place("GarbageCan", depth_off=0.05, inside=True))
    elif name in ("sidetable", "sidetable_lamp"):
        st = place("SideTable", surface=True)
        out.append(st)
        if name == "sidetable_lamp":
            out.append(place("DeskLamp", depth_off=0.05, base=st.top, along_off=0.15, blocks_floor=False))
    elif name in ("desk", "desk_lamp"):
        d = place("Desk", surface=True)
        out.append(d)
        if rng.random() < 0.6:
            out.append(place("Drawer", depth_off=type_info("Desk").extent[2] - 0.25, base=d.top - 0.28,
                             along_off=0.4, inside=True))
        if name == "desk_lamp":
            out.append(place("DeskLamp", depth_off=0.05, base=d.top, along_off=-0.5, blocks_floor=False))
    elif name == "shelf":
        out.append(place("Shelf", base=1.05, surface=True, blocks_floor=False))
    elif name == "sofa":
        out.append(place("Sofa", surface=True))
    elif name == "tvstand":
        tv = place("TVStand", surface=True)
        out.append(tv)
        out.append(place("Television", depth_off=0.05, base=tv.top, along_off=0.0, blocks_floor=False))
    elif name == "dresser":
        out.append(place("Dresser", surface=True))
    elif name == "bed":
        out.append(place("Bed", surface=True))
    elif name == "armchair":
        out.append(place("ArmChair", surface=True))
    elif name == "floorlamp":
        out.append(place("FloorLamp", depth_off=0.05))
    elif name == "bathtub":
        ext = type_info("BathtubBasin").extent
        b = place("BathtubBasin", base=0.2, inside=True)
        out.append(Static(f"Bathtub|{b.object_id.split('|', 1)[1]}|BathtubBasin", "BathtubBasin", b.box,
                          inside=True, facing=b.facing))
        del ext
    elif name == "toilet":
        t = place("Toilet", surface=True)
        out.append(t)
        out.append(place("ToiletPaperHanger", base=0.65, along_off=0.45, surface=True, blocks_floor=False))
    elif name == "towelholder":
        out.append(place("HandTowelHolder", base=1.1, surface=True, blocks_floor=False))
    elif name == "cart":
        out.append(place("Cart", surface=True))
    elif name == "painting":
        out.append(place("Painting", base=1.35, blocks_floor=False))
    elif name == "window":
        out.append(place("Window", base=1.0, blocks_floor=False))
    elif name == "houseplant":
        out.append(place("HousePlant", depth_off=0.05))
    else:  # pragma: no cover - recipe typo
        raise ValueError(f"unknown module {name}")
    return out


def _width(statics: list[Static], wall: str) -> tuple[float, float]:
    """Extent of a module along its wall: (min, max) offset of its boxes."""
    k = 0 if wall in ("N", "S") else 2
    return min(s.box.lo[k] for s in statics), max(s.box.hi[k] for s in statics)


def _try_place(name: str, walls: list[str], fp: FloorPlan, rng: random.Random, tries: int = 40) -> bool:
    x0, x1, z0, z1 = fp.bounds
    for _ in range(tries):
        wall = rng.choice(walls)
        lo, hi = (x0, x1) if wall in ("N", "S") else (z0, z1)
        along = lo + rng.random() * (hi - lo)
        mod = _module(name, along, wall, fp.bounds, random.Random(rng.random()))
        a, b = _width(mod, wall)
        if a < lo + 0.05 or b > hi - 0.05:
            continue
        if any(m.box.overlaps(s.box, 0.08) for m in mod for s in fp.statics):
            continue
        # keep a walkable strip in front of every floor item
        fp.statics.extend(mod)
        return True
    return False


def _reachable(fp: FloorPlan) -> set[tuple[int, int]]:
    x0, x1, z0, z1 = fp.bounds
    feet = [s.box for s in fp.statics if s.blocks_floor]
    cells = set()
    for i in range(int(round(x0 / GRID)) + 1, int(round(x1 / GRID))):
        for j in range(int(round(z0 / GRID)) + 1, int(round(z1 / GRID))):
            x, z = i * GRID, j * GRID
            if min(x - x0, x1 - x, z - z0, z1 - z) < AGENT_CLEARANCE:
                continue
            ok = True
            for b in feet:
                lo, hi = b.lo, b.hi
                dx = max(lo[0] - x, 0.0, x - hi[0])
                dz = max(lo[2] - z, 0.0, z - hi[2])
                if dx * dx + dz * dz < AGENT_CLEARANCE ** 2 - 1e-9:
                    ok = False
                    break
            if ok:
                cells.add((i, j))
    # the largest 4-connected component
    best: set[tuple[int, int]] = set()
    seen: set[tuple[int, int]] = set()
    for c in sorted(cells):
        if c in seen:
            continue
        comp = {c}
        dq = deque([c])
        seen.add(c)
        while dq:
            i, j = dq.popleft()
            for n in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if n in cells and n not in seen:
                    seen.add(n)
                    comp.add(n)
                    dq.append(n)
        if len(comp) > len(best):
            best = comp
    return best


def generate_floor_plan(kind: str, index: int, seed: int) -> FloorPlan:
    """Floor plan number SCENE_BASE[kind] + index (index from 1), reproducible from ``seed``."""
    for attempt in range(50):
        rng = random.Random(f"floorplan:{seed}:{kind}:{index}:{attempt}")
        (wlo, whi), (dlo, dhi) = _SIZE[kind]
        w = round((wlo + rng.random() * (whi - wlo)) / GRID) * GRID
        d = round((dlo + rng.random() * (dhi - dlo)) / GRID) * GRID
        ox = round(rng.uniform(-3.0, 0.0) / GRID) * GRID
        oz = round(rng.uniform(-3.0, 0.0) / GRID) * GRID
        fp = FloorPlan(SCENE_BASE[kind] + index, kind, (ox, ox + w, oz, oz + d))
        ok = True
        for name in _REQUIRED[kind]:
            walls = ["E", "W"] if name in _EW_ITEMS[kind] else ["N", "S"]
            if not _try_place(name, walls, fp, rng):
                ok = False
                break
        if not ok:
            continue
        for _ in range(rng.randint(2, 5)):
            if rng.random() < 0.6:
                _try_place(rng.choice(_NS_ITEMS[kind]), ["N", "S"], fp, rng, tries=10)
            else:
                _try_place(rng.choice(_EW_ITEMS[kind]), ["E", "W"], fp, rng, tries=10)
        # decoration the tasks never use but a detector sees: pictures, windows, plants
        for _ in range(rng.randint(1, 3)):
            name = rng.choice(_DECOR[kind])
            _try_place(name, ["N", "S", "E", "W"], fp, rng, tries=10)
        for ctype in _CENTER[kind]:
            if rng.random() < 0.85:
                cx = ox + w / 2 + rng.uniform(-0.5, 0.5)
                cz = oz + d / 2 + rng.uniform(-0.5, 0.5)
                c = make_static(ctype, cx, 0.0, cz, surface=True)
                if not any(c.box.overlaps(s.box, 0.7) for s in fp.statics if s.blocks_floor):
                    fp.statics.append(c)
        fp.cells = _reachable(fp)
        if len(fp.cells) < 20:
            continue
        blockers = fp.blockers()
        kept = []
        for s in fp.statics:
            axis = (90, 270) if s.facing in (90, 270) else (0, 180)
            # the world grows a long surface towards any pose more than 1 m from it: stay closer
            gap = 0.95 if s.object_type in LONG_SURFACES else None
            s.pose = best_pose(s.box, fp.cells, [b for b in blockers if b is not s.box and not _contains(b, s.box)],
                               s.facing, axis, gap)
            kept.append(s)
        needed = _needed_types(kind)
        have = {s.object_type for s in kept if s.pose is not None}
        if not needed <= have:
            continue
        fp.statics = kept
        return fp
    raise RuntimeError(f"could not furnish a {kind} (floor plan {SCENE_BASE[kind] + index}) in 50 attempts")


def _contains(outer: Box, inner: Box) -> bool:
    return all(outer.lo[k] <= inner.lo[k] + 1e-6 and inner.hi[k] <= outer.hi[k] + 1e-6 for k in range(3))


def _needed_types(kind: str) -> set[str]:
    return {KITCHEN: {"CounterTop", "SinkBasin", "Faucet", "Microwave", "Fridge"},
            LIVING: {"Sofa", "FloorLamp"}, BEDROOM: {"Bed", "DeskLamp"},
            BATHROOM: {"CounterTop", "SinkBasin", "Faucet", "Toilet"}}[kind]
