"""The detector's inference settings, resolved from params.yaml ``detect`` in one place.

``mtrack detect``, ``mtrack detect score`` and the evaluation's detector perception (the tracker's
checker and the learned agents) all run the checkpoint with these settings, never the ones the
checkpoint was trained with. Imports without torch: a run's spec carries them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from stages.detect.params import DetectParams


@dataclass(frozen=True)
class InferenceSettings:
    """What a checkpoint's detections depend on besides its weights (see DetectParams for each)."""

    score_thresh: float
    mask_thresh: float
    nms_thresh: float | None  # None: the checkpoint's box_nms_thresh
    refine: bool
    mask_rescore: bool
    max_detections: int | None = None  # per frame; None: the checkpoint's box_detections_per_img


def inference_settings(params: DetectParams, for_ap: bool = False) -> InferenceSettings:
    """The settings of ``params``: for detections (agents, tracker, detections.parquet), or for AP
    (``for_ap``: the low score cut and COCO's 100 detections per frame of ``mtrack detect score``)."""
    return InferenceSettings(
        score_thresh=params.eval_score_thresh if for_ap else params.score_thresh,
        mask_thresh=params.mask_thresh,
        nms_thresh=params.nms_thresh,
        refine=params.refine,
        mask_rescore=params.mask_rescore,
        max_detections=params.eval_max_detections if for_ap else None,
    )
