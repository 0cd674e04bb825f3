"""Typed parameters of the detect stage (params.yaml section ``detect``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from stages.detect.model import MaskRCNNConfig
from stages.params import AT_LEAST_1, NON_NEGATIVE, POSITIVE, PROBABILITY, Range, check_ranges
from stages.precision import resolve

OPTIMIZERS = ("adamw", "sgd")


@dataclass
class TrainParams:
    """The CPU training recipe: a step budget, optionally cut by a wall-clock limit."""

    steps: int = 6000  # optimizer steps (batches)
    batch_size: int = 4
    optimizer: str = "adamw"
    lr: float = 2e-3
    weight_decay: float = 1e-4
    momentum: float = 0.9  # sgd only
    warmup_steps: int = 200
    grad_clip: float = 10.0
    flip: float = 0.5  # horizontal flip probability
    jitter: float = 0.2  # brightness/contrast jitter strength
    # Train on random crop x crop windows of each frame at its own scale (0 = whole frames): a
    # 288-px crop of a 300-px frame skips the padding to 320 (stride 32), so a step costs less.
    crop: int = 0
    # Repeat-factor sampling (LVIS): frames with classes seen in fewer than this fraction of
    # frames repeat sqrt(thresh / fraction) times per epoch; 0 = uniform sampling.
    repeat_thresh: float = 0.0
    checkpoint_every: int = 200  # steps between checkpoints (a killed run resumes from the last)
    log_every: int = 50
    time_limit_min: float = 0.0  # stop (and save) after this many minutes of training in all; 0 = none
    num_threads: int = 0  # torch intra-op threads; 0 = torch's default
    # bfloat16 runs the backbone's convolutions under autocast (the heads, weights, gradients and
    # optimizer stay float32): faster on a CPU with AVX-512 BF16 / AMX, much slower on an AVX2 CPU,
    # which emulates it; "auto" picks by the CPU (stages/precision.py).
    precision: str = "auto"

    def __post_init__(self) -> None:
        resolve(self.precision, where="train.precision")  # validates; DetectParams resolves "auto" for its device
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer is {self.optimizer!r}, expected one of {', '.join(OPTIMIZERS)}")
        if self.crop < 0:
            raise ValueError(f"train.crop is {self.crop}: a crop size in pixels, or 0 for whole frames")
        check_ranges(self, TRAIN_RANGES)


@dataclass
class DetectParams:
    """Everything the detect stage reads: model, training, and inference thresholds."""

    device: str = "cpu"
    seed: int = 0
    # Ground-truth objects with fewer pixels are ignored in training and scoring (a few pixels
    # of a distant object carry no class evidence).
    min_pixels: int = 16
    # Object types to detect; empty = every type in the training frames (sorted).
    classes: list[str] = field(default_factory=list)
    model: MaskRCNNConfig = field(default_factory=MaskRCNNConfig)
    train: TrainParams = field(default_factory=TrainParams)
    score_thresh: float = 0.3  # detections kept: detections.parquet and evaluate --perception detector
    eval_score_thresh: float = 0.01  # detections kept for AP (a low cut keeps the full P/R curve)
    eval_max_detections: int = 100  # detections per frame kept for AP (COCO's maxDets)
    mask_thresh: float = 0.5  # mask probability -> binary mask
    # Per-class box NMS IoU at inference, replacing the checkpoint's box_nms_thresh (NMS does not
    # act in training, so it is tuned on a trained model); None keeps the checkpoint's.
    nms_thresh: float | None = 0.3
    # Inference refinement (ReachRoIHeads.refine): the box head runs again on each final box, and
    # the two class probabilities and the two boxes are averaged.
    refine: bool = True
    # Score x mean mask probability over the mask, after the score cuts above.
    mask_rescore: bool = True
    batch_size: int = 4  # frames per inference batch
    features: bool = False  # write the RoI feature vector of each detection

    def __post_init__(self) -> None:
        self.train.precision = resolve(self.train.precision, self.device, "train.precision")
        if self.nms_thresh is not None and not Range(0, 1, open_lo=True).holds(self.nms_thresh):
            raise ValueError(f"nms_thresh is {self.nms_thresh}: an IoU in (0, 1], or null for the checkpoint's own")
        check_ranges(self, RANGES)


TRAIN_RANGES = {
    "steps": AT_LEAST_1, "batch_size": AT_LEAST_1, "lr": POSITIVE, "weight_decay": NON_NEGATIVE,
    "momentum": Range(0, 1), "warmup_steps": NON_NEGATIVE, "grad_clip": POSITIVE, "flip": PROBABILITY,
    "jitter": NON_NEGATIVE, "crop": NON_NEGATIVE, "repeat_thresh": Range(0, 1), "checkpoint_every": AT_LEAST_1,
    "log_every": AT_LEAST_1, "time_limit_min": NON_NEGATIVE, "num_threads": NON_NEGATIVE,
}
RANGES = {
    "min_pixels": NON_NEGATIVE, "score_thresh": PROBABILITY, "eval_score_thresh": PROBABILITY,
    "eval_max_detections": AT_LEAST_1, "mask_thresh": PROBABILITY, "batch_size": AT_LEAST_1,
}
