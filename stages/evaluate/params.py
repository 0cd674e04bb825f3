"""Typed parameters of the tracked evaluation (params.yaml section ``evaluate``)."""

from __future__ import annotations

from dataclasses import dataclass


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
    # perception=detector: the trained checkpoint, the device it runs on, its score threshold.
    detector_checkpoint: str = "data/detect/model/checkpoint.pt"
    device: str = "cpu"
    detector_score: float = 0.3

    def __post_init__(self) -> None:
        if self.workers < 1 or self.chunk < 1:
            raise ValueError("workers and chunk must be at least 1")
        if not 0.0 < self.confidence < 1.0:
            raise ValueError(f"confidence must be in (0, 1), got {self.confidence}")
        if self.bootstrap < 0:
            raise ValueError("bootstrap must be >= 0")
