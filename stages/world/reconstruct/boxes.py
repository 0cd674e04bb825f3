"""Helpers shared by the reconstruction's rules: box geometry (anchors, orientation, overlaps, segments), type tests."""

from __future__ import annotations

import contextlib
import copy
import math
import warnings
from collections.abc import Iterator

import numpy as np

from stages.world.objects import BOTTOM, TOP, TYPES, UnknownTypeWarning
from stages.world.scene import WorldObject


def _oriented_extent(info_extent: tuple[float, float, float], yaw: float) -> np.ndarray:
    """The axis-aligned extent of a box turned by ``yaw`` degrees about y (90-degree steps swap x/z)."""
    sx, sy, sz = info_extent
    r = math.radians(yaw)
    c, s = abs(math.cos(r)), abs(math.sin(r))
    return np.array([sx * c + sz * s, sy, sx * s + sz * c])


def _center_from_anchor(pos: tuple[float, float, float], size: np.ndarray, anchor: str) -> np.ndarray:
    """The centre of a box of ``size`` whose ``anchor`` point (bottom, centre or top) is at ``pos``."""
    x, y, z = pos
    if anchor == BOTTOM:
        y = y + size[1] / 2
    elif anchor == TOP:
        y = y - size[1] / 2
    return np.array([x, y, z], dtype=np.float64)


def _is_container(object_type: str) -> bool:
    """A receptacle that holds things inside (a cabinet, a drawer), not on top."""
    info = TYPES.get(object_type)
    return info is not None and info.contained


def _footprint_distance(b: WorldObject, x: float, z: float) -> float:
    """The horizontal distance from (``x``, ``z``) to ``b``'s footprint (0 inside it)."""
    lo, hi = b.lo, b.hi
    dx = max(lo[0] - x, x - hi[0], 0.0)
    dz = max(lo[2] - z, z - hi[2], 0.0)
    return math.hypot(dx, dz)


def _overlaps(a: WorldObject, b: WorldObject) -> bool:
    """The two boxes interpenetrate (touching is not overlapping)."""
    return bool(np.all(a.lo < b.hi) and np.all(b.lo < a.hi))


def _overlap_fraction(o: WorldObject, r: WorldObject) -> float:
    """The share of ``o``'s box volume inside ``r``'s box."""
    d = np.minimum(o.hi, r.hi) - np.maximum(o.lo, r.lo)
    if np.any(d <= 0):
        return 0.0
    return float(np.prod(d) / max(np.prod(o.size), 1e-12))


def _segment_interval(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, axes=(0, 1, 2)) -> tuple[float, float] | None:
    """The parameter range [t0, t1] within [0, 1] where a + t (b - a) lies inside the slabs of ``axes``."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for k in axes:
        if abs(d[k]) < 1e-12:
            if not lo[k] < a[k] < hi[k]:
                return None
            continue
        u, v = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
        if t0 >= t1:
            return None
    return t0, t1


def _copy_obj(o: WorldObject) -> WorldObject:
    """A copy of ``o`` whose box can change without changing ``o``'s (the cached fixtures stay as built)."""
    c = copy.copy(o)
    c.center = o.center.copy()
    c.size = o.size.copy()
    return c


@contextlib.contextmanager
def _recording_type_warnings() -> Iterator[None]:
    """Swallow type_info's warnings (it warns once per process): the rules say it per floor plan and scene."""
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", UnknownTypeWarning)
        yield
