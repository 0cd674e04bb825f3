"""Numba kernels of the box ray caster: room, per-row box spans and slab tests, texel shading.

Every object is an axis-aligned box, so a pixel's hit is a slab test (three interval
intersections). Because the camera's right vector is a world axis (the agent only faces 0, 90,
180 or 270 degrees), the pixels of one image row where a box can be hit form an interval that
is computed exactly per row; only those pixels are slab-tested, so the work is about the pixels
each box covers. All loops are serial and in a fixed order: a frame is byte-identical for
identical input.

Buffers are row-major pixel arrays of length H*W; ray tables are (3, H*W) (one row per axis).
Depths and rays are float32 and ids int32: the per-pixel passes are bound by memory traffic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

ROOM_PARTS = 4  # ids after the boxes: floor, walls, ceiling, nothing

_JIT = dict(cache=True, nogil=True, boundscheck=False)


@njit(**_JIT)
def box_rows(lo, hi, origin, right, up, forward, focal, width, height, near, rows):
    """Fill rows (B,2) = (row0, row1), half-open, with the image rows each box can touch.

    A box wholly outside one side of the view frustum gets no rows. Otherwise the rows come
    from its corners' vertical projection; a box with corners behind the near plane gets all
    rows (its per-row spans in cast_boxes are still exact).
    """
    cy = height * 0.5
    tx = (width * 0.5 + 1.0) / focal  # tangent of the half field of view, a pixel of slack
    ty = (height * 0.5 + 1.0) / focal
    for b in range(lo.shape[0]):
        vmin = 1e30
        vmax = -1e30
        behind = 0
        out_l = 0
        out_r = 0
        out_t = 0
        out_b = 0
        for k in range(8):
            px = (hi[b, 0] if k & 1 else lo[b, 0]) - origin[0]
            py = (hi[b, 1] if k & 2 else lo[b, 1]) - origin[1]
            pz = (hi[b, 2] if k & 4 else lo[b, 2]) - origin[2]
            zc = px * forward[0] + py * forward[1] + pz * forward[2]
            xc = px * right[0] + py * right[1] + pz * right[2]
            yc = px * up[0] + py * up[1] + pz * up[2]
            out_r += xc > zc * tx
            out_l += -xc > zc * tx
            out_t += yc > zc * ty
            out_b += -yc > zc * ty
            if zc <= near:
                behind += 1
                continue
            v = cy - focal * yc / zc
            vmin = min(vmin, v)
            vmax = max(vmax, v)
        if behind == 8 or out_r == 8 or out_l == 8 or out_t == 8 or out_b == 8:
            rows[b, 0] = 0
            rows[b, 1] = 0
        elif behind > 0:
            rows[b, 0] = 0
            rows[b, 1] = height
        else:
            rows[b, 0] = max(0, min(height, int(math.floor(vmin)) - 1))
            rows[b, 1] = max(0, min(height, int(math.ceil(vmax)) + 1))


@njit(**_JIT)
def cast_room(inv, origin, rlo, rhi, room_id, zbuf, idbuf, face):
    """Start every pixel at its exit point from the room box: floor, wall or ceiling.

    The room's parts get ids room_id + 0 (floor), + 1 (walls), + 2 (ceiling) and + 3 (nothing:
    a camera outside the room); boxes must be nearer than the room to show, so walls hide what
    lies outside it. face[k] = 2 * axis + (d[axis] > 0), as for boxes.
    """
    # float32 throughout, as in cast_boxes, so a box face on a wall's plane ties with the wall
    # exactly instead of speckling.
    lx = np.float32(rlo[0] - origin[0])
    ly = np.float32(rlo[1] - origin[1])
    lz = np.float32(rlo[2] - origin[2])
    hx = np.float32(rhi[0] - origin[0])
    hy = np.float32(rhi[1] - origin[1])
    hz = np.float32(rhi[2] - origin[2])
    inf = np.float32(math.inf)
    for k in range(zbuf.shape[0]):
        ix = inv[0, k]
        iy = inv[1, k]
        iz = inv[2, k]
        ax = max(lx * ix, hx * ix)
        ay = max(ly * iy, hy * iy)
        az = max(lz * iz, hz * iz)
        t = min(ax, ay, az)
        inside = t > 0.0
        zbuf[k] = t if inside else inf
        # Selects, not branches: the three walls' codes are all computed and one is kept.
        isy = t == ay
        isx = t == ax
        part = 3 if not inside else ((np.int32(2) if iy > 0 else np.int32(0)) if isy else np.int32(1))
        fx = np.int8(1) if ix > 0 else np.int8(0)
        fy = np.int8(3) if iy > 0 else np.int8(2)
        fz = np.int8(5) if iz > 0 else np.int8(4)
        idbuf[k] = room_id + part
        face[k] = fy if isy else (fx if isx else fz)


@njit(**_JIT)
def _row_span(lo, hi, origin, ax, ay, az, ra, rs, near, focal, width):
    """Columns [c0, c1) of one image row whose rays can hit the box [lo, hi], and the least ray
    parameter (z-depth) of such a hit.

    The row's rays are A + u * R with R = rs * e_ra (the camera's right vector, a world axis)
    and u = (col + 0.5 - W/2) / focal. The two other axes bound the ray parameter t to an
    interval; along ra the box then bounds u to [L/t - A, H/t - A] (mirrored when rs < 0), whose
    union over that interval has its ends at the interval's ends. One column of slack each
    side: the slab test decides the pixels exactly.
    """
    t0 = near
    t1 = math.inf
    a = (ax, ay, az)
    for i in range(3):
        if i == ra:
            continue
        li = lo[i] - origin[i]
        hi_ = hi[i] - origin[i]
        ai = a[i]
        if abs(ai) < 1e-12:
            if li > 0.0 or hi_ < 0.0:
                return 0, 0, t0
            continue
        p = li / ai
        q = hi_ / ai
        t0 = max(t0, min(p, q))
        t1 = min(t1, max(p, q))
    if t1 < t0:
        return 0, 0, t0
    lr = lo[ra] - origin[ra]
    hr = hi[ra] - origin[ra]
    ar = a[ra]
    inv0 = 1.0 / t0
    inv1 = 0.0 if t1 == math.inf else 1.0 / t1
    if rs > 0:
        umin = min(lr * inv0, lr * inv1) - ar
        umax = max(hr * inv0, hr * inv1) - ar
    else:
        umin = ar - max(hr * inv0, hr * inv1)
        umax = ar - min(lr * inv0, lr * inv1)
    cmid = width * 0.5 - 0.5
    fc0 = umin * focal + cmid
    fc1 = umax * focal + cmid
    if fc1 < -1.0 or fc0 > width:
        return 0, 0, t0
    c0 = max(0, int(math.floor(max(fc0, -2.0))) - 1)
    c1 = min(width, int(math.ceil(min(fc1, width + 1.0))) + 2)
    return c0, c1, t0


@njit(**_JIT)
def cast_boxes(inv, width, focal, origin, right, up, forward, lo, hi, back, rows, order, near, zbuf, idbuf,
               face):
    """Slab-test each box inside its per-row spans; keep the nearest hit per pixel.

    Boxes go in the given order (nearest first is fastest): a pixel already nearer than the
    least depth the box can have on that row is skipped before its slab test.
    A box with back[b] set is drawn by its exit face (an open or basin-like receptacle, so what
    is inside it is in front of it). face[k] = 2 * axis + (d[axis] > 0) of the face hit, + 6 for
    an exit face (seen from inside). A box that contains the camera is skipped: it would
    otherwise blank the view. Ties keep what was drawn first (strict <).
    """
    height = zbuf.shape[0] // width
    # The camera's right vector: exactly one world axis for the four ALFRED headings.
    ra = -1
    rs = 0.0
    nonzero = 0
    for i in range(3):
        if right[i] != 0.0:
            nonzero += 1
            ra = i
            rs = right[i]
    axis_aligned = nonzero == 1
    for j in range(order.shape[0]):
        b = order[j]
        r0 = rows[b, 0]
        r1 = rows[b, 1]
        if r1 <= r0:
            continue
        lx = np.float32(lo[b, 0] - origin[0])
        ly = np.float32(lo[b, 1] - origin[1])
        lz = np.float32(lo[b, 2] - origin[2])
        hx = np.float32(hi[b, 0] - origin[0])
        hy = np.float32(hi[b, 1] - origin[1])
        hz = np.float32(hi[b, 2] - origin[2])
        fnear = np.float32(near)
        use_exit = back[b] != 0
        for r in range(r0, r1):
            if axis_aligned:
                v = (r + 0.5 - height * 0.5) / focal
                c0, c1, tlow = _row_span(lo[b], hi[b], origin, forward[0] - v * up[0], forward[1] - v * up[1],
                                         forward[2] - v * up[2], ra, rs, near, focal, width)
            else:
                c0 = 0
                c1 = width
                tlow = near
            # float32 and a hair less, so a rounding difference never skips a real hit.
            zlow = np.float32(tlow * (1.0 - 1e-6))
            row = r * width
            for k in range(row + c0, row + c1):
                if zbuf[k] <= zlow:
                    continue
                ix = inv[0, k]
                iy = inv[1, k]
                iz = inv[2, k]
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
                if tf < tn or tn <= fnear:
                    continue
                if use_exit:
                    if tf < zbuf[k]:
                        zbuf[k] = tf
                        idbuf[k] = b
                        if tf == fx:
                            face[k] = 7 if ix > 0 else 6
                        elif tf == fy:
                            face[k] = 9 if iy > 0 else 8
                        else:
                            face[k] = 11 if iz > 0 else 10
                elif tn < zbuf[k]:
                    zbuf[k] = tn
                    idbuf[k] = b
                    if tn == nx:
                        face[k] = 1 if ix > 0 else 0
                    elif tn == ny:
                        face[k] = 3 if iy > 0 else 2
                    else:
                        face[k] = 5 if iz > 0 else 4


@njit(**_JIT)
def _flush(counts, bbox, b, c0, c1, r):
    """Add the run of pixels [c0, c1) of row r to id b's count and box."""
    counts[b] += c1 - c0
    bbox[b, 0] = min(bbox[b, 0], c0)
    bbox[b, 1] = min(bbox[b, 1], r)
    bbox[b, 2] = max(bbox[b, 2], c1)
    bbox[b, 3] = max(bbox[b, 3], r + 1)


@njit(**_JIT)
def shade(width, focal, origin, right, up, forward, zbuf, idbuf, face, lo, slots, textures, texels,
          mip_offsets, tparams, rgb, counts, bbox):
    """Fetch each pixel's texel from its hit, and gather per-id pixel stats.

    Ids index lo and slots (boxes first, then the room's four parts); slots[id] is a texture
    slot and textures[slot, face, texel] is baked (appearance.bake) for the face codes the casts
    write, with mip level L (side texels >> L) from mip_offsets[L]. The level follows the
    footprint of a pixel on the surface (distance and incidence), so far and grazing surfaces
    fetch averages instead of aliasing.
    Writes rgb (N,3) uint8; adds to counts and widens bbox (x0, y0, x1, y1, with x1, y1
    exclusive). Depth and instances are left to vectorised passes (remap, np.minimum).
    """
    tmask = texels - 1
    face_size = textures.shape[2] * 3
    slot_size = textures.shape[1] * face_size
    top = mip_offsets.shape[0] - 1
    flat = textures.reshape(-1)
    height = zbuf.shape[0] // width
    cmid = width * 0.5 - 0.5
    inv_focal = 1.0 / focal
    rx = right[0] * inv_focal
    ry = right[1] * inv_focal
    rz = right[2] * inv_focal
    for r in range(height):
        # The row's rays are A + u * right (computed, not read: this pass is memory-bound).
        v = (r + 0.5 - height * 0.5) / focal
        a0 = forward[0] - v * up[0]
        a1 = forward[1] - v * up[1]
        a2 = forward[2] - v * up[2]
        # Work goes per run of equal ids along the row: the id's texture, scale and offsets are
        # loaded once per run, and the stats are added per run (per-pixel updates of counts[b]
        # would chain every pixel through memory).
        run = -1
        start = 0
        base = 0
        freq = 0.0
        foot = 0.0
        pha = 0.0
        phb = 0.0
        ox = 0.0
        oy = 0.0
        oz = 0.0
        level = 0
        side = texels
        moff = 0
        relevel = 0
        for c in range(width):
            k = r * width + c
            b = idbuf[k]
            if b != run:
                if run >= 0:
                    _flush(counts, bbox, run, start, c, r)
                run = b
                start = c
                sl = slots[b]
                base = sl * slot_size
                freq = tparams[sl, 0] * texels
                foot = freq * inv_focal
                pha = tparams[sl, 1] * texels
                phb = 0.7 * pha
                ox = origin[0] - lo[b, 0]
                oy = origin[1] - lo[b, 1]
                oz = origin[2] - lo[b, 2]
                relevel = c
            t = zbuf[k]
            f = face[k]
            # Face coordinates: metres from the box's low corner, in the face's plane.
            axis = (f - 6 if f >= 6 else f) >> 1
            u = c - cmid
            dx = a0 + u * rx
            dy = a1 + u * ry
            dz = a2 + u * rz
            px = ox + t * dx
            py = oy + t * dy
            pz = oz + t * dz
            ta = pz if axis == 0 else px
            tb = pz if axis == 1 else py
            if c >= relevel:
                # Texels per pixel: t |d| / focal metres across the ray, / cos(incidence) along
                # the face, times texels per metre. Footprints change slowly along a run, so the
                # level is refreshed every 8 pixels, not per pixel (a third of this pass).
                dn = abs(dx if axis == 0 else (dy if axis == 1 else dz))
                fp = t * (dx * dx + dy * dy + dz * dz) * foot / (dn + 1e-12)
                level = min(top, (fp > 1.5) + (fp > 3.0) + (fp > 6.0) + (fp > 12.0) + (fp > 24.0))
                side = texels >> level
                moff = mip_offsets[level]
                relevel = c + 8
            iu = (int(ta * freq + pha) & tmask) >> level
            iv = (int(tb * freq + phb) & tmask) >> level
            q = base + f * face_size + (moff + iv * side + iu) * 3
            rgb[k, 0] = flat[q]
            rgb[k, 1] = flat[q + 1]
            rgb[k, 2] = flat[q + 2]
        _flush(counts, bbox, run, start, width, r)


@njit(**_JIT)
def remap(idbuf, lut, inst):
    """Instances from ids: inst[k] = lut[idbuf[k]] (compact visible indices, -1 for the room)."""
    for k in range(inst.shape[0]):
        inst[k] = lut[idbuf[k]]
