"""The detect stage: train (resumable), detect (frames -> detections.parquet) and score (-> JSON).

Each takes its inputs as a frame source (render shards or any :class:`FrameSource`) so tests can
run them on synthetic frames.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import torch

from stages.artifacts import Schema, write_json, write_table
from stages.detect.checkpoint import check_classes, load_model, read_checkpoint, save_checkpoint
from stages.detect.data import DetectionDataset, FrameSource, class_list, collate
from stages.detect.detection import encode_mask
from stages.detect.engine import evaluate, iter_predictions, train_one_epoch
from stages.detect.inference import inference_settings
from stages.detect.model import build_model
from stages.detect.params import DetectParams
from stages.detect.predictor import DetectorPredictor
from stages.detect.transforms import train_transforms
from stages.errors import MtrackError
from stages.params import as_dict
from stages.schedules import Schedule
from stages.threads import set_threads

CHECKPOINT = "checkpoint.pt"
# The cosine schedule anneals to this share of the base rate, not to zero.
LR_FLOOR = 0.02

DETECTIONS = Schema(
    "detect.detections",
    1,
    {
        "frame": pa.string(),  # the frame key of the render index
        "label": pa.string(),
        "class_id": pa.int32(),
        "score": pa.float32(),
        "x0": pa.float32(),
        "y0": pa.float32(),
        "x1": pa.float32(),
        "y1": pa.float32(),
        "mask_height": pa.int32(),
        "mask_width": pa.int32(),
        "mask_rle": pa.string(),  # COCO compressed RLE counts (pycocotools), column-major
        "reachable": pa.float32(),  # probability that the object is within 1.5 m
        "feature": pa.list_(pa.float32()),  # RoI feature vector; present when params.features
    },
    optional=frozenset({"feature"}),
)


def _source_types(source: FrameSource) -> set[str]:
    return set(source.object_types())


def frame_types(source: FrameSource, min_pixels: int = 1) -> list[set[str]]:
    """The object types of each frame (objects of at least ``min_pixels`` pixels where known).

    Sources with a ``frame_types(min_pixels)`` method answer from their metadata (shards need
    not be decoded); others are read frame by frame.
    """
    if hasattr(source, "frame_types"):
        return source.frame_types(min_pixels)
    from stages.detect.data import instances

    return [{i.label for i in instances(source[k], min_pixels)} for k in range(len(source))]


def repeat_factors(types: list[set[str]], thresh: float) -> np.ndarray:
    """LVIS repeat-factor sampling: frame i repeats max over its classes c of max(1, sqrt(thresh / f_c)).

    f_c is the fraction of frames showing class c, so frames with rare classes are seen more
    often (AP is a mean over classes: rare ones weigh as much as common ones). thresh <= 0: all 1.
    """
    n = len(types)
    if thresh <= 0 or n == 0:
        return np.ones(n)
    counts: dict[str, int] = {}
    for ts in types:
        for t in ts:
            counts[t] = counts.get(t, 0) + 1
    rc = {t: max(1.0, math.sqrt(thresh / (c / n))) for t, c in counts.items()}
    return np.array([max((rc[t] for t in ts), default=1.0) for ts in types])


def epoch_order(source: FrameSource, seed: int, epoch: int, repeats: np.ndarray | None = None) -> np.ndarray:
    """A shuffled frame order for one epoch, fixed by (seed, epoch).

    Sources stored in shards (with ``blocks()`` and ``cache_shards``) are shuffled shard-group
    by shard-group, so each shard is decoded once per epoch instead of once per frame. With
    ``repeats`` (repeat factors per frame) frame i appears floor(r_i) or ceil(r_i) times,
    rounded stochastically per epoch as in LVIS/detectron2.
    """
    rng = np.random.default_rng([seed, epoch])
    n = len(source)
    if repeats is None:
        copies = np.ones(n, dtype=np.int64)
    else:
        copies = np.floor(repeats).astype(np.int64) + (rng.random(n) < repeats - np.floor(repeats))
    blocks = source.blocks() if hasattr(source, "blocks") else None
    if not blocks:
        return rng.permutation(np.repeat(np.arange(n), copies))
    group = max(1, int(getattr(source, "cache_shards", 1)))
    shuffled = [blocks[i] for i in rng.permutation(len(blocks))]
    parts = []
    for g in range(0, len(shuffled), group):
        idx = np.concatenate([np.arange(b.start, b.stop) for b in shuffled[g : g + group]])
        parts.append(rng.permutation(np.repeat(idx, copies[idx])))
    return np.concatenate(parts)


def _batches(
    dataset: DetectionDataset, batch_size: int, seed: int, start_step: int, total: int,
    repeats: np.ndarray | None = None,
) -> Iterator[tuple[list, list]]:
    """Batches for steps start_step..total-1, each step's order and augmentation fixed by (seed, step).

    A resumed run therefore sees exactly the batches an uninterrupted one would have (epochs
    differ in length under repeat-factor sampling, so the epochs before start_step are replayed
    from their seeds to find where it falls).
    """
    epoch, first = 0, 0  # first = the step at which `epoch` begins
    order = epoch_order(dataset.source, seed, epoch, repeats)
    for step in range(start_step, total):
        while step >= first + max(1, len(order) // batch_size):
            first += max(1, len(order) // batch_size)
            epoch += 1
            order = epoch_order(dataset.source, seed, epoch, repeats)
        k = step - first
        idx = order[k * batch_size : (k + 1) * batch_size]
        torch.manual_seed(seed * 1_000_003 + step)  # augmentation and RoI sampling of this step
        yield collate([dataset[int(i)] for i in idx])


def train(
    params: DetectParams,
    source: FrameSource,
    out_dir: str | Path,
    resume: bool = True,
    log: Callable[[str], None] = print,
    source_name: str = "frames",
) -> Path:
    """Train (or resume training) the detector on ``source``; returns the checkpoint path.

    The checkpoint (model, optimizer, step, resolved params, class list, elapsed
    time, loss history) is saved every ``train.checkpoint_every`` steps and at the end.
    """
    out_dir = Path(out_dir)
    ckpt_path = out_dir / CHECKPOINT
    tp = params.train
    set_threads(tp.num_threads)
    device = torch.device(params.device)
    if len(source) == 0:
        raise MtrackError(f"{source_name}: no frames to train on")
    types = _source_types(source)
    classes = class_list(params.classes) if params.classes else class_list(types)
    ckpt: dict[str, Any] | None = None
    if resume and ckpt_path.exists():
        ckpt = read_checkpoint(ckpt_path, params.device)
        if list(ckpt["classes"]) != classes:
            check_classes(ckpt_path, list(ckpt["classes"]), source_name, types)
            classes = list(ckpt["classes"])
        if ckpt["config"] != as_dict(params.model):
            raise MtrackError(
                f"{ckpt_path}: checkpoint field 'config' differs from params detect.model; "
                "delete the checkpoint or pass --fresh to start over"
            )
    torch.manual_seed(params.seed)
    model = build_model(params.model, len(classes)).to(device)
    if tp.optimizer == "adamw":
        opt: torch.optim.Optimizer = torch.optim.AdamW(model.parameters(), lr=tp.lr, weight_decay=tp.weight_decay)
    else:
        opt = torch.optim.SGD(model.parameters(), lr=tp.lr, momentum=tp.momentum, weight_decay=tp.weight_decay)
    step, elapsed, cpu, history = 0, 0.0, 0.0, []
    if ckpt is not None:
        model.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        step, elapsed, history = int(ckpt["step"]), float(ckpt.get("elapsed_s", 0.0)), list(ckpt.get("history", []))
        cpu = float(ckpt.get("cpu_s", 0.0))
        log(f"resuming from {ckpt_path} at step {step} ({elapsed / 60:.1f} min trained)")
    sched = Schedule(opt, "cosine", tp.steps, warmup=tp.warmup_steps, floor=LR_FLOOR,
                     time_limit_s=tp.time_limit_min * 60, base=[tp.lr] * len(opt.param_groups))
    sched.update(step, elapsed)
    if step >= tp.steps:
        log(f"{ckpt_path}: already trained for {step} steps")
        return ckpt_path
    dataset = DetectionDataset(source, classes, params.min_pixels, train_transforms(tp.flip, tp.jitter, crop=tp.crop, min_pixels=params.min_pixels))
    repeats = None
    if tp.repeat_thresh > 0:
        repeats = repeat_factors(frame_types(source, params.min_pixels), tp.repeat_thresh)
        log(f"repeat-factor sampling (thresh {tp.repeat_thresh}): {repeats.sum() / len(repeats):.2f} x frames "
            f"per epoch, {int((repeats > 1).sum())} frames repeated")

    def save() -> None:
        save_checkpoint(
            ckpt_path,
            {
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "config": as_dict(params.model),
                "classes": classes,
                "step": step,
                "elapsed_s": elapsed,
                "cpu_s": cpu,
                "params": json.loads(json.dumps(as_dict(params))),
                "history": history,
                "frames": len(source),
            },
        )

    t_start, c_start = time.perf_counter(), time.process_time()
    base_elapsed, base_cpu = elapsed, cpu
    window: dict[str, float] = {}

    def on_step(losses: dict[str, float]) -> bool:
        nonlocal step, elapsed, cpu
        step += 1
        elapsed = base_elapsed + time.perf_counter() - t_start
        cpu = base_cpu + time.process_time() - c_start  # differs from elapsed on a shared machine
        for k, v in losses.items():
            window[k] = window.get(k, 0.0) + v
        if step % tp.log_every == 0 or step == tp.steps:
            n = tp.log_every if step % tp.log_every == 0 else step % tp.log_every
            mean = {k: round(v / n, 4) for k, v in window.items()}
            history.append({"step": step, "elapsed_s": round(elapsed, 1), "cpu_s": round(cpu, 1), **mean})
            log(f"step {step}/{tp.steps} {elapsed / 60:.1f} min (cpu {cpu / 60:.1f} min) lr {sched.lr:.2e} "
                + json.dumps(mean))
            window.clear()
        sched.update(step, elapsed)
        out_of_time = tp.time_limit_min > 0 and elapsed >= tp.time_limit_min * 60
        if step % tp.checkpoint_every == 0 or step >= tp.steps or out_of_time:
            save()
        if out_of_time:
            log(f"time limit of {tp.time_limit_min} min reached at step {step}")
        return out_of_time

    train_one_epoch(
        model, opt, _batches(dataset, tp.batch_size, params.seed, step, tp.steps, repeats), device, tp.grad_clip, on_step,
        tp.precision,
    )
    save()
    return ckpt_path


def _predictor(params: DetectParams, checkpoint: str | Path, source: FrameSource, source_name: str, for_ap: bool):
    model, classes, _ = load_model(checkpoint, params.device)
    check_classes(checkpoint, classes, source_name, _source_types(source))
    return DetectorPredictor.with_settings(model, classes, inference_settings(params, for_ap), params.device,
                                           with_features=params.features)


def detect(
    params: DetectParams, checkpoint: str | Path, source: FrameSource, out_path: str | Path, source_name: str = "frames"
) -> Path:
    """Run the detector on every frame of ``source``; write ``detections.parquet`` (schema above)."""
    set_threads(params.train.num_threads)
    predictor = _predictor(params, checkpoint, source, source_name, for_ap=False)
    dataset = DetectionDataset(source, predictor.classes, params.min_pixels)
    index = {c: i for i, c in enumerate(predictor.classes)}
    rows: dict[str, list] = {k: [] for k in DETECTIONS.columns}
    for i, dets in iter_predictions(predictor, dataset, params.batch_size):
        key = source[i].key
        for d in dets:  # masks become RLE at once: memory stays small on large splits
            rle = encode_mask(d.mask)
            rows["frame"].append(key)
            rows["label"].append(d.label)
            rows["class_id"].append(index[d.label])
            rows["score"].append(d.score)
            for name, v in zip(("x0", "y0", "x1", "y1"), d.box, strict=True):
                rows[name].append(v)
            rows["mask_height"].append(rle["size"][0])
            rows["mask_width"].append(rle["size"][1])
            rows["mask_rle"].append(rle["counts"])
            rows["reachable"].append(d.reachable)
            rows["feature"].append(d.feature.tolist() if d.feature is not None else None)
    if not params.features:
        rows.pop("feature")
    table = pa.table({k: pa.array(v, type=DETECTIONS.columns[k]) for k, v in rows.items()})
    return write_table(table, out_path, DETECTIONS, params=params, inputs=[str(checkpoint), source_name])


def score(
    params: DetectParams, checkpoint: str | Path, source: FrameSource, out_path: str | Path, source_name: str = "frames"
) -> dict[str, Any]:
    """Box/mask AP and reachability scores of the checkpoint on ``source``; writes them as JSON."""
    set_threads(params.train.num_threads)
    # AP is COCO's, which ranks up to 100 detections per image; the model's own cap serves agents.
    predictor = _predictor(params, checkpoint, source, source_name, for_ap=True)
    dataset = DetectionDataset(source, predictor.classes, params.min_pixels)
    scores = evaluate(predictor, dataset, params.batch_size)
    scores["max_detections"] = params.eval_max_detections
    scores["score_thresh"] = params.eval_score_thresh
    scores["nms_thresh"] = predictor.nms_in_use
    scores["refine"] = params.refine
    scores["mask_rescore"] = params.mask_rescore
    scores["checkpoint"] = str(checkpoint)
    scores["frames_source"] = source_name
    scores["min_pixels"] = params.min_pixels
    write_json(scores, out_path, "detect.score")
    return scores
