"""Object detection for M-Track: Mask R-CNN with a reachability head, and an oracle from ground truth.

``Detection``, ``Predictor``, ``OracleDetector`` and ``FrameTruth`` import without torch;
``MaskRCNNPredictor`` (and the rest of the learned model) loads torch on first use.
"""

from __future__ import annotations

from typing import Any

from stages.detect.detection import Detection, Predictor
from stages.detect.oracle import FrameTruth, OracleDetector

__all__ = ["Detection", "Predictor", "OracleDetector", "FrameTruth", "MaskRCNNPredictor"]


def __getattr__(name: str) -> Any:
    if name == "MaskRCNNPredictor":
        from stages.detect.predictor import MaskRCNNPredictor

        return MaskRCNNPredictor
    raise AttributeError(f"module 'stages.detect' has no attribute {name!r}")
