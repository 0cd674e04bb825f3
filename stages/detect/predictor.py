"""The learned predictor: a trained ReachMaskRCNN behind the :class:`Predictor` interface."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stages.detect.detection import Detection
from stages.detect.model import ReachMaskRCNN
from stages.detect.transforms import to_tensor


def to_detections(
    output: dict[str, torch.Tensor],
    classes: Sequence[str],
    score_thresh: float = 0.0,
    mask_thresh: float = 0.5,
    with_features: bool = False,
) -> list[Detection]:
    """One frame's model output (boxes, labels, scores, masks (N,1,H,W), reachable, features) -> Detections."""
    keep = output["scores"] >= score_thresh
    boxes = output["boxes"][keep].cpu().numpy()
    labels = output["labels"][keep].cpu().numpy()
    scores = output["scores"][keep].cpu().numpy()
    masks = (output["masks"][keep, 0] >= mask_thresh).cpu().numpy()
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


class MaskRCNNPredictor:
    """Runs the detector on batches of (H,W,3) uint8 frames; ``sims`` is accepted and ignored."""

    def __init__(
        self,
        model: ReachMaskRCNN,
        classes: Sequence[str],
        device: str = "cpu",
        score_thresh: float = 0.3,
        mask_thresh: float = 0.5,
        with_features: bool = False,
    ) -> None:
        if len(classes) != model.num_classes:
            raise ValueError(f"{len(classes)} class names for a model with {model.num_classes} classes")
        self.classes = list(classes)
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.score_thresh = score_thresh
        self.mask_thresh = mask_thresh
        self.with_features = with_features

    @classmethod
    def from_checkpoint(cls, path: str | Path, device: str = "cpu", **kwargs: Any) -> MaskRCNNPredictor:
        """Load ``data/detect/model/checkpoint.pt`` (or any checkpoint written by ``mtrack detect train``)."""
        from stages.detect.checkpoint import load_model

        model, classes, _ = load_model(path, device)
        return cls(model, classes, device=device, **kwargs)

    @torch.no_grad()
    def raw(self, frames: Sequence[np.ndarray]) -> list[dict[str, torch.Tensor]]:
        """The model's output dicts for a batch of frames."""
        if len(frames) == 0:
            return []
        images = [to_tensor(f).to(self.device) for f in frames]
        # The predictor's cut replaces the model's own: boxes under it would be dropped anyway
        # (sparing their mask and reachability heads and the pasting, a third of the time per
        # frame), and a cut below the model's must keep what the model would have dropped.
        heads = self.model.roi_heads
        saved = heads.score_thresh
        heads.score_thresh = self.score_thresh
        try:
            return self.model(images)
        finally:
            heads.score_thresh = saved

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
            to_detections(o, self.classes, self.score_thresh, self.mask_thresh, self.with_features)
            for o in self.raw(frames)
        ]
