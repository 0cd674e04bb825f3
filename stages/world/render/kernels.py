"""Numba kernels of the box ray caster: screen rectangles, slab tests into a z-buffer, shading.

Every object is an axis-aligned box, so a pixel's hit is a slab test (three interval
intersections). Each box is tested only inside its projected screen rectangle; the room (floor,
walls, ceiling) is the exit face of the room's own box. All loops are serial and read/write in a
fixed order, so a frame is byte-identical for identical input.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


NONE = -1  # id-buffer code of a pixel that hit nothing

_JIT = dict(cache=True, nogil=True, boundscheck=False)


@njit(**_JIT)
def project_rects(lo, hi, origin, right, up, forward, focal, width, height, near, rects):
    """Fill rects (B,4) = (row0, row1, col0, col1), half-open, with each box's screen rectangle.

    A box entirely behind the near plane gets an empty rectangle; one that straddles it gets
    the whole screen (rare: only boxes beside the camera), which is conservative and exact.
    """
    cx = width * 0.5
    cy = height * 0.5
    for b in range(lo.shape[0]):
        umin = 1e30
        umax = -1e30
        vmin = 1e30
        vmax = -1e30
        behind = 0
        for k in range(8):
            px = (hi[b, 0] if k & 1 else lo[b, 0]) - origin[0]
            py = (hi[b, 1] if k & 2 else lo[b, 1]) - origin[1]
            pz = (hi[b, 2] if k & 4 else lo[b, 2]) - origin[2]
            zc = px * forward[0] + py * forward[1] + pz * forward[2]
            if zc <= near:
                behind += 1
                continue
            xc = px * right[0] + py * right[1] + pz * right[2]
            yc = px * up[0] + py * up[1] + pz * up[2]
            u = cx + focal * xc / zc
            v = cy - focal * yc / zc
            umin = min(umin, u)
            umax = max(umax, u)
            vmin = min(vmin, v)
            vmax = max(vmax, v)
        if behind == 8:
            rects[b, 0] = 0
            rects[b, 1] = 0
            rects[b, 2] = 0
            rects[b, 3] = 0
        elif behind > 0:
            rects[b, 0] = 0
            rects[b, 1] = height
            rects[b, 2] = 0
            rects[b, 3] = width
        else:
            # One pixel of slack each side: the slab test decides the exact coverage.
            rects[b, 0] = max(0, min(height, int(math.floor(vmin)) - 1))
            rects[b, 1] = max(0, min(height, int(math.ceil(vmax)) + 1))
            rects[b, 2] = max(0, min(width, int(math.floor(umin)) - 1))
            rects[b, 3] = max(0, min(width, int(math.ceil(umax)) + 1))


@njit(**_JIT)
def cast_boxes(inv, width, origin, lo, hi, back, rects, near, zbuf, idbuf, face):
    """Slab-test each box inside its rectangle; keep the nearest hit per pixel.

    A box with back[b] set is drawn by its exit face (an open or basin-like receptacle, so what
    is inside it is in front of it); face[k] = axis (0..2) + 3 for such an interior face. A box
    that contains the camera is skipped: it would otherwise blank the view.
    """
    for b in range(lo.shape[0]):
        r0 = rects[b, 0]
        r1 = rects[b, 1]
        c0 = rects[b, 2]
        c1 = rects[b, 3]
        if r1 <= r0 or c1 <= c0:
            continue
        lx = lo[b, 0] - origin[0]
        ly = lo[b, 1] - origin[1]
        lz = lo[b, 2] - origin[2]
        hx = hi[b, 0] - origin[0]
        hy = hi[b, 1] - origin[1]
        hz = hi[b, 2] - origin[2]
        use_exit = back[b] != 0
        for r in range(r0, r1):
            row = r * width
            for c in range(c0, c1):
                k = row + c
                ix = inv[k, 0]
                iy = inv[k, 1]
                iz = inv[k, 2]
                a1 = lx * ix
                a2 = hx * ix
                b1 = ly * iy
                b2 = hy * iy
                d1 = lz * iz
                d2 = hz * iz
                nx = min(a1, a2)
                fx = max(a1, a2)
                ny = min(b1, b2)
                fy = max(b1, b2)
                nz = min(d1, d2)
                fz = max(d1, d2)
                tn = max(nx, ny, nz)
                tf = min(fx, fy, fz)
                if tf < tn or tn <= near:
                    continue
                if use_exit:
                    if tf < zbuf[k]:
                        zbuf[k] = tf
                        idbuf[k] = b
                        face[k] = 3 + (0 if tf == fx else (1 if tf == fy else 2))
                elif tn < zbuf[k]:
                    zbuf[k] = tn
                    idbuf[k] = b
                    face[k] = 0 if tn == nx else (1 if tn == ny else 2)


@njit(**_JIT)
def shade(dirs, inv, width, origin, rlo, rhi, zbuf, idbuf, face, lo, slots, room, textures, tparams,
          far, rgb, depth, inst, counts, bbox):
    """Resolve each pixel against the room, fetch its texel, and gather per-box pixel stats.

    The room (floor, walls, ceiling) is the exit face of its box, tested here per pixel: a box
    hit nearer than it wins, so walls hide what lies outside the room. slots[b] is box b's
    texture slot, room = (floor, wall, ceiling) slots; textures[slot, face, v, u] is baked
    (appearance.bake) with face = 2*axis + (d[axis] > 0), +6 seen from inside. Writes rgb (N,3)
    uint8, depth (N,) float32 (z-depth; far where nothing was hit) and inst (N,) int32 (box
    index; -1 room or nothing); adds to counts (B,) and widens bbox (B,4) = x0, y0, x1, y1
    (x1, y1 exclusive).
    """
    texels = textures.shape[2]
    tmask = texels - 1
    lx = rlo[0] - origin[0]
    ly = rlo[1] - origin[1]
    lz = rlo[2] - origin[2]
    hx = rhi[0] - origin[0]
    hy = rhi[1] - origin[1]
    hz = rhi[2] - origin[2]
    height = zbuf.shape[0] // width
    for r in range(height):
        for c in range(width):
            k = r * width + c
            # Room exit distance along each axis (the camera is inside the room box).
            ex = max(lx * inv[k, 0], hx * inv[k, 0])
            ey = max(ly * inv[k, 1], hy * inv[k, 1])
            ez = max(lz * inv[k, 2], hz * inv[k, 2])
            troom = min(ex, ey, ez)
            b = idbuf[k]
            t = zbuf[k]
            if b == NONE or troom < t:
                if troom <= 0.0:
                    rgb[k, 0] = 0
                    rgb[k, 1] = 0
                    rgb[k, 2] = 0
                    depth[k] = far
                    inst[k] = -1
                    continue
                t = troom
                axis = 0 if troom == ex else (1 if troom == ey else 2)
                fi = 0
                inst[k] = -1
                if axis == 1:
                    s = room[0] if dirs[k, 1] < 0 else room[2]
                else:
                    s = room[1]
                # World coordinates, shifted positive so the texel wrap-around is seamless.
                ox = -64.0
                oy = -64.0
                oz = -64.0
            else:
                f = face[k]
                fi = 6 if f >= 3 else 0
                axis = f - 3 if f >= 3 else f
                inst[k] = b
                s = slots[b]
                ox = lo[b, 0]
                oy = lo[b, 1]
                oz = lo[b, 2]
                counts[b] += 1
                if c < bbox[b, 0]:
                    bbox[b, 0] = c
                if r < bbox[b, 1]:
                    bbox[b, 1] = r
                if c >= bbox[b, 2]:
                    bbox[b, 2] = c + 1
                if r >= bbox[b, 3]:
                    bbox[b, 3] = r + 1
            depth[k] = t
            # Face coordinates: metres from the box's low corner, in the face's plane.
            if axis == 0:
                ta = origin[2] + t * dirs[k, 2] - oz
                tb = origin[1] + t * dirs[k, 1] - oy
                fi += 1 if dirs[k, 0] > 0 else 0
            elif axis == 1:
                ta = origin[0] + t * dirs[k, 0] - ox
                tb = origin[2] + t * dirs[k, 2] - oz
                fi += 3 if dirs[k, 1] > 0 else 2
            else:
                ta = origin[0] + t * dirs[k, 0] - ox
                tb = origin[1] + t * dirs[k, 1] - oy
                fi += 5 if dirs[k, 2] > 0 else 4
            freq = tparams[s, 0] * texels
            ph = tparams[s, 1] * texels
            iu = int(ta * freq + ph) & tmask
            iv = int(tb * freq + 0.7 * ph) & tmask
            rgb[k, 0] = textures[s, fi, iv, iu, 0]
            rgb[k, 1] = textures[s, fi, iv, iu, 1]
            rgb[k, 2] = textures[s, fi, iv, iu, 2]


@njit(**_JIT)
def remap(inst, lut):
    """Replace box indices by compact visible indices (lut[b]); -1 stays -1."""
    for k in range(inst.shape[0]):
        b = inst[k]
        if b >= 0:
            inst[k] = lut[b]
