"""Detector checkpoints: model weights, architecture config, class list and the training state.

One file (``checkpoint.pt``) holds everything a resumed run or a predictor needs; it is written
atomically so an interrupted save never leaves a broken checkpoint behind.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import torch

from stages.artifacts import atomic_path, read_torch
from stages.detect.model import MaskRCNNConfig, ReachMaskRCNN, build_model
from stages.errors import ArtifactError, MtrackError

FORMAT = "mtrack.detect.checkpoint/v1"
REQUIRED = ("format", "model", "config", "classes", "step")


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` (must hold model, config, classes, step) to ``path`` atomically."""
    missing = [k for k in REQUIRED if k != "format" and k not in state]
    if missing:
        raise ValueError(f"checkpoint state lacks {', '.join(missing)}")
    path = Path(path)
    with atomic_path(path, ".pt") as tmp:
        torch.save({"format": FORMAT, **state}, tmp)
    return path


def read_checkpoint(path: str | Path, device: str = "cpu") -> dict[str, Any]:
    """Load and validate a checkpoint file; errors name the file and the field."""
    path = Path(path)
    if not path.exists():
        raise MtrackError(f"{path}: no such checkpoint (train one with `mtrack detect train`)")
    ckpt = read_torch(path, "detector checkpoint", map_location=device)
    if not isinstance(ckpt, dict):
        raise ArtifactError(f"{path}: not a detector checkpoint (top level is {type(ckpt).__name__})")
    for key in REQUIRED:
        if key not in ckpt:
            raise ArtifactError(f"{path}: checkpoint field '{key}' is missing")
    if ckpt["format"] != FORMAT:
        raise ArtifactError(f"{path}: checkpoint field 'format' is {ckpt['format']!r}, expected {FORMAT!r}")
    return ckpt


def config_from(ckpt: dict[str, Any], path: str | Path) -> MaskRCNNConfig:
    names = {f.name for f in dataclasses.fields(MaskRCNNConfig)}
    raw = ckpt["config"]
    unknown = sorted(set(raw) - names)
    if unknown:
        raise ArtifactError(f"{path}: checkpoint field 'config' has unknown key(s) {', '.join(unknown)}")
    return MaskRCNNConfig(**raw)


def load_model(path: str | Path, device: str = "cpu") -> tuple[ReachMaskRCNN, list[str], dict[str, Any]]:
    """(model in eval mode, class list, the raw checkpoint) from a checkpoint file."""
    ckpt = read_checkpoint(path, device)
    classes = list(ckpt["classes"])
    model = build_model(config_from(ckpt, path), len(classes))
    try:
        model.load_state_dict(ckpt["model"])
    except RuntimeError as exc:
        raise ArtifactError(f"{path}: checkpoint field 'model' does not fit its 'config' ({exc})") from exc
    return model.to(device).eval(), classes, ckpt


def check_classes(ckpt_path: str | Path, classes: list[str], data_path: str | Path, data_types: Iterable[str]) -> None:
    """Fail when the data holds object types the checkpoint was not trained on, naming both."""
    unknown = sorted(set(data_types) - set(classes[1:]))
    if unknown:
        raise MtrackError(
            f"{ckpt_path}: class list ({len(classes) - 1} types: {', '.join(classes[1:])}) does not match "
            f"{data_path}, which has types the checkpoint lacks: {', '.join(unknown)}"
        )
