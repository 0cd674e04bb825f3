"""The generator's view of the world's rules: camera, visibility, 1.5 m reach and poses.

The planner picks, for every object it interacts with, a grid pose from which the object is in the
60 degree view, unoccluded by furniture and within 1.5 m of the camera (nearest point of its box,
as the world measures it). The camera sits CAMERA_HEIGHT (0.675 m) above the agent's y, as in stages/world/render.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from stages.world.render.camera import CAMERA_HEIGHT

GRID = 0.25
AGENT_Y = 0.9009992  # the agent's y in init_action (ALFRED's value)
CAMERA_UP = CAMERA_HEIGHT  # the camera is this far above the agent's y
CAMERA_Y = AGENT_Y + CAMERA_UP
REACH = 1.5  # metres, camera to the nearest point of the box
REACH_MARGIN = 0.1  # plan a little inside the world's limit
HORIZONS = (-30, -15, 0, 15, 30, 45, 60)
IMG = 300
FOV = 60.0
FOCAL = (IMG / 2) / math.tan(math.radians(FOV) / 2)
HALF_VIEW = 22.0  # degrees off the optical axis the target centre may be (the FOV half-width is 30)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box by centre and extent (metres, y up)."""

    cx: float
    cy: float
    cz: float
    sx: float
    sy: float
    sz: float
    lo: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    hi: tuple[float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # corners computed once: the placement and visibility tests read them millions of times
        object.__setattr__(self, "lo", (self.cx - self.sx / 2, self.cy - self.sy / 2, self.cz - self.sz / 2))
        object.__setattr__(self, "hi", (self.cx + self.sx / 2, self.cy + self.sy / 2, self.cz + self.sz / 2))

    def nearest_distance(self, p: tuple[float, float, float]) -> float:
        lo, hi = self.lo, self.hi
        d = [max(lo[i] - p[i], 0.0, p[i] - hi[i]) for i in range(3)]
        return math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)

    def overlaps(self, other: Box, pad: float = 0.0) -> bool:
        a_lo, a_hi, b_lo, b_hi = self.lo, self.hi, other.lo, other.hi
        return (a_lo[0] < b_hi[0] + pad and b_lo[0] < a_hi[0] + pad and a_lo[2] < b_hi[2] + pad
                and b_lo[2] < a_hi[2] + pad and a_lo[1] < b_hi[1] + pad and b_lo[1] < a_hi[1] + pad)


@dataclass(frozen=True)
class Pose:
    """An agent pose on the grid: cell (i, j) = (x/0.25, z/0.25), rotation, horizon."""

    i: int
    j: int
    rotation: int
    horizon: int

    @property
    def x(self) -> float:
        return self.i * GRID + 0.0

    @property
    def z(self) -> float:
        return self.j * GRID + 0.0

    def loc(self) -> str:
        """ALFRED's GotoLocation string: loc|x/0.25|z/0.25|rotation/90|horizon."""
        return f"loc|{self.i}|{self.j}|{self.rotation // 90}|{self.horizon}"


_FWD = {0: (0.0, 1.0), 90: (1.0, 0.0), 180: (0.0, -1.0), 270: (-1.0, 0.0)}


def camera_axes(rotation: int, horizon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) of the camera, the renderer's convention (positive horizon looks down)."""
    s, c = _FWD[rotation % 360]
    h = math.radians(horizon)
    forward = np.array([s * math.cos(h), -math.sin(h), c * math.cos(h)])
    up = np.array([s * math.sin(h), math.cos(h), c * math.sin(h)])
    right = np.array([c, 0.0, -s])
    return right, up, forward


def project_bbox(box: Box, pose: Pose) -> tuple[list[int], list[int]] | None:
    """The box's image bbox [x0, y0, x1, y1] and centre point from ``pose`` (None if behind the camera)."""
    right, up, fwd = camera_axes(pose.rotation, pose.horizon)
    cam = np.array([pose.x, CAMERA_Y, pose.z])
    lo, hi = box.lo, box.hi
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - cam
    zc = corners @ fwd
    if np.any(zc <= 0.02):
        zc = np.maximum(zc, 0.02)
    u = IMG / 2 + FOCAL * (corners @ right) / zc
    v = IMG / 2 - FOCAL * (corners @ up) / zc
    x0, x1 = int(np.clip(u.min(), 0, IMG - 1)), int(np.clip(u.max(), 0, IMG - 1))
    y0, y1 = int(np.clip(v.min(), 0, IMG - 1)), int(np.clip(v.max(), 0, IMG - 1))
    return [x0, y0, x1, y1], [(x0 + x1) // 2, (y0 + y1) // 2]


def _segment_hits(p: np.ndarray, q: np.ndarray, box: Box) -> bool:
    """Whether the open segment p->q passes through ``box`` (slab test)."""
    d = q - p
    t0, t1 = 0.0, 1.0
    lo, hi = box.lo, box.hi
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if p[k] <= lo[k] or p[k] >= hi[k]:
                return False
            continue
        a, b = (lo[k] - p[k]) / d[k], (hi[k] - p[k]) / d[k]
        if a > b:
            a, b = b, a
        t0, t1 = max(t0, a), min(t1, b)
        if t0 >= t1:
            return False
    return t1 > 0.02 and t0 < 0.98


def view_of(box: Box, i: int, j: int, rotation: int) -> tuple[int, float] | None:
    """The horizon that centres ``box`` from cell (i, j) facing ``rotation``, and the angle off-axis left.

    None where the box's centre is outside the usable view or the nearest point is out of reach.
    """
    cam = (i * GRID, CAMERA_Y, j * GRID)
    if box.nearest_distance(cam) > REACH - REACH_MARGIN:
        return None
    dx, dy, dz = box.cx - cam[0], box.cy - cam[1], box.cz - cam[2]
    s, c = _FWD[rotation]
    ahead = dx * s + dz * c
    if ahead < 0.15:
        return None
    side = dx * c - dz * s
    yaw = math.degrees(math.atan2(side, ahead))
    if abs(yaw) > HALF_VIEW:
        return None
    pitch = math.degrees(math.atan2(-dy, ahead))  # positive = below the camera
    horizon = min(HORIZONS, key=lambda h: (abs(h - pitch), h))
    if abs(horizon - pitch) > HALF_VIEW:
        return None
    return horizon, abs(yaw) + abs(horizon - pitch)


def line_clear(box: Box, pose: Pose, blockers: Iterable[Box]) -> bool:
    """Some sample point of the box (centre, then points towards its corners) is seen unblocked."""
    p = np.array([pose.x, CAMERA_Y, pose.z])
    blockers = list(blockers)
    for fx, fy, fz in _SAMPLES:
        q = np.array([box.cx + fx * box.sx, box.cy + fy * box.sy, box.cz + fz * box.sz])
        if not any(_segment_hits(p, q, b) for b in blockers):
            return True
    return False


# The box centre, then points 30% of the way from the centre to each face and corner direction.
_SAMPLES = [(0.0, 0.0, 0.0)] + [(a * 0.3, b * 0.3, c * 0.3) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)] \
    + [(0.0, 0.3, 0.0), (0.3, 0.0, 0.0), (-0.3, 0.0, 0.0), (0.0, 0.0, 0.3), (0.0, 0.0, -0.3)]


def best_pose(box: Box, cells: set[tuple[int, int]], blockers: list[Box], facing: int | None = None,
              rotations: tuple[int, ...] = (0, 90, 180, 270), max_gap: float | None = None) -> Pose | None:
    """The best pose to interact with ``box``: in view, in reach, unoccluded, face-on (``facing`` preferred)."""
    ci, cj = round(box.cx / GRID), round(box.cz / GRID)
    best: tuple[float, Pose] | None = None
    for di in range(-6, 7):
        for dj in range(-6, 7):
            cell = (ci + di, cj + dj)
            if cell not in cells:
                continue
            if max_gap is not None:
                x, z = cell[0] * GRID, cell[1] * GRID
                gx = max(box.lo[0] - x, 0.0, x - box.hi[0])
                gz = max(box.lo[2] - z, 0.0, z - box.hi[2])
                if math.hypot(gx, gz) > max_gap:
                    continue
            for rot in rotations:
                v = view_of(box, cell[0], cell[1], rot)
                if v is None:
                    continue
                horizon, off = v
                pose = Pose(cell[0], cell[1], rot, horizon)
                dist = math.hypot(cell[0] * GRID - box.cx, cell[1] * GRID - box.cz)
                score = off / 10.0 + abs(dist - 0.75) + 0.01 * abs(horizon - 30) / 15
                if facing is not None and rot != facing:
                    score += 1.0
                if best is not None and score >= best[0]:
                    continue
                if not line_clear(box, pose, blockers):
                    continue
                best = (score, pose)
    return None if best is None else best[1]
