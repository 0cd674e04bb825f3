"""The Renderer: a Scene and an AgentPose in, a Frame (RGB, instances, depth, per-object stats) out.

Objects are axis-aligned boxes; the renderer ray-casts them with the kernels in kernels.py:
a ray table per (rotation, horizon), exact per-row pixel spans per box, nearest boxes first,
then one texel fetch per pixel from textures baked per material (appearance.py). Depth is
z-depth (metres along the optical axis, AI2-THOR's convention), not the distance along the ray.
A Renderer keeps scratch buffers and caches: use one per thread.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stages.world.render import kernels
from stages.world.render.appearance import MIP_OFFSETS, TEXELS, TextureStore
from stages.world.render.camera import CAMERA_HEIGHT, Intrinsics, ViewRays, view_rays
from stages.world.scene import AgentPose, Scene, WorldObject

# Receptacles whose contents sit inside their box: drawn by their far faces so the contents are
# in front of them (an open openable is drawn the same way; a closed one hides its contents).
BASINS = frozenset(
    "SinkBasin BathtubBasin Sink Bathtub Bowl Pot Pan Plate Cup Mug GarbageCan Box LaundryHamper "
    "Toilet Cart Tray".split()
)

# The direction towards the light (normalised below): from above, to the right, from behind, so
# each of a box's six faces gets its own brightness.
LIGHT = (0.36, 0.8, -0.48)

# Texture origin of the room's surfaces: world coordinates shifted positive, so the texel
# wrap-around is seamless.
_ROOM_ORIGIN = -64.0
_ROOM_MARGIN = 1e-3  # metres


@dataclass
class Frame:
    """One rendered view.

    instance holds an index into object_ids (the objects with at least one pixel, in the
    scene's order) or -1 for floor, walls, ceiling and nothing. pixels, boxes and distances
    are aligned with object_ids: pixel count, screen box (x0, y0, x1, y1 in pixels, x1 and y1
    exclusive) and the distance from the camera to the nearest point of the object's box.
    """

    rgb: np.ndarray  # (H, W, 3) uint8
    instance: np.ndarray  # (H, W) int32
    depth: np.ndarray  # (H, W) float32, z-depth in metres, at most Renderer.far (also where nothing was hit)
    object_ids: list[str]
    pixels: np.ndarray  # (n,) int32
    boxes: np.ndarray  # (n, 4) int32
    distances: np.ndarray  # (n,) float32, metres

    def index(self, object_id: str) -> int | None:
        """The instance index of an object, or None if it has no pixel in this frame."""
        try:
            return self.object_ids.index(object_id)
        except ValueError:
            return None

    def mask(self, object_id: str) -> np.ndarray:
        """(H, W) bool: the object's pixels (all False if it is not visible)."""
        i = self.index(object_id)
        if i is None:
            return np.zeros(self.instance.shape, dtype=bool)
        return self.instance == i


@dataclass(frozen=True)
class VisibleObject:
    """An object that has pixels in a frame, with the figures the world's info needs."""

    object_id: str
    object_type: str
    pixels: int
    bbox: tuple[int, int, int, int]  # x0, y0, x1, y1 (x1, y1 exclusive)
    distance: float  # camera to the nearest point of its box, metres


class Renderer:
    """Ray-casts a Scene's boxes and room from an agent's camera; deterministic, single-threaded."""

    def __init__(
        self,
        width: int = 300,
        height: int = 300,
        fov: float = 60.0,
        camera_height: float = CAMERA_HEIGHT,
        far: float = 20.0,
        basins: frozenset[str] | set[str] = BASINS,
    ) -> None:
        if width <= 0 or height <= 0:
            raise ValueError(f"Renderer: width and height must be positive, got {width}x{height}")
        if not 0.0 < fov < 180.0:
            raise ValueError(f"Renderer: fov must be in (0, 180) degrees, got {fov}")
        self.intrinsics = Intrinsics(width, height, fov)
        self.camera_height = camera_height
        self.far = far
        self.basins = frozenset(basins)
        self.near = 1e-3  # a box whose entry is nearer than this contains the camera: skipped
        self._views: dict[tuple[float, float], ViewRays] = {}
        light = np.asarray(LIGHT, dtype=np.float64) / np.linalg.norm(LIGHT)
        # Brightness of a face seen along a ray with d[axis] < 0 (index 2*axis) or > 0 (2*axis+1):
        # its normal is -sign(d) along the axis; a two-sided Lambert term keeps all six distinct.
        face_light = np.array([0.55 + 0.4 * s * light[a] for a in range(3) for s in (1.0, -1.0)])
        self._textures = TextureStore(face_light)
        self._mip_offsets = np.array(MIP_OFFSETS, dtype=np.int64)
        self._zbuf: np.ndarray | None = None
        self._idbuf: np.ndarray | None = None
        self._face: np.ndarray | None = None

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def height(self) -> int:
        return self.intrinsics.height

    def camera(self, pose: AgentPose) -> np.ndarray:
        """The camera position (3,): above the agent by camera_height (AI2-THOR's 0.675 m)."""
        return np.array([pose.x, pose.y + self.camera_height, pose.z], dtype=np.float64)

    def view(self, rotation: float, horizon: float) -> ViewRays:
        """The ray table of a view, built on first use and kept."""
        key = (float(rotation) % 360.0, float(horizon))
        rays = self._views.get(key)
        if rays is None:
            rays = self._views[key] = view_rays(self.intrinsics, key[0], key[1])
        return rays

    def _buffers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The z-, id- and face-buffers, reused across frames (cast_room overwrites them)."""
        if self._zbuf is None:
            npx = self.width * self.height
            self._zbuf = np.empty(npx, dtype=np.float32)
            self._idbuf = np.empty(npx, dtype=np.int32)
            self._face = np.empty(npx, dtype=np.int8)
        return self._zbuf, self._idbuf, self._face

    def drawn(self, scene: Scene) -> list[WorldObject]:
        """The objects a frame shows: every one not held and not removed, in scene order."""
        return [o for o in scene.objects.values() if not (o.held or o.removed)]

    def render(self, scene: Scene, pose: AgentPose) -> Frame:
        """Render the scene from the pose: RGB, instance ids, z-depth and per-object stats."""
        w, h = self.width, self.height
        rays = self.view(pose.rotation, pose.horizon)
        origin = self.camera(pose)
        store = self._textures
        store.reserve(len(scene.objects) + kernels.ROOM_PARTS)
        objs: list[WorldObject] = []
        corners: list[np.ndarray] = []
        back: list[bool] = []
        slot_list: list[int] = []
        for o in scene.objects.values():
            if o.held or o.removed:
                continue
            objs.append(o)
            corners.append(o.center)
            corners.append(o.size)
            back.append(o.object_type in self.basins or (o.openable and o.is_open))
            slot_list.append(store.object_slot(o))
        n = len(objs)
        cs = np.array(corners, dtype=np.float64).reshape(n, 2, 3)
        lo = cs[:, 0] - 0.5 * cs[:, 1]
        hi = cs[:, 0] + 0.5 * cs[:, 1]
        # Ids 0..n-1 are the boxes, n..n+3 the room's floor, walls, ceiling and "nothing".
        ids = n + kernels.ROOM_PARTS
        slots = np.empty(ids, dtype=np.int64)
        slots[:n] = slot_list
        slots[n:] = store.room_slots(scene.floor_plan)
        lo_ids = np.full((ids, 3), _ROOM_ORIGIN)
        lo_ids[:n] = lo
        dist = box_distance(origin, lo, hi)

        npx = w * h
        zbuf, idbuf, face = self._buffers()
        xmin, xmax, zmin, zmax = scene.bounds
        # The room is a millimetre larger than its bounds, so a box face lying on the floor or a
        # wall (the inside bottom of an open fridge) is in front of it instead of tying with it.
        e = _ROOM_MARGIN
        kernels.cast_room(rays.inv, origin, np.array([xmin - e, -e, zmin - e]),
                          np.array([xmax + e, scene.ceiling + e, zmax + e]), n, zbuf, idbuf, face)
        rows = np.empty((n, 2), dtype=np.int64)
        focal = self.intrinsics.focal
        kernels.box_rows(lo, hi, origin, rays.right, rays.up, rays.forward, focal, w, h, self.near, rows)
        # Nearest first, so nearer boxes let the farther ones skip pixels; the stable sort keeps
        # ties in scene order (the result does not depend on it, only the speed does).
        order = np.argsort(dist, kind="stable")
        kernels.cast_boxes(rays.inv, w, focal, origin, rays.right, rays.up, rays.forward, lo, hi,
                           np.array(back, dtype=np.uint8), rows, order, self.near, zbuf, idbuf, face)

        rgb = np.empty((npx, 3), dtype=np.uint8)
        counts = np.zeros(ids, dtype=np.int64)
        bbox = np.empty((ids, 4), dtype=np.int64)
        bbox[:, :2] = np.iinfo(np.int64).max
        bbox[:, 2:] = -1
        kernels.shade(w, focal, origin, rays.right, rays.up, rays.forward, zbuf, idbuf, face, lo_ids, slots,
                      store.textures, TEXELS, self._mip_offsets, store.params, rgb, counts, bbox)
        depth = np.minimum(zbuf, np.float32(self.far))  # nothing hit (inf) reads as far
        seen = np.flatnonzero(counts[:n])
        lut = np.full(ids, -1, dtype=np.int32)
        lut[seen] = np.arange(len(seen), dtype=np.int32)
        inst = np.empty(npx, dtype=np.int32)
        kernels.remap(idbuf, lut, inst)

        return Frame(
            rgb=rgb.reshape(h, w, 3),
            instance=inst.reshape(h, w),
            depth=depth.reshape(h, w),
            object_ids=[objs[i].object_id for i in seen],
            pixels=counts[seen].astype(np.int32),
            boxes=bbox[seen].astype(np.int32).reshape(-1, 4),
            distances=dist[seen].astype(np.float32),
        )

    def visible_objects(self, frame: Frame, scene: Scene, pose: AgentPose | None = None) -> list[VisibleObject]:
        """The frame's visible objects with type, pixel count, screen box and distance.

        pose is accepted for symmetry with render(); the distances were computed at render time.
        """
        return [
            VisibleObject(
                object_id=oid,
                object_type=scene.objects[oid].object_type,
                pixels=int(frame.pixels[i]),
                bbox=tuple(int(v) for v in frame.boxes[i]),
                distance=float(frame.distances[i]),
            )
            for i, oid in enumerate(frame.object_ids)
        ]

    def distances(self, scene: Scene, pose: AgentPose) -> dict[str, float]:
        """Camera-to-box distance of every drawn object, visible or not (for the world's info)."""
        objs = self.drawn(scene)
        if not objs:
            return {}
        lo = np.array([o.lo for o in objs], dtype=np.float64)
        hi = np.array([o.hi for o in objs], dtype=np.float64)
        d = box_distance(self.camera(pose), lo, hi)
        return {o.object_id: float(v) for o, v in zip(objs, d, strict=True)}


def box_distance(point: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(B,) distance from a point to the nearest point of each box (0 inside the box)."""
    gap = np.maximum(np.maximum(lo - point, point - hi), 0.0)
    return np.sqrt((gap * gap).sum(axis=1))
