"""The training and evaluation loops, split as in torchvision's detection references."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

import torch
from torch import Tensor

from stages.detect.data import DetectionDataset, instances
from stages.detect.detection import Detection, Predictor
from stages.detect.metrics import DetectionScorer, binary_scores
from stages.detect.model import PRECISION_DTYPES
from stages.detect.transforms import Target
from stages.errors import MtrackError
from stages.progress import track


@contextlib.contextmanager
def backbone_precision(model: torch.nn.Module, precision: str) -> Iterator[None]:
    """Run ``model``'s backbone (a :class:`MixedPrecisionFPN`) at ``precision`` inside the block."""
    backbone = model.backbone
    saved = backbone.autocast_dtype
    backbone.autocast_dtype = PRECISION_DTYPES[precision]
    try:
        yield
    finally:
        backbone.autocast_dtype = saved


def train_one_epoch(
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    batches: Iterable[tuple[list[Tensor], list[Target]]],
    device: torch.device,
    grad_clip: float = 10.0,
    on_step: Callable[[dict[str, float]], bool] | None = None,
    precision: str = "float32",
) -> dict[str, float]:
    """One pass over ``batches``; returns the mean of each loss term.

    ``precision="bfloat16"`` autocasts the backbone's convolutions; the heads, the losses and the
    optimizer stay float32.

    ``on_step(losses)`` runs after every optimizer step; returning True stops the epoch early
    (the caller uses it for learning-rate schedules, checkpoints, step budgets and time limits).
    """
    model.train()
    sums: dict[str, float] = {}
    n = 0
    with backbone_precision(model, precision):
        for images, targets in batches:
            images = [im.to(device) for im in images]
            targets = [{k: v.to(device) for k, v in t.items()} for t in targets]
            loss_dict = model(images, targets)
            loss = sum(loss_dict.values())
            if not torch.isfinite(loss):
                raise MtrackError(
                    f"training diverged: loss is {loss.item()} ({ {k: v.item() for k, v in loss_dict.items()} })"
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
            optimizer.step()
            values = {k: float(v.detach()) for k, v in loss_dict.items()}
            values["loss"] = float(loss.detach())
            for k, v in values.items():
                sums[k] = sums.get(k, 0.0) + v
            n += 1
            if on_step is not None and on_step(values):
                break
    return {k: v / max(n, 1) for k, v in sums.items()}


def iter_predictions(
    predictor: Predictor, dataset: DetectionDataset, batch_size: int = 4, description: str = "detecting"
) -> Iterator[tuple[int, list[Detection]]]:
    """(frame index, detections) for every frame of ``dataset.source``, a batch at a time."""
    source = dataset.source
    starts = range(0, len(source), batch_size)
    for s in track(starts, description, total=len(starts)):
        idx = list(range(s, min(s + batch_size, len(source))))
        yield from zip(idx, predictor.predict([source[i].rgb for i in idx]), strict=True)


def evaluate(
    predictor: Predictor,
    dataset: DetectionDataset,
    batch_size: int = 4,
    predictions: Sequence[Sequence[Detection]] | None = None,
) -> dict[str, Any]:
    """COCO box/mask AP and reachability scores of ``predictor`` on ``dataset`` (or of given ``predictions``).

    Frames are scored as they are detected, so memory does not grow with the split's size. A
    predictor with a ``reachability(frames, boxes, labels)`` method (the learned one) is also
    scored on the ground-truth boxes (``reachable_on_truth``): the reachability head alone,
    whatever the detector found.
    """
    scorer = DetectionScorer(dataset.classes)
    source = dataset.source
    on_truth: list[tuple[bool, float]] = []
    head = getattr(predictor, "reachability", None) if predictions is None else None

    def truth(k: int) -> list:
        return [i for i in instances(source[k], dataset.min_pixels) if i.label in dataset.class_index]

    t0, c0 = time.perf_counter(), time.process_time()
    if predictions is None:
        starts = range(0, len(source), batch_size)
        for s in track(starts, "evaluating", total=len(starts)):
            idx = list(range(s, min(s + batch_size, len(source))))
            frames = [source[i].rgb for i in idx]
            truths = [truth(i) for i in idx]
            for t, dets in zip(truths, predictor.predict(frames), strict=True):
                scorer.add(t, dets)
            if head is not None:
                probs = head(frames, [[x.box for x in t] for t in truths], [[x.label for x in t] for t in truths])
                on_truth += [(x.reachable, float(p)) for t, ps in zip(truths, probs, strict=True)
                             for x, p in zip(t, ps, strict=True)]
    else:
        for k, dets in enumerate(predictions):
            scorer.add(truth(k), dets)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    scores = scorer.result()
    if head is not None:
        scores["reachable_on_truth"] = binary_scores([t for t, _ in on_truth], [p >= 0.5 for _, p in on_truth])
    if predictions is None:
        # Detection and scoring together; bench/bench_detect.py times inference alone.
        scores["seconds_wall"] = round(wall, 1)
        scores["seconds_cpu"] = round(cpu, 1)
    return scores
