"""How things look: a per-type material (two colours, a pattern, a scale), varied per instance.

Everything derives from CRC32 hashes of names and the per-instance ``appearance`` seed, never
from Python's salted ``hash`` or a random state, so the same scene always renders the same bytes.
State shows where it is cheap: lit when on, spotted when dirty, water on top when filled, a pale
cut face on sliced pieces, and a shadowed interior on open receptacles (drawn by their back faces).

A material is baked once into 12 small RGB textures (6 face orientations, each seen from outside
and from inside) with the light, pattern, noise and state already applied, so the shading
kernel does a single texel fetch per pixel.
"""

from __future__ import annotations

import colorsys
import zlib
from dataclasses import dataclass

import numpy as np

from stages.world.scene import WorldObject

# Pattern ids (rows of pattern_atlas()).
PLAIN, STRIPES_A, STRIPES_B, CHECKER, TILES, DOTS, WAVES, GRAIN = range(8)
N_PATTERNS = 8

# Bits of a material's flags.
GLOW = 1  # toggled on: emissive tint
DIRTY = 2  # dark spots
FILLED = 4  # liquid on the top face
CUT = 8  # a sliced piece: pale flesh on its x faces

TEXELS = 16  # texels per pattern period, each way (small: the texel fetch must stay in cache)
FACES = 12  # baked faces: index 2*axis + (ray d[axis] > 0), +6 when seen from inside
# Mip levels TEXELS, TEXELS/2, ..., 1 packed one after another (box-filtered), so distant and
# grazing surfaces fetch an average instead of aliasing into moire.
MIP_SIDES = tuple(TEXELS >> level for level in range(TEXELS.bit_length()))
MIP_OFFSETS = tuple(sum(s * s for s in MIP_SIDES[:i]) for i in range(len(MIP_SIDES)))
MIP_TEXELS = sum(s * s for s in MIP_SIDES)  # texels per face, all levels


def _h(text: str) -> int:
    return zlib.crc32(text.encode("utf-8"))


def _unit(h: int, shift: int) -> float:
    """A value in [0, 1) from 8 bits of a hash."""
    return ((h >> shift) & 0xFF) / 256.0


@dataclass(frozen=True)
class Material:
    """What the shading kernel needs to colour one object's pixels."""

    c1: tuple[float, float, float]  # base colour, linear 0..1
    c2: tuple[float, float, float]  # pattern colour
    pattern: int
    freq: float  # pattern repeats per metre
    phase: float  # pattern offset (per instance)
    flags: int = 0
    grain: float = 0.08  # amplitude of the per-texel brightness noise


def type_material(object_type: str) -> Material:
    """The look shared by every instance of a type: colours, pattern and scale from its hash."""
    h = _h(object_type)
    hue = _unit(h, 0)
    sat = 0.35 + 0.5 * _unit(h, 8)
    val = 0.45 + 0.45 * _unit(h, 16)
    c1 = colorsys.hsv_to_rgb(hue, sat, val)
    # The pattern colour is a related shade: shifted hue, different value, so the pattern reads
    # in greyscale too.
    h2 = _h(object_type + "#2")
    hue2 = (hue + 0.08 + 0.25 * _unit(h2, 0)) % 1.0
    val2 = val * (0.45 + 0.3 * _unit(h2, 8)) if val > 0.6 else min(1.0, val + 0.25 + 0.2 * _unit(h2, 8))
    c2 = colorsys.hsv_to_rgb(hue2, min(1.0, sat + 0.1), val2)
    pattern = (h >> 24) % N_PATTERNS
    freq = 4.0 + 20.0 * _unit(h2, 16)
    return Material(c1, c2, pattern, freq, 0.0)


def instance_material(obj: WorldObject) -> Material:
    """The type's look, varied by the instance's appearance seed and coloured by its state."""
    base = type_material(obj.object_type)
    h = _h(f"{obj.object_type}/{obj.appearance}")
    # Small shifts only: instances of one type must still look like one type.
    dv = 0.85 + 0.3 * _unit(h, 0)
    dh = (_unit(h, 8) - 0.5) * 0.06
    c1 = _shift(base.c1, dh, dv)
    c2 = _shift(base.c2, dh, dv)
    flags = 0
    if obj.is_on:
        flags |= GLOW
    if obj.is_dirty:
        flags |= DIRTY
    if obj.is_filled:
        flags |= FILLED
    if obj.object_type.endswith("Sliced"):
        flags |= CUT
    return Material(c1, c2, base.pattern, base.freq * (0.9 + 0.2 * _unit(h, 16)), _unit(h, 24), flags)


def room_materials(floor_plan: str) -> list[Material]:
    """Floor (planks or tiles), walls (plain, faint grain) and ceiling, varied per floor plan."""
    h = _h("room/" + floor_plan)
    floor_hue = 0.05 + 0.08 * _unit(h, 0)
    floor = Material(
        colorsys.hsv_to_rgb(floor_hue, 0.45, 0.55 + 0.2 * _unit(h, 8)),
        colorsys.hsv_to_rgb(floor_hue, 0.5, 0.35 + 0.1 * _unit(h, 8)),
        GRAIN if _unit(h, 16) < 0.5 else TILES,
        2.0 + 2.0 * _unit(h, 24),
        0.0,
    )
    wall_hue = _unit(h, 20)
    wall = Material(
        colorsys.hsv_to_rgb(wall_hue, 0.12, 0.82),
        colorsys.hsv_to_rgb(wall_hue, 0.14, 0.77),
        STRIPES_A,
        3.0,
        0.0,
        grain=0.02,
    )
    ceiling = Material((0.9, 0.9, 0.88), (0.85, 0.85, 0.83), PLAIN, 1.0, 0.0, grain=0.01)
    return [floor, wall, ceiling]


def _shift(rgb: tuple[float, float, float], dh: float, dv: float) -> tuple[float, float, float]:
    hh, ss, vv = colorsys.rgb_to_hsv(*rgb)
    return colorsys.hsv_to_rgb((hh + dh) % 1.0, ss, min(1.0, vv * dv))


def pattern_atlas() -> np.ndarray:
    """(N_PATTERNS, TEXELS, TEXELS) float64 pattern weights in [0, 1], one period per tile,
    indexed [pattern, b, a] (b along rows)."""
    t = (np.arange(TEXELS) + 0.5) / TEXELS
    a, b = np.meshgrid(t, t, indexing="xy")
    atlas = np.zeros((N_PATTERNS, TEXELS, TEXELS), dtype=np.float64)
    atlas[STRIPES_A] = a < 0.5
    atlas[STRIPES_B] = b < 0.5
    atlas[CHECKER] = (a < 0.5) ^ (b < 0.5)
    atlas[TILES] = np.minimum(a, b) < 0.1
    atlas[DOTS] = (a - 0.5) ** 2 + (b - 0.5) ** 2 < 0.09
    atlas[WAVES] = 0.5 + 0.5 * np.sin(2 * np.pi * (a + 0.25 * np.sin(2 * np.pi * b)))
    # Four planks along a per period, each its own shade, with a dark seam.
    plank = np.floor(b * 4).astype(int)
    atlas[GRAIN] = np.where((b * 4) % 1.0 < 0.25, 1.0, np.array([0.1, 0.45, 0.25, 0.6])[plank])
    return atlas


def hash_noise(seed: int, shape: tuple[int, int]) -> np.ndarray:
    """Fixed integer-hash noise in [-0.5, 0.5) (no random state: the same seed, the same noise)."""
    i, j = np.meshgrid(np.arange(shape[1], dtype=np.uint64), np.arange(shape[0], dtype=np.uint64))
    h = (i * np.uint64(73856093)) ^ (j * np.uint64(19349663)) ^ np.uint64((seed * 83492791) & 0xFFFFFFFF)
    h = (h ^ (h >> np.uint64(13))) * np.uint64(1274126177)
    h = (h ^ (h >> np.uint64(16))) & np.uint64(0xFFFF)
    return h.astype(np.float64) / 65536.0 - 0.5


def bake(m: Material, face_light: np.ndarray, seed: int) -> np.ndarray:
    """(FACES, MIP_TEXELS, 3) uint8: the material's look on each face orientation, all mip levels.

    face_light[2*axis + (d > 0)] is the brightness of a face seen along a ray with that sign;
    faces 6..11 are the same orientations seen from inside (shadowed). Level L of a face is
    (TEXELS >> L)^2 texels, row-major, from MIP_OFFSETS[L].
    """
    w = pattern_atlas()[m.pattern][..., None]  # (T, T, 1)
    base = np.asarray(m.c1) * (1.0 - w) + np.asarray(m.c2) * w  # (T, T, 3)
    grain = m.grain * hash_noise(seed, (TEXELS, TEXELS))[..., None]
    spots = hash_noise(seed + 1, (TEXELS // 4, TEXELS // 4)) < -0.18
    spots = np.repeat(np.repeat(spots, 4, axis=0), 4, axis=1)[..., None]
    out = np.empty((FACES, MIP_TEXELS, 3), dtype=np.uint8)
    for fi in range(FACES):
        orient, interior = fi % 6, fi >= 6
        axis = orient // 2
        col = base.copy()
        if m.flags & CUT and axis == 0:
            col = np.array([0.8, 0.78, 0.6]) + 0.2 * col
        if m.flags & FILLED and orient == 2:  # the top face or the inside bottom, seen from above
            col = 0.3 * col + 0.7 * np.array([0.25, 0.45, 0.8])
        if m.flags & DIRTY:
            col = np.where(spots, 0.3 * col + 0.7 * np.array([0.32, 0.24, 0.12]), col)
        g = face_light[orient] + grain
        if interior:
            g = g * 0.6
        col = col * g
        if m.flags & GLOW:
            col = col * 0.8 + np.array([0.35, 0.3, 0.15])
        for level, side in enumerate(MIP_SIDES):
            k = TEXELS // side
            mip = col.reshape(side, k, side, k, 3).mean(axis=(1, 3))
            o = MIP_OFFSETS[level]
            out[fi, o : o + side * side] = np.clip(np.floor(mip * 255.0 + 0.5), 0, 255).reshape(-1, 3)
    return out


class TextureStore:
    """Baked textures of every material seen so far, in one array the kernel indexes by slot.

    Keys are what a look depends on (type, appearance seed, visible state), so instances and
    frames share slots; the array grows by doubling up to max_slots, then starts over (baking
    is deterministic, so that changes no pixel).
    """

    def __init__(self, face_light: np.ndarray, max_slots: int = 4096) -> None:
        self.face_light = np.asarray(face_light, dtype=np.float64)
        self.max_slots = max_slots
        self._slots: dict[tuple, int] = {}
        self.textures = np.zeros((16, FACES, MIP_TEXELS, 3), dtype=np.uint8)
        self.params = np.zeros((16, 2), dtype=np.float64)  # freq (periods per metre), phase

    def _add(self, key: tuple, m: Material) -> int:
        slot = len(self._slots)
        if slot == len(self.textures):
            self.textures = np.concatenate([self.textures, np.zeros_like(self.textures)])
            self.params = np.concatenate([self.params, np.zeros_like(self.params)])
        self.textures[slot] = bake(m, self.face_light, _h(repr(key)) & 0xFFFF)
        self.params[slot] = (m.freq, m.phase)
        self._slots[key] = slot
        return slot

    def reserve(self, n: int) -> None:
        """Make room for n new slots in the coming frame (slots stay valid within a frame)."""
        if len(self._slots) + n > self.max_slots:
            self._slots.clear()

    def object_slot(self, obj: WorldObject) -> int:
        key = (obj.object_type, obj.appearance, obj.is_on, obj.is_dirty, obj.is_filled)
        slot = self._slots.get(key)
        return self._add(key, instance_material(obj)) if slot is None else slot

    def room_slots(self, floor_plan: str) -> tuple[int, int, int, int]:
        """Slots of a floor plan's floor, walls and ceiling, and of nothing (black)."""
        key = ("<room>", floor_plan)
        slot = self._slots.get(key + (0,))
        if slot is None:
            parts = room_materials(floor_plan) + [Material((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), PLAIN, 1.0, 0.0)]
            slot = self._add(key + (0,), parts[0])
            for i, m in enumerate(parts[1:], start=1):
                self._add(key + (i,), m)
        return slot, slot + 1, slot + 2, slot + 3
