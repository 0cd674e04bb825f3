"""The world's scene model: a floor plan's navigable grid and its objects as boxes with state.

Objects are axis-aligned boxes (centre + extent, metres, y up), the level of geometry the
renderer, the visibility test and the reachability label all share. State lives on the objects
themselves so that a Simulator can snapshot and restore a scene cheaply.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

GRID = 0.25  # metres per navigation step (ALFRED's gridSize)


@dataclass
class WorldObject:
    """One object instance with ALFRED's id, its box and its state."""

    object_id: str  # ALFRED's id, e.g. "Mug|+00.35|+00.90|-01.20" or "...|AppleSliced_3"
    object_type: str  # e.g. "Mug", "CounterTop", "AppleSliced"
    center: np.ndarray  # (3,) x, y, z in metres
    size: np.ndarray  # (3,) extent along x, y, z in metres
    # properties (fixed per type, see the type table)
    pickupable: bool = False
    receptacle: bool = False
    openable: bool = False
    toggleable: bool = False
    sliceable: bool = False
    static: bool = False  # furniture and fixtures that never move
    # state
    is_open: bool = False
    is_on: bool = False
    is_sliced: bool = False
    is_hot: bool = False
    is_cold: bool = False
    is_dirty: bool = False
    is_filled: bool = False
    held: bool = False
    removed: bool = False  # e.g. the whole object after slicing, replaced by its pieces
    parent: str | None = None  # objectId of the receptacle it is in or on
    yaw: float = 0.0  # degrees about y from its object pose (which way its own axes point)
    slid: np.ndarray | None = None  # (3,) how far an open drawer has slid out (None when closed)
    appearance: int = 0  # per-instance seed for colour/texture variation

    @property
    def lo(self) -> np.ndarray:
        return self.center - self.size / 2

    @property
    def hi(self) -> np.ndarray:
        return self.center + self.size / 2

    def set_bounds(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Make the box span ``lo``..``hi`` (arrays of x, y, z)."""
        self.center, self.size = (lo + hi) / 2, hi - lo

    def set_span(self, axis: int, lo: float, hi: float) -> None:
        """Make the box span ``lo``..``hi`` along ``axis`` only; the other axes keep their centre and size."""
        center, size = self.center.copy(), self.size.copy()
        center[axis], size[axis] = (lo + hi) / 2, hi - lo
        self.center, self.size = center, size


@dataclass
class AgentPose:
    """The agent on the grid: position (x, z), heading in degrees (0 = +z, 90 = +x) and camera pitch."""

    x: float
    z: float
    rotation: int  # 0, 90, 180, 270
    horizon: int  # degrees, positive looks down (ALFRED's convention)
    y: float = 0.9  # the agent's y as in init_action; the camera sits above it

    def key(self) -> tuple[int, int, int, int]:
        """The pose on the grid: (grid x, grid z, rotation in [0, 360), horizon), as integers."""
        return (round(self.x / GRID), round(self.z / GRID), int(self.rotation) % 360, int(self.horizon))


@dataclass
class Scene:
    """A floor plan with its objects, ready for a Simulator."""

    floor_plan: str
    reachable: set[tuple[int, int]]  # navigable grid cells as (round(x/GRID), round(z/GRID))
    objects: dict[str, WorldObject]
    bounds: tuple[float, float, float, float]  # xmin, xmax, zmin, zmax of the room (walls)
    ceiling: float = 2.6
    start: AgentPose | None = None
    warnings: list[str] = field(default_factory=list)
    # objectIds that name the same object as another (AI2-THOR's ids of one object can differ in
    # the last digit between files); they resolve to the key in ``objects``.
    aliases: dict[str, str] = field(default_factory=dict)

    def resolve(self, object_id: str) -> str:
        return self.aliases.get(object_id, object_id)

    def copy(self) -> Scene:
        return copy.deepcopy(self)
