"""The Simulator: ALFRED's action space and AI2-THOR's rules on a box Scene.

Navigation moves on the 0.25 m grid (a move off the grid fails), turns by 90 degrees and looks
in 15 degree steps within [-30, 60]. Interactions need an object that is visible in the current
frame and within 1.5 m of the camera; a mask is resolved to the instance with the highest IoU in
the frame's instance segmentation, ignoring the held object, exactly as ALFRED's ``va_interact``.
Heating, cooling and cleaning follow ALFRED's ``thor_env`` (objects in a Microwave toggled on,
in a Fridge being closed, in a SinkBasin when its Faucet is toggled on); slicing needs a knife
in hand and makes pieces with ALFRED's ids. The episode ends at Stop, the 10th failed action or
the 1000th step.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from stages.actions import ACTIONS, STOP, is_navigation
from stages.world.objects import SLICING_TOOLS, TYPES, type_info
from stages.world.render import Frame, Renderer
from stages.world.render.camera import camera_basis
from stages.world.scene import GRID, AgentPose, Scene, WorldObject

VISIBILITY_DISTANCE = 1.5
# Openables that slide out when opened, and by which share of their depth.
SLIDING = frozenset({"Drawer"})
DRAWER_SLIDE = 0.8
# A sliceable type this much longer than wide (a loaf of bread) is cut across its own length.
LOAF = 1.7
# AI2-THOR measures the 1.5 m from the agent's capsule (its vertical axis from 0.2 m above its
# feet to 1.5 m above its head: Physics.OverlapCapsule in the visibility check), not from the
# camera, so the reach of an object is essentially its horizontal distance from the agent.
CAPSULE_BELOW, CAPSULE_ABOVE = 0.7, 0.7 + VISIBILITY_DISTANCE
HORIZON_MIN, HORIZON_MAX = -30, 60
# Movable receptacles whose contents sit on their floor.
BASIN_LIKE = frozenset({"Bowl", "Pot", "Pan", "Cup", "Mug", "Box", "Plate", "SinkBasin", "BathtubBasin", "GarbageCan"})
MAX_STEPS = 1000
MAX_FAILS = 10


@dataclass
class StepResult:
    """What one action did: success, the error if it failed, and the object it acted on."""

    action: str
    success: bool
    error: str = ""
    object_id: str | None = None
    done: bool = False


@dataclass(frozen=True)
class VisibleObject:
    """An object with pixels in the current frame, with its distance and the 1.5 m label."""

    object_id: str
    object_type: str
    pixels: int
    distance: float
    reachable: bool
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 (x1, y1 exclusive)


@dataclass
class EpisodeState:
    """Counters and ALFRED's heated / cooled / cleaned sets (goal conditions read them)."""

    steps: int = 0
    failures: int = 0
    stopped: bool = False
    heated: set[str] = field(default_factory=set)
    cooled: set[str] = field(default_factory=set)
    cleaned: set[str] = field(default_factory=set)


class Simulator:
    """One episode's world: a scene copy, the agent and its hand; ``step`` applies ALFRED's rules."""

    def __init__(self, scene: Scene, width: int = 300, height: int = 300, fov: float = 60.0,
                 renderer: Renderer | None = None, max_steps: int = MAX_STEPS, max_fails: int = MAX_FAILS,
                 visibility_distance: float = VISIBILITY_DISTANCE) -> None:
        self.initial = scene
        self.renderer = renderer if renderer is not None else Renderer(width=width, height=height, fov=fov)
        self.max_steps = max_steps
        self.max_fails = max_fails
        self.visibility_distance = visibility_distance
        self.reset()

    # --- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the trajectory's initial state (its object poses and init_action)."""
        self.scene = self.initial.copy()
        start = self.scene.start or AgentPose(0.0, 0.0, 0, 0)
        self.pose = AgentPose(start.x, start.z, start.rotation, start.horizon, start.y)
        self.held: str | None = None
        self.state = EpisodeState()
        self._frame: Frame | None = None
        self._reach: np.ndarray | None = None

    @property
    def width(self) -> int:
        return self.renderer.width

    @property
    def height(self) -> int:
        return self.renderer.height

    @property
    def done(self) -> bool:
        s = self.state
        return s.stopped or s.failures >= self.max_fails or s.steps >= self.max_steps

    def obj(self, object_id: str) -> WorldObject:
        return self.scene.objects[object_id]

    def children(self, object_id: str) -> list[WorldObject]:
        """Objects directly in or on ``object_id``."""
        return [o for o in self.scene.objects.values() if o.parent == object_id and not o.removed]

    def receptacle_object_ids(self, object_id: str) -> list[str]:
        """AI2-THOR's ``receptacleObjectIds``: what is directly in or on the receptacle."""
        return [o.object_id for o in self.children(object_id)]

    # --- perception ----------------------------------------------------------------------
    def render(self) -> Frame:
        """The current view (cached until the next action changes something)."""
        if self._frame is None:
            self._frame = self.renderer.render(self.scene, self.pose)
            self._reach = None
        return self._frame

    @contextlib.contextmanager
    def looking(self, rotation: int) -> Iterator[Simulator]:
        """The view from the same spot at another heading, no action taken (panoramic input):
        render and perceive inside the block; pose and cached view are restored after it."""
        p = self.pose
        saved = (p.rotation, self._frame, self._reach)
        p.rotation, self._frame, self._reach = int(rotation) % 360, None, None
        try:
            yield self
        finally:
            p.rotation, self._frame, self._reach = saved

    def reach_distances(self) -> np.ndarray:
        """(n,) AI2-THOR's visibility distance of each object in the current frame (see CAPSULE_*)."""
        f = self.render()
        if self._reach is None:
            objs = [self.scene.objects[oid] for oid in f.object_ids]
            lo = np.array([o.lo for o in objs], dtype=np.float64).reshape(-1, 3)
            hi = np.array([o.hi for o in objs], dtype=np.float64).reshape(-1, 3)
            self._reach = capsule_distance(self.pose, lo, hi)
        return self._reach

    def camera(self) -> np.ndarray:
        return self.renderer.camera(self.pose)

    def visible_objects(self) -> list[VisibleObject]:
        f = self.render()
        d = self.reach_distances()
        return [
            VisibleObject(oid, self.scene.objects[oid].object_type, int(f.pixels[i]), float(d[i]),
                          bool(d[i] <= self.visibility_distance), tuple(int(v) for v in f.boxes[i]))
            for i, oid in enumerate(f.object_ids)
        ]

    def object_mask(self, object_id: str) -> np.ndarray:
        """(H, W) bool: the object's pixels in the current view."""
        return self.render().mask(self.scene.resolve(object_id))

    def distance(self, object_id: str) -> float:
        """AI2-THOR's visibility distance of any object, visible or not."""
        o = self.scene.objects[self.scene.resolve(object_id)]
        return float(capsule_distance(self.pose, o.lo[None], o.hi[None])[0])

    def resolve_mask(self, mask: np.ndarray) -> str | None:
        """The instance with the highest IoU with ``mask`` (ALFRED's va_interact; no threshold)."""
        f = self.render()
        m = np.asarray(mask).astype(bool)
        if m.shape != f.instance.shape:
            raise ValueError(f"mask has shape {m.shape}, the frame is {f.instance.shape}")
        n = len(f.object_ids)
        if n == 0 or not m.any():
            return None
        inter = np.bincount(f.instance[m] + 1, minlength=n + 1)[1:]
        union = m.sum() + f.pixels.astype(np.int64) - inter
        iou = np.where(inter > 0, inter / np.maximum(union, 1), 0.0)
        if self.held is not None:
            i = f.index(self.held)
            if i is not None:
                iou[i] = 0.0
        best = int(np.argmax(iou))
        return f.object_ids[best] if iou[best] > 0 else None

    # --- acting --------------------------------------------------------------------------
    def step(self, action: str, mask: np.ndarray | None = None, object_id: str | None = None,
             receptacle_id: str | None = None) -> StepResult:
        """Apply one action. Interactions take a mask (resolved by IoU) or an objectId; for
        PutObject the target is the receptacle (``receptacle_id`` or the mask's instance)."""
        if action not in ACTIONS:
            raise ValueError(f"unknown action '{action}' (known: {', '.join(ACTIONS)})")
        if self.done:
            return StepResult(action, False, "episode is over", done=True)
        self.state.steps += 1
        if action == STOP:
            self.state.stopped = True
            return StepResult(action, True, done=True)
        if is_navigation(action):
            err = self._navigate(action)
            target = None
        else:
            target, err = self._target(action, mask, object_id, receptacle_id)
            if not err:
                err = self._interact(action, target)
        if err:
            self.state.failures += 1
        return StepResult(action, not err, err, target, self.done)

    def _navigate(self, action: str) -> str:
        p = self.pose
        if action == "MoveAhead":
            s, c = round(math.sin(math.radians(p.rotation))), round(math.cos(math.radians(p.rotation)))
            nx, nz = p.x + GRID * s, p.z + GRID * c
            if (round(nx / GRID), round(nz / GRID)) not in self.scene.reachable:
                return "blocked: the cell ahead is not navigable"
            p.x, p.z = round(nx / GRID) * GRID, round(nz / GRID) * GRID
        elif action in ("RotateLeft", "RotateRight"):
            p.rotation = (p.rotation + (90 if action == "RotateRight" else -90)) % 360
        else:
            h = p.horizon + (15 if action == "LookDown" else -15)
            if not HORIZON_MIN <= h <= HORIZON_MAX:
                return f"horizon {h} is outside [{HORIZON_MIN}, {HORIZON_MAX}]"
            p.horizon = h
        self._frame = None
        self._reach = None
        return ""

    def _target(self, action: str, mask: np.ndarray | None, object_id: str | None,
                receptacle_id: str | None) -> tuple[str | None, str]:
        if action == "PutObject" and receptacle_id is not None:
            object_id = receptacle_id
        if mask is not None:
            try:
                oid = self.resolve_mask(mask)
            except ValueError as exc:
                return None, str(exc)
            if oid is None:
                return None, "the mask covers no object"
        elif object_id is not None:
            oid = self.scene.resolve(object_id)
            if oid not in self.scene.objects:
                return None, f"no object '{oid}' in the scene"
        else:
            return None, f"{action} needs a mask or an objectId"
        f = self.render()
        i = f.index(oid)
        if i is None:
            return oid, f"'{oid}' is not visible"
        d = float(self.reach_distances()[i])
        if d > self.visibility_distance:
            return oid, f"'{oid}' is {d:.2f} m away (more than {self.visibility_distance} m)"
        return oid, ""

    def _interact(self, action: str, oid: str) -> str:
        o = self.scene.objects[oid]
        handler = getattr(self, "_" + action)
        err = handler(o)
        if not err:
            self._frame = None
            self._reach = None
        return err

    def _PickupObject(self, o: WorldObject) -> str:
        if self.held is not None:
            return f"already holding '{self.held}'"
        if not o.pickupable:
            return f"'{o.object_id}' is not pickupable"
        parent = self.scene.objects.get(o.parent) if o.parent else None
        if parent is not None and parent.openable and not parent.is_open:
            return f"'{o.object_id}' is inside closed '{parent.object_id}'"
        o.parent = None
        self.held = o.object_id
        for c in self._carried(o):
            c.held = True
        return ""

    def _carried(self, o: WorldObject) -> list[WorldObject]:
        """The object and everything stacked in or on it (moves with it)."""
        out, todo = [], [o]
        while todo:
            x = todo.pop()
            out.append(x)
            todo.extend(self.children(x.object_id))
        return out

    def _PutObject(self, r: WorldObject) -> str:
        if self.held is None:
            return "holding nothing to put"
        h = self.scene.objects[self.held]
        if not r.receptacle:
            return f"'{r.object_id}' is not a receptacle"
        if r.openable and not r.is_open:
            return f"'{r.object_id}' is closed"
        if r.object_id == h.object_id or r.held:
            return f"cannot put '{h.object_id}' into itself"
        self._place(h, r)
        self.held = None
        return ""

    def _place(self, h: WorldObject, r: WorldObject) -> None:
        """Put ``h`` (and what it carries) on/in ``r`` where the agent looks at ``r``: the view
        ray's point on the receptacle (its top for a surface, its inside for a container),
        clamped into the receptacle, so the agent sees what it put down (ALFRED places at the
        mask's point)."""
        cam = self.camera()
        _, _, fwd = camera_basis(self.pose.rotation, self.pose.horizon)
        info = TYPES.get(r.object_type)
        contained = (info is not None and info.contained) or r.object_type in BASIN_LIKE
        lo, hi = r.lo, r.hi
        half = h.size / 2
        if contained:
            # The view ray at the receptacle's centre distance (horizontal), inside its box.
            dh = float(np.hypot(r.center[0] - cam[0], r.center[2] - cam[2]))
            hor = float(np.hypot(fwd[0], fwd[2]))
            t = dh / hor if hor > 1e-6 else 0.0
            p = cam + t * fwd
            y_lo = lo[1] + 0.01
            y_top = max(y_lo, hi[1] - h.size[1] - 0.01)
            bottom = float(np.clip(p[1] - half[1], y_lo, y_top))
            # Containers with shelves (fridges, cabinets) hold things at any height; basins and
            # bowls on their floor.
            if r.object_type in BASIN_LIKE or r.size[1] < 0.45:
                bottom = y_lo
        else:
            top = hi[1]
            t = (top - cam[1]) / fwd[1] if fwd[1] < -1e-6 else 0.8
            p = cam + max(t, 0.0) * fwd
            bottom = top + 0.002
        px = _clamp_in(p[0], lo[0], hi[0], half[0])
        pz = _clamp_in(p[2], lo[2], hi[2], half[2])
        px, pz = self._free_spot(h, r, px, pz, bottom)
        new_center = np.array([px, bottom + half[1], pz])
        delta = new_center - h.center
        for c in self._carried(h):
            c.center = c.center + delta
            c.held = False
        h.parent = r.object_id

    def _free_spot(self, h: WorldObject, r: WorldObject, px: float, pz: float, bottom: float) -> tuple[float, float]:
        """The spot nearest (px, pz) on ``r`` where ``h`` overlaps none of ``r``'s other contents
        (AI2-THOR does not stack objects into each other); (px, pz) itself if none is free."""
        others = [c for c in self.children(r.object_id) if c.object_id != h.object_id and not c.held]
        if not others:
            return px, pz
        half = h.size / 2
        y0, y1 = bottom, bottom + h.size[1]
        olo = np.array([c.lo for c in others])
        ohi = np.array([c.hi for c in others])
        lo, hi = r.lo, r.hi
        step = 0.05
        best = None
        for dx in np.arange(-0.6, 0.61, step):
            for dz in np.arange(-0.6, 0.61, step):
                x = _clamp_in(px + dx, lo[0], hi[0], half[0])
                z = _clamp_in(pz + dz, lo[2], hi[2], half[2])
                hit = ((olo[:, 0] < x + half[0]) & (ohi[:, 0] > x - half[0]) & (olo[:, 2] < z + half[2])
                       & (ohi[:, 2] > z - half[2]) & (olo[:, 1] < y1) & (ohi[:, 1] > y0))
                if hit.any():
                    continue
                d = (x - px) ** 2 + (z - pz) ** 2
                if best is None or d < best[0] - 1e-12:
                    best = (d, x, z)
        return (best[1], best[2]) if best is not None else (px, pz)

    def _OpenObject(self, o: WorldObject) -> str:
        if not o.openable:
            return f"'{o.object_id}' is not openable"
        if o.is_open:
            return f"'{o.object_id}' is already open"
        o.is_open = True
        if o.object_type in SLIDING:
            self._slide(o, self._slide_out(o))
        return ""

    def _slide_out(self, o: WorldObject) -> np.ndarray:
        """Where an opening drawer goes: out of its furniture towards the agent along its depth
        (the shorter horizontal side of its box; a drawer is wider than deep), by DRAWER_SLIDE of
        that depth (AI2-THOR's drawers slide out; their contents come out from under the top above).
        The depth axis, not the agent's offset: an agent standing off to a side would pull it sideways."""
        d = np.array([self.pose.x - o.center[0], 0.0, self.pose.z - o.center[2]])
        axis = 0 if o.size[0] <= o.size[2] else 2
        out = np.zeros(3)
        out[axis] = math.copysign(DRAWER_SLIDE * o.size[axis], d[axis])
        return out

    def _slide(self, o: WorldObject, delta: np.ndarray) -> None:
        """Move a drawer and what lies in it by ``delta``; remembered so that closing undoes it."""
        for c in self._carried(o):
            c.center = c.center + delta
        o.slid = None if o.slid is not None else delta

    def _CloseObject(self, o: WorldObject) -> str:
        if not o.openable:
            return f"'{o.object_id}' is not openable"
        if not o.is_open:
            return f"'{o.object_id}' is already closed"
        o.is_open = False
        if o.slid is not None:
            self._slide(o, -o.slid)
        if type_info(o.object_type, warn=False).cool_source:
            self.state.cooled |= set(self.receptacle_object_ids(o.object_id))
        return ""

    def _ToggleObjectOn(self, o: WorldObject) -> str:
        if not o.toggleable:
            return f"'{o.object_id}' is not toggleable"
        if o.is_on:
            return f"'{o.object_id}' is already on"
        o.is_on = True
        info = type_info(o.object_type, warn=False)
        if info.heat_source:
            self.state.heated |= set(self.receptacle_object_ids(o.object_id))
        if o.object_type == "Faucet":
            basin = self._nearest(o, ("SinkBasin", "BathtubBasin"))
            if basin is not None:
                ids = self.receptacle_object_ids(basin.object_id)
                self.state.cleaned |= set(ids)
                for c in ids:
                    self.scene.objects[c].is_dirty = False
        return ""

    def _ToggleObjectOff(self, o: WorldObject) -> str:
        if not o.toggleable:
            return f"'{o.object_id}' is not toggleable"
        if not o.is_on:
            return f"'{o.object_id}' is already off"
        o.is_on = False
        return ""

    def _SliceObject(self, o: WorldObject) -> str:
        if not o.sliceable or o.is_sliced:
            return f"'{o.object_id}' is not sliceable"
        if self.held is None or self.scene.objects[self.held].object_type not in SLICING_TOOLS:
            return "slicing needs a Knife or ButterKnife in hand"
        info = type_info(o.object_type, warn=False)
        piece = type_info(info.sliced_type, warn=False)
        n = max(info.slices, 1)
        # Pieces side by side across the agent's view (AI2-THOR cuts across the object's own
        # axis; laying them across the view keeps each piece visible from where it was cut),
        # except a loaf: it is cut across its own length (its pose's z), from that axis's far end.
        axis = 0 if self.pose.rotation % 180 == 0 else 2
        forward = True
        ex = info.extent
        if max(ex[0], ex[2]) >= LOAF * min(ex[0], ex[2]):
            r = math.radians(o.yaw)
            dx, dz = math.sin(r), math.cos(r)
            axis = 0 if abs(dx) > abs(dz) else 2
            forward = (dx if axis == 0 else dz) < 0
        length = o.size[axis]
        size = np.array(piece.extent, dtype=np.float64)
        size[axis] = max(length / n, 0.01)
        other = 2 - axis
        size[other] = min(size[other], max(o.size[other], 0.02))
        size[1] = min(size[1], o.size[1])
        for i in range(n):
            c = o.center.copy()
            k = i if forward else n - 1 - i
            c[axis] = o.lo[axis] + (k + 0.5) * length / n
            c[1] = o.lo[1] + size[1] / 2
            pid = f"{o.object_id}|{info.sliced_type}_{i}"
            self.scene.objects[pid] = WorldObject(
                object_id=pid, object_type=info.sliced_type, center=c, size=size.copy(), pickupable=True,
                parent=o.parent, appearance=o.appearance * 16 + i, is_hot=o.is_hot, is_cold=o.is_cold,
                is_sliced=True,
            )
        o.is_sliced = True
        o.removed = True
        return ""

    def _nearest(self, o: WorldObject, types: tuple[str, ...]) -> WorldObject | None:
        best = None
        for c in self.scene.objects.values():
            if c.object_type in types:
                d = float(np.linalg.norm(c.center - o.center))
                if best is None or d < best[0]:
                    best = (d, c)
        return best[1] if best else None

    # --- for goals -----------------------------------------------------------------------
    def is_visible(self, object_id: str) -> bool:
        """AI2-THOR's ``visible``: has pixels in the current frame and is within 1.5 m."""
        i = self.render().index(object_id)
        return i is not None and float(self.reach_distances()[i]) <= self.visibility_distance


def _clamp_in(v: float, lo: float, hi: float, half: float) -> float:
    """v clamped so that an object of half-width ``half`` stays within [lo, hi] (centred if wider)."""
    if hi - lo <= 2 * half:
        return (lo + hi) / 2
    return float(np.clip(v, lo + half, hi - half))


def capsule_distance(pose: AgentPose, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(B,) distance from the agent's visibility capsule axis to each box (0 when they touch)."""
    p = np.array([pose.x, 0.0, pose.z])
    gap = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    y0, y1 = pose.y - CAPSULE_BELOW, pose.y + CAPSULE_ABOVE
    gap[:, 1] = np.maximum(np.maximum(lo[:, 1] - y1, y0 - hi[:, 1]), 0.0)
    return np.sqrt((gap * gap).sum(axis=1))
