"""Segmentation drawn over RGB for people (`mtrack world show`): a tint per instance and outlines."""

from __future__ import annotations

import colorsys
import zlib

import numpy as np


def instance_colours(object_ids: list[str]) -> np.ndarray:
    """(n, 3) uint8: a saturated colour per objectId, stable across frames (hash of the id)."""
    out = np.zeros((len(object_ids), 3), dtype=np.uint8)
    for i, oid in enumerate(object_ids):
        h = zlib.crc32(oid.encode("utf-8"))
        rgb = colorsys.hsv_to_rgb((h & 0xFFFF) / 65536.0, 0.85, 0.6 + 0.4 * ((h >> 16) & 0xFF) / 255.0)
        out[i] = np.round(np.asarray(rgb) * 255)
    return out


def overlay(frame, alpha: float = 0.45) -> np.ndarray:
    """(H, W, 3) uint8: frame.rgb with each instance tinted by its colour and outlined in white.

    Room pixels (instance -1) are left as they are.
    """
    if not 0.0 <= alpha <= 1.0:
        raise ValueError(f"overlay: alpha must be in [0, 1], got {alpha}")
    inst = frame.instance
    rgb = frame.rgb.astype(np.float32)
    fg = inst >= 0
    if fg.any():
        colours = instance_colours(frame.object_ids).astype(np.float32)
        tint = colours[np.where(fg, inst, 0)]
        rgb[fg] = (1.0 - alpha) * rgb[fg] + alpha * tint[fg]
    # Outline: a pixel whose right or lower neighbour belongs to another instance.
    edge = np.zeros(inst.shape, dtype=bool)
    edge[:, :-1] |= inst[:, :-1] != inst[:, 1:]
    edge[:-1, :] |= inst[:-1, :] != inst[1:, :]
    rgb[edge] = 255.0
    return rgb.astype(np.uint8)
