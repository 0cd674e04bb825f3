"""Detection scores: COCO box and mask AP (pycocotools) and reachability accuracy / F1 per class.

Reachability is scored on the detections that found an object: each ground-truth object is
matched greedily (highest score first, same class, mask IoU >= 0.5) to at most one detection,
and the detection's reachable probability (>= 0.5 means reachable) is compared with the truth.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from stages.detect.data import Instance
from stages.detect.detection import Detection, encode_mask
from stages.track.checker import mask_iou

MATCH_IOU = 0.5


def _coco_eval(gt: dict, dets: list[dict], iou_type: str, n_classes: int) -> tuple[float, float, dict[int, tuple]]:
    """(AP@0.5, mAP@0.5:0.95, {class id: (AP50, mAP)}) for one IoU type; classes without truth omitted."""
    if not dets or not gt["annotations"]:
        return 0.0, 0.0, {c: (0.0, 0.0) for c in {a["category_id"] for a in gt["annotations"]}}
    with contextlib.redirect_stdout(io.StringIO()):  # pycocotools prints its progress
        coco_gt = COCO()
        coco_gt.dataset = gt
        coco_gt.createIndex()
        coco_dt = coco_gt.loadRes(dets)
        ev = COCOeval(coco_gt, coco_dt, iou_type)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    precision = ev.eval["precision"]  # (T iou thresholds, R recalls, K classes, A areas, M maxDets)
    per_class = {}
    for k, cat in enumerate(ev.params.catIds):
        p = precision[:, :, k, 0, -1]
        if (p[0] > -1).any():
            per_t = [float(row[row > -1].mean()) if (row > -1).any() else 0.0 for row in p]
            per_class[cat] = (per_t[0], float(np.mean(per_t)))
    return float(ev.stats[1]), float(ev.stats[0]), per_class


def match_reachability(truth: Sequence[Instance], dets: Sequence[Detection]) -> list[tuple[str, bool, float]]:
    """(class, true reachable, predicted probability) for each matched truth/detection pair."""
    used: set[int] = set()
    pairs = []
    for d in sorted(dets, key=lambda d: -d.score):
        best, best_iou = -1, MATCH_IOU
        for j, t in enumerate(truth):
            if j in used or t.label != d.label:
                continue
            iou = mask_iou(t.mask, d.mask)
            if iou >= best_iou:
                best, best_iou = j, iou
        if best >= 0:
            used.add(best)
            pairs.append((d.label, truth[best].reachable, float(d.reachable)))
    return pairs


def binary_scores(truth: list[bool], pred: list[bool]) -> dict[str, float]:
    t = np.asarray(truth, dtype=bool)
    p = np.asarray(pred, dtype=bool)
    if len(t) == 0:
        return {"n": 0, "accuracy": float("nan"), "f1": float("nan"), "precision": float("nan"), "recall": float("nan")}
    tp = int((t & p).sum())
    fp = int((~t & p).sum())
    fn = int((t & ~p).sum())
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return {"n": len(t), "accuracy": float((t == p).mean()), "f1": f1, "precision": prec, "recall": rec}


class DetectionScorer:
    """Accumulates frames one at a time (masks become RLE at once, so memory stays small)."""

    def __init__(self, classes: Sequence[str]) -> None:
        self.classes = list(classes)
        self.cat = {c: i for i, c in enumerate(self.classes) if i > 0}
        self.gt: dict[str, Any] = {
            "images": [],
            "annotations": [],
            "categories": [{"id": i, "name": c} for c, i in self.cat.items()],
        }
        self.box_dets: list[dict] = []
        self.mask_dets: list[dict] = []
        self.pairs: list[tuple[str, bool, float]] = []

    def add(self, truth: Sequence[Instance], preds: Sequence[Detection]) -> None:
        """One frame's ground-truth objects and detections."""
        img_id = len(self.gt["images"])
        h, w = truth[0].mask.shape if truth else (preds[0].mask.shape if preds else (1, 1))
        self.gt["images"].append({"id": img_id, "height": int(h), "width": int(w)})
        for t in truth:
            if t.label not in self.cat:
                continue
            x0, y0, x1, y1 = t.box
            self.gt["annotations"].append(
                {
                    "id": len(self.gt["annotations"]) + 1,
                    "image_id": img_id,
                    "category_id": self.cat[t.label],
                    "bbox": [x0, y0, x1 - x0, y1 - y0],
                    "area": float(t.mask.sum()),
                    "segmentation": encode_mask(t.mask),
                    "iscrowd": 0,
                }
            )
        for d in preds:
            if d.label not in self.cat:
                continue
            x0, y0, x1, y1 = d.box
            common = {"image_id": img_id, "category_id": self.cat[d.label], "score": float(d.score)}
            self.box_dets.append({**common, "bbox": [x0, y0, x1 - x0, y1 - y0]})
            self.mask_dets.append({**common, "segmentation": encode_mask(d.mask)})
        self.pairs += match_reachability(truth, preds)

    def result(self) -> dict[str, Any]:
        """Box/mask AP@0.5 and mAP@0.5:0.95, reachability accuracy/F1, overall and per class."""
        classes, cat, gt, pairs = self.classes, self.cat, self.gt, self.pairs
        box50, box_map, box_pc = _coco_eval(gt, self.box_dets, "bbox", len(classes))
        mask50, mask_map, mask_pc = _coco_eval(gt, self.mask_dets, "segm", len(classes))
        reach = binary_scores([p[1] for p in pairs], [p[2] >= 0.5 for p in pairs])
        n_truth = {c: 0 for c in cat}
        for a in gt["annotations"]:
            n_truth[classes[a["category_id"]]] += 1
        per_class = {}
        for c, i in cat.items():
            if n_truth[c] == 0:
                continue
            sel = [p for p in pairs if p[0] == c]
            per_class[c] = {
                "n_truth": n_truth[c],
                "box_ap50": box_pc.get(i, (0.0, 0.0))[0],
                "box_map": box_pc.get(i, (0.0, 0.0))[1],
                "mask_ap50": mask_pc.get(i, (0.0, 0.0))[0],
                "mask_map": mask_pc.get(i, (0.0, 0.0))[1],
                "reachable": binary_scores([p[1] for p in sel], [p[2] >= 0.5 for p in sel]),
            }
        return {
            "frames": len(gt["images"]),
            "objects": len(gt["annotations"]),
            "detections": len(self.box_dets),
            "box_ap50": box50,
            "box_map": box_map,
            "mask_ap50": mask50,
            "mask_map": mask_map,
            "reachable": reach,
            "per_class": per_class,
        }


def score_detections(
    truths: Sequence[Sequence[Instance]], predictions: Sequence[Sequence[Detection]], classes: Sequence[str]
) -> dict[str, Any]:
    """Scores of whole lists: ``truths[i]`` and ``predictions[i]`` belong to frame i; ``classes[0]`` is background."""
    if len(truths) != len(predictions):
        raise ValueError(f"{len(truths)} frames of truth but {len(predictions)} of predictions")
    scorer = DetectionScorer(classes)
    for truth, preds in zip(truths, predictions, strict=True):
        scorer.add(truth, preds)
    return scorer.result()
