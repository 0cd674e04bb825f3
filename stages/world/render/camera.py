"""The egocentric pinhole camera: AI2-THOR's yaw/pitch conventions and per-view ray tables.

The agent only ever faces 0/90/180/270 degrees and pitches in 15 degree steps, so the ray
directions of every pixel depend on (rotation, horizon) alone; they are computed once per view
(about 1 MB at 300x300) and reused for every frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Exact yaw tables for the four headings: sin/cos of 90-degree multiples are 0/±1 exactly, which
# keeps walls and box faces that are parallel to the view axis from picking up 1e-17 slopes.
_YAW = {0: (0.0, 1.0), 90: (1.0, 0.0), 180: (0.0, -1.0), 270: (-1.0, 0.0)}  # (sin, cos)

# The camera's height above the agent's y: AI2-THOR's FirstPersonCharacter sits at local y 0.675
# in its FPSController (metadata: agent y 0.901, camera y 1.576). ALFRED's cameraY 0.75 is not
# applied by ai2thor 2.1. ALFRED's bboxes agree: small targets' box centres land about three times
# closer with 0.675 than with 0.75 (docs/history.md).
CAMERA_HEIGHT = 0.675

# A ray component of exactly zero would give 0 * inf = NaN in the slab test; this replaces it.
_TINY = 1e-20


def yaw_sin_cos(rotation: float) -> tuple[float, float]:
    """sin and cos of the heading, exact for multiples of 90 degrees."""
    r = rotation % 360
    if r in _YAW:
        return _YAW[r]
    rad = math.radians(r)
    return math.sin(rad), math.cos(rad)


def camera_basis(rotation: float, horizon: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, forward) unit vectors in THOR's world frame (x right, y up, z forward).

    Rotation 0 looks along +z and 90 along +x, so increasing the rotation (RotateRight) turns
    clockwise seen from above; a positive horizon pitches the view down.
    """
    s, c = yaw_sin_cos(rotation)
    hr = math.radians(horizon)
    sh, ch = math.sin(hr), math.cos(hr)
    forward = np.array([s * ch, -sh, c * ch])
    up = np.array([s * sh, ch, c * sh])
    right = np.array([c, 0.0, -s])
    return right, up, forward


@dataclass(frozen=True)
class Intrinsics:
    """Image size and focal length (pixels) of a square-pixel pinhole with a horizontal FOV."""

    width: int
    height: int
    fov: float  # horizontal field of view, degrees

    @property
    def focal(self) -> float:
        return (self.width / 2) / math.tan(math.radians(self.fov) / 2)


@dataclass(frozen=True)
class ViewRays:
    """The camera basis of one (rotation, horizon) and its pixels' inverse ray directions.

    A pixel's ray is d = forward + u * right - v * up (u, v its offsets from the image centre
    over the focal length), so d . forward = 1 and the ray parameter t of a hit is its z-depth
    (distance along the optical axis), AI2-THOR's depth convention. The slab tests need 1 / d;
    the shading recomputes d from u and v instead of storing it.
    """

    right: np.ndarray  # (3,)
    up: np.ndarray  # (3,)
    forward: np.ndarray  # (3,)
    inv: np.ndarray  # (3, H*W) float32, 1 / d per axis (SoA), pixels row-major, row 0 = top; zeros -> tiny


def view_rays(intr: Intrinsics, rotation: float, horizon: float) -> ViewRays:
    """Build the ray table of one view (pixel centres, image y down)."""
    right, up, forward = camera_basis(rotation, horizon)
    f = intr.focal
    u = (np.arange(intr.width) + 0.5 - intr.width / 2) / f  # (W,) right of centre
    v = (np.arange(intr.height) + 0.5 - intr.height / 2) / f  # (H,) below centre
    dirs = (
        forward[None, None, :]
        + u[None, :, None] * right[None, None, :]
        - v[:, None, None] * up[None, None, :]
    ).reshape(-1, 3)  # (H*W, 3)
    safe = np.where(np.abs(dirs) < _TINY, _TINY, dirs)
    # float32: the frame loop is bound by memory traffic, and 1e-7 relative error is a micrometre.
    return ViewRays(right, up, forward, np.ascontiguousarray((1.0 / safe).T, dtype=np.float32))
