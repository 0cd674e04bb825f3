"""The learned predictor: a trained ReachMaskRCNN behind the :class:`Predictor` interface."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stages.detect.detection import Detection
from stages.detect.inference import InferenceSettings
from stages.detect.model import ReachMaskRCNN
from stages.detect.transforms import to_tensor


def to_detections(
    output: dict[str, torch.Tensor],
    classes: Sequence[str],
    score_thresh: float = 0.0,
    mask_thresh: float = 0.5,
    with_features: bool = False,
    mask_rescore: bool = False,
) -> list[Detection]:
    """One frame's model output (boxes, labels, scores, masks (N,1,H,W), reachable, features) -> Detections.

    ``score_thresh`` cuts on the model's score. ``mask_rescore`` then multiplies each score by the
    mean mask probability over the detection's own mask, so confident masks rank first (mask AP is
    ranked by score); a detection whose mask is empty scores 0.
    """
    keep = output["scores"] >= score_thresh
    boxes = output["boxes"][keep].cpu().numpy()
    labels = output["labels"][keep].cpu().numpy()
    probs = output["masks"][keep, 0]  # (N,H,W)
    binary = probs >= mask_thresh
    scores = output["scores"][keep]
    if mask_rescore:
        inside = binary.flatten(1).sum(1)
        mean = (probs * binary).flatten(1).sum(1) / inside.clamp(min=1)
        scores = scores * torch.where(inside > 0, mean, torch.zeros_like(mean))
    scores = scores.cpu().numpy()
    masks = binary.cpu().numpy()
    reach = output["reachable"][keep].cpu().numpy()
    feats = output["features"][keep].cpu().numpy().astype(np.float32) if with_features else None
    return [
        Detection(
            label=classes[int(labels[i])],
            score=float(scores[i]),
            box=tuple(float(v) for v in boxes[i]),
            mask=masks[i],
            reachable=float(reach[i]),
            feature=feats[i] if feats is not None else None,
        )
        for i in range(len(scores))
    ]


class DetectorPredictor:
    """Runs the detector on batches of (H,W,3) uint8 frames; ``sims`` is accepted and ignored."""

    def __init__(
        self,
        model: ReachMaskRCNN,
        classes: Sequence[str],
        device: str = "cpu",
        score_thresh: float = 0.3,
        mask_thresh: float = 0.5,
        with_features: bool = False,
        nms_thresh: float | None = None,
        mask_rescore: bool = False,
        refine: bool = False,
    ) -> None:
        if len(classes) != model.num_classes:
            raise ValueError(f"{len(classes)} class names for a model with {model.num_classes} classes")
        self.classes = list(classes)
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.score_thresh = score_thresh
        self.mask_thresh = mask_thresh
        self.with_features = with_features
        self.nms_thresh = nms_thresh  # per-class box NMS IoU; None keeps the checkpoint's own
        self.mask_rescore = mask_rescore
        self.refine = refine  # the second box-head pass (ReachRoIHeads.refine)

    @property
    def nms_in_use(self) -> float:
        """The per-class box NMS IoU inference runs with: the predictor's, else the checkpoint's."""
        return self.model.roi_heads.nms_thresh if self.nms_thresh is None else self.nms_thresh

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", **kwargs: Any) -> DetectorPredictor:
        """Load ``data/detect/model/checkpoint.pt`` (or any checkpoint written by ``mtrack detect train``)."""
        from stages.detect.checkpoint import load_model

        model, classes, _ = load_model(path, device)
        return cls(model, classes, device=device, **kwargs)

    @classmethod
    def with_settings(cls, model: ReachMaskRCNN, classes: Sequence[str], settings: InferenceSettings,
                      device: str = "cpu", with_features: bool = False) -> DetectorPredictor:
        """``model`` run with ``settings`` (stages.detect.inference), whatever its checkpoint was trained with."""
        if settings.max_detections is not None:
            model.roi_heads.detections_per_img = settings.max_detections
        return cls(model, classes, device, score_thresh=settings.score_thresh, mask_thresh=settings.mask_thresh,
                   with_features=with_features, nms_thresh=settings.nms_thresh, mask_rescore=settings.mask_rescore,
                   refine=settings.refine)

    @torch.no_grad()
    def raw(self, frames: Sequence[np.ndarray]) -> list[dict[str, torch.Tensor]]:
        """The model's output dicts for a batch of frames."""
        if len(frames) == 0:
            return []
        images = [to_tensor(f).to(self.device) for f in frames]
        # The predictor's cut replaces the model's own: boxes under it would be dropped anyway
        # (sparing their mask and reachability heads and the pasting, a third of the time per
        # frame), and a cut below the model's must keep what the model would have dropped.
        # The NMS threshold acts only at inference, so it can be tuned without retraining.
        heads = self.model.roi_heads
        saved = heads.score_thresh, heads.nms_thresh, heads.refine
        heads.score_thresh, heads.nms_thresh, heads.refine = self.score_thresh, self.nms_in_use, self.refine
        try:
            return self.model(images)
        finally:
            heads.score_thresh, heads.nms_thresh, heads.refine = saved

    def reachability(
        self, frames: Sequence[np.ndarray], boxes: Sequence[np.ndarray], labels: Sequence[Sequence[str]]
    ) -> list[np.ndarray]:
        """Reachable probability of given boxes ((N,4) xyxy) with given class names, per frame."""
        index = {c: i for i, c in enumerate(self.classes)}
        images = [to_tensor(f).to(self.device) for f in frames]
        tb = [torch.as_tensor(np.asarray(b, dtype=np.float32).reshape(-1, 4), device=self.device) for b in boxes]
        tl = [torch.tensor([index[c] for c in labs], dtype=torch.int64, device=self.device) for labs in labels]
        return [p.cpu().numpy() for p in self.model.reachability(images, tb, tl)]

    def predict(self, frames: Sequence[np.ndarray], sims: Sequence[Any] | None = None) -> list[list[Detection]]:
        return [
            to_detections(o, self.classes, self.score_thresh, self.mask_thresh, self.with_features, self.mask_rescore)
            for o in self.raw(frames)
        ]
