"""The oracle predictor: perfect detections from the renderer's ground truth, for ablations and tests.

``OracleDetector.predict(frames, sims)`` takes one ground-truth handle per frame, either

* a :class:`FrameTruth` (instance map + per-object ids, types and reachability, e.g. from a
  render shard, see :func:`truth_from_sample`), or
* a world Simulator (anything with ``visible_objects()`` returning items with ``object_id``,
  ``object_type`` and ``reachable``, and ``object_mask(object_id) -> (H,W) bool``), whose
  current view is the frame.

Each visible object becomes a Detection with score 1, its exact mask and box, and reachable 1.0
or 0.0. No torch is needed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from stages.detect.detection import Detection

if TYPE_CHECKING:  # only a type here: the data module loads torch
    from stages.detect.data import FrameSample


@dataclass
class FrameTruth:
    """Ground truth of one frame: which object each pixel shows, and what each object is."""

    instance: np.ndarray  # (H,W) int32 index into object_ids, -1 = none
    object_ids: list[str]
    object_types: list[str]
    reachable: list[bool]


def truth_from_sample(sample: FrameSample) -> FrameTruth:
    """The ground truth carried by a rendered frame sample."""
    return FrameTruth(sample.instance, list(sample.object_ids), list(sample.object_types), list(sample.reachable))


def _box(mask: np.ndarray) -> tuple[float, float, float, float]:
    ys, xs = np.nonzero(mask)
    return (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))


class OracleDetector:
    """Detections read off the ground truth, behind the same interface as the learned predictor."""

    def __init__(self, classes: Sequence[str] | None = None, min_pixels: int = 1) -> None:
        # classes: restrict to these object types (index 0 = background), or None for every type.
        self.classes = list(classes) if classes is not None else ["__background__"]
        self._only = set(self.classes[1:]) if classes is not None else None
        self.min_pixels = min_pixels

    def _keep_type(self, object_type: str, pixels: int) -> bool:
        return (self._only is None or object_type in self._only) and pixels >= self.min_pixels

    def _keep(self, object_type: str, mask: np.ndarray) -> bool:
        return self._keep_type(object_type, int(mask.sum()))

    def _from_truth(self, truth: FrameTruth) -> list[Detection]:
        out = []
        present = np.unique(truth.instance)
        for idx in present[present >= 0]:
            idx = int(idx)
            mask = truth.instance == idx
            if not self._keep(truth.object_types[idx], mask):
                continue
            out.append(
                Detection(truth.object_types[idx], 1.0, _box(mask), mask, float(bool(truth.reachable[idx])), None)
            )
        return out

    def _from_sim(self, sim: Any) -> list[Detection]:
        out = []
        for vis in sim.visible_objects():
            # A world Simulator's items carry the frame's own box and pixel count, equal to the
            # mask's (x1, y1 exclusive): scanning the mask for them was most of the oracle's time.
            bbox, pixels = getattr(vis, "bbox", None), getattr(vis, "pixels", None)
            if pixels is not None and (pixels <= 0 or not self._keep_type(vis.object_type, pixels)):
                continue
            mask = np.asarray(sim.object_mask(vis.object_id), dtype=bool)
            if pixels is None and (not mask.any() or not self._keep(vis.object_type, mask)):
                continue
            box = tuple(float(v) for v in bbox) if bbox is not None else _box(mask)
            out.append(Detection(vis.object_type, 1.0, box, mask, float(bool(vis.reachable)), None))
        return out

    def predict(self, frames: Sequence[np.ndarray], sims: Sequence[Any] | None = None) -> list[list[Detection]]:
        if sims is None or len(sims) != len(frames):
            raise ValueError(
                f"OracleDetector.predict needs one ground-truth handle per frame "
                f"(got {0 if sims is None else len(sims)} for {len(frames)} frames)"
            )
        out = []
        for frame, gt in zip(frames, sims, strict=True):
            dets = self._from_truth(gt) if isinstance(gt, FrameTruth) else self._from_sim(gt)
            for d in dets:
                if d.mask.shape != frame.shape[:2]:
                    raise ValueError(f"ground-truth mask {d.mask.shape} does not match frame {frame.shape[:2]}")
            out.append(dets)
        return out
