"""What a learned policy sees, and nothing else: the frame, its detections, the fed language and
its own last action.

One module both learned agents share. Per step it turns the perception module's detections (the
same records the tracker reads) into a fixed-size object table, the RGB frame into a small
thumbnail for the scene encoder, and the previous action into an index. No poses, object ids or
world handle ever reach a policy.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from stages.actions import ACTION_INDEX, ACTIONS, INTERACT_ACTIONS
from stages.detect.detection import Detection
from stages.track.checker import mask_iou

# Every learned model's action head: stages.actions' ALFRED 12 actions plus Stop, in its pinned order.
POLICY_ACTIONS: tuple[str, ...] = ACTIONS
STOP = ACTION_INDEX["Stop"]
INTERACTION_INDICES = tuple(ACTION_INDEX[a] for a in INTERACT_ACTIONS)
NO_ACTION = len(POLICY_ACTIONS)  # the "previous action" before the first step

# Per object: box (x0, y0, x1, y1) as fractions of the frame, mask area fraction, score, reachable, present.
OBJECT_FEATURES = 8


def object_classes() -> tuple[str, ...]:
    """The class vocabulary of the object encoders: padding, then every world type and its slices."""
    from stages.world.objects import TYPES

    names = set(TYPES)
    names |= {info.sliced_type for info in TYPES.values() if info.sliceable}
    return ("<pad>", *sorted(names))


@dataclass(frozen=True)
class Seen:
    """What the object encoder reads of one detection (no mask: side views need none)."""

    label: str
    score: float
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 in pixels
    area: int  # mask pixels
    reachable: float


def seen(d: Detection) -> Seen:
    return Seen(d.label, float(d.score), tuple(d.box), int(np.count_nonzero(d.mask)), float(d.reachable))


def _rank(s: Seen) -> tuple[float, float, int]:
    # Most confident first; among equals reachable first, then larger (oracle scores are all 1).
    return (-s.score, -s.reachable, -s.area)


def tabulate(objects: Sequence[Seen], k: int, class_index: dict[str, int],
             frame_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``k`` objects (in the given order) as (classes (k,) int64, features (k, F) float32);
    labels outside the vocabulary get padding's class 0."""
    h, w = frame_hw
    classes = np.zeros(k, np.int64)
    feats = np.zeros((k, OBJECT_FEATURES), np.float32)
    for i, o in enumerate(objects[:k]):
        x0, y0, x1, y1 = o.box
        classes[i] = class_index.get(o.label, 0)
        feats[i] = (x0 / w, y0 / h, x1 / w, y1 / h, o.area / (h * w), o.score, o.reachable, 1.0)
    return classes, feats


@dataclass
class ObjectTable:
    """Up to ``k`` detections of one view as arrays; row i is ``kept[i]``."""

    classes: np.ndarray  # (k,) int64, 0 = padding
    features: np.ndarray  # (k, OBJECT_FEATURES) float32
    kept: list[Detection]  # the detections behind the rows, best first


def object_table(detections: Sequence[Detection], k: int, class_index: dict[str, int],
                 frame_hw: tuple[int, int]) -> ObjectTable:
    """The ``k`` best detections of the current view, with the detections behind the rows."""
    pairs = sorted(((seen(d), d) for d in detections), key=lambda p: _rank(p[0]))[:k]
    classes, feats = tabulate([p[0] for p in pairs], k, class_index, frame_hw)
    return ObjectTable(classes, feats, [p[1] for p in pairs])


def side_table(objects: Sequence[Seen], k: int, class_index: dict[str, int],
               frame_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` best objects of another heading."""
    return tabulate(sorted(objects, key=_rank), k, class_index, frame_hw)


@functools.lru_cache(maxsize=8)
def _blocks(h: int, w: int, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row block bounds (size + 1,), each (colour-interleaved) column's block (W * 3,) and the block areas."""
    ys = np.linspace(0, h, size + 1).astype(np.int64)
    xs = np.linspace(0, w, size + 1).astype(np.int64)
    col_block = np.repeat(np.repeat(np.arange(size, dtype=np.int64), np.diff(xs)), 3)
    return ys, col_block, (np.diff(ys)[:, None] * np.diff(xs)[None, :]).astype(np.float64)


@njit(cache=True, nogil=True, boundscheck=False)
def _block_means(flat, ys, col_block, area, out):  # pragma: no cover - compiled
    # flat (H, W * 3) uint8 -> out (3, size, size) uint8: one block row at a time, its rows summed
    # into an int32 row first (contiguous adds), then that row's colour columns into the blocks.
    wc = flat.shape[1]
    size = out.shape[1]
    row = np.empty(wc, np.int32)
    acc = np.empty((size, 3), np.int64)
    for i in range(size):
        row[:] = 0
        for y in range(ys[i], ys[i + 1]):
            r = flat[y]
            for q in range(wc):
                row[q] += r[q]
        acc[:] = 0
        for q in range(wc):
            acc[col_block[q], q % 3] += row[q]
        for j in range(size):
            for k in range(3):
                out[k, i, j] = np.rint(acc[j, k] / area[i, j])  # a mean of bytes: within 0..255
    return out


def thumbnail(rgb: np.ndarray, size: int) -> np.ndarray:
    """(H, W, 3) uint8 -> (3, size, size) uint8 by averaging blocks (exact area resampling).

    Integer block sums in a compiled kernel, then each mean rounded half to even: this equals a
    pixel-by-pixel average (docs/history.md: what it costs against numpy and torch)."""
    h, w = rgb.shape[:2]
    if h < size or w < size:  # a frame smaller than the thumbnail: nearest pixels
        return np.ascontiguousarray(rgb[np.arange(size) * h // size][:, np.arange(size) * w // size].transpose(2, 0, 1))
    ys, col_block, area = _blocks(h, w, size)
    flat = np.ascontiguousarray(rgb, dtype=np.uint8).reshape(h, w * 3)
    return _block_means(flat, ys, col_block, area, np.empty((3, size, size), np.uint8))


def target_row(table: ObjectTable, target_mask: np.ndarray | None, min_iou: float = 0.5) -> int:
    """The row whose mask best matches the expert's target instance (IoU >= ``min_iou``), else -1."""
    if target_mask is None or not target_mask.any():
        return -1
    best, best_iou = -1, min_iou
    for i, d in enumerate(table.kept):
        iou = mask_iou(np.asarray(d.mask, bool), target_mask)
        if iou >= best_iou:
            best, best_iou = i, iou
    return best


@dataclass
class StepInput:
    """One step of policy input as numpy arrays (the imitation data stores exactly these)."""

    classes: np.ndarray  # (k,) int64
    objects: np.ndarray  # (k, OBJECT_FEATURES) float32
    frame: np.ndarray  # (3, s, s) uint8
    prev_action: int  # index into POLICY_ACTIONS, NO_ACTION at t = 0
    prev_success: bool
    # Panoramic object tables of the other three headings (right, back, left), or None.
    side_classes: np.ndarray | None = None  # (3, k_side) int64
    side_objects: np.ndarray | None = None  # (3, k_side, OBJECT_FEATURES) float32
