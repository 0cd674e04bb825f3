"""Object detection for M-Track: Mask R-CNN with a reachability head, and an oracle from ground truth.

``Detection``, ``Predictor``, ``OracleDetector`` and ``FrameTruth`` import without torch;
``DetectorPredictor`` (and the rest of the learned model) loads torch on first use.

    p = DetectorPredictor.from_checkpoint("data/detect/model/checkpoint.pt", score_thresh=0.3)
    dets = p.predict([rgb])[0]            # list[Detection] for one (H,W,3) uint8 frame
    oracle = OracleDetector()
    dets = oracle.predict([rgb], [sim])[0]  # sim: the Simulator showing rgb, or a FrameTruth

CPU training recipe (params.yaml ``detect``): frames from ``mtrack world render --split train
--every 8 --max-trajectories 1000``, then ``mtrack detect train``: the small ResNet-FPN (widths
24/48/96/160, FPN 64) with 8- and 16-px anchors on the stride-4 level, AdamW 2e-3, batch 4,
repeat-factor sampling of frames with rare classes, 2 threads, 60 minutes (the cosine schedule
anneals by the time limit); ``mtrack detect score --split valid_unseen`` scores it. The tiny
recipe of the tests (tests/detect/conftest.py: 96x96 synthetic frames, widths 8/16/16/32) trains
in seconds.
"""

from __future__ import annotations

from typing import Any

from stages.detect.detection import Detection, Predictor
from stages.detect.oracle import FrameTruth, OracleDetector

__all__ = ["Detection", "Predictor", "OracleDetector", "FrameTruth", "DetectorPredictor"]


def __getattr__(name: str) -> Any:
    if name == "DetectorPredictor":
        from stages.detect.predictor import DetectorPredictor

        return DetectorPredictor
    raise AttributeError(f"module 'stages.detect' has no attribute {name!r}")
