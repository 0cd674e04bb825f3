"""What every perception module hands the tracker and agents: detections per frame.

No torch here, so the tracker, agents and world wrappers can import it cheaply.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass
class Detection:
    """One detected object in one frame."""

    label: str  # object type, e.g. "Mug"
    score: float  # confidence in [0, 1]
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 in pixels
    mask: np.ndarray  # (H,W) bool
    reachable: float  # probability that the object is within reach (1.5 m)
    feature: np.ndarray | None = None  # RoI feature vector (float32) for agents, if asked for


def encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """(H,W) bool -> COCO compressed RLE {"size": [H, W], "counts": str} (column-major, pycocotools)."""
    from pycocotools import mask as mask_utils

    rle = mask_utils.encode(np.asfortranarray(np.asarray(mask).astype(np.uint8)))
    return {"size": [int(rle["size"][0]), int(rle["size"][1])], "counts": rle["counts"].decode("ascii")}


def decode_mask(rle: dict[str, Any]) -> np.ndarray:
    """COCO compressed RLE (counts as str or bytes) -> (H,W) bool."""
    from pycocotools import mask as mask_utils

    counts = rle["counts"]
    r = {"size": list(rle["size"]), "counts": counts.encode("ascii") if isinstance(counts, str) else counts}
    return mask_utils.decode(r).astype(bool)


@runtime_checkable
class Predictor(Protocol):
    """A batch of frames in, one list of detections per frame out.

    ``sims`` is one ground-truth handle per frame (a world Simulator showing that frame, or a
    :class:`stages.detect.oracle.FrameTruth`); learned predictors ignore it, the oracle needs it.
    """

    classes: list[str]  # object types, index 0 = background

    def predict(self, frames: Sequence[np.ndarray], sims: Sequence[Any] | None = None) -> list[list[Detection]]: ...
