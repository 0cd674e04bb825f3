"""Typed parameters of the tracked evaluation (params.yaml section ``evaluate``)."""

from __future__ import annotations

from dataclasses import dataclass

from stages.params import AT_LEAST_1, NON_NEGATIVE, Range, check_ranges


@dataclass
class EvaluateParams:
    """Parallelism, the bootstrap of the metrics and the detector (camera and episode limits: ``world``)."""

    # Worker processes, and episodes per unit of work (a finished unit survives an interrupt).
    workers: int = 2
    chunk: int = 8
    # 95% bootstrap intervals over episodes, seeded.
    bootstrap: int = 1000
    confidence: float = 0.95
    seed: int = 0
    # perception=detector: the trained checkpoint and the device it runs on; its inference settings
    # are those of `mtrack detect` (params detect, stages/detect/inference.py).
    detector_checkpoint: str = "data/detect/model/checkpoint.pt"
    device: str = "cpu"

    def __post_init__(self) -> None:
        check_ranges(self, RANGES)


RANGES = {"workers": AT_LEAST_1, "chunk": AT_LEAST_1, "bootstrap": NON_NEGATIVE,
          "confidence": Range(0, 1, open_lo=True, open_hi=True)}
