"""Frames with ground-truth instances, and the torch Dataset that turns them into detection targets.

A frame source is anything with ``len()``, ``[i] -> FrameSample`` and ``object_types()``: the
render shards of ``mtrack world render`` (:class:`stages.detect.shards.ShardFrames`) or the
synthetic box world of the tests (:class:`stages.detect.synthetic.SyntheticFrames`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch import Tensor

from stages.detect.transforms import Target, to_tensor


@dataclass
class FrameSample:
    """One rendered frame and its ground truth: instance index -> object id, type, reachability."""

    key: str  # unique frame key, e.g. "<task>/<trial>/<t>"
    rgb: np.ndarray  # (H,W,3) uint8
    instance: np.ndarray  # (H,W) int32, index into object_ids, -1 = no object
    object_ids: list[str]
    object_types: list[str]
    reachable: list[bool]
    distance: list[float] | None = None


class FrameSource(Protocol):
    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> FrameSample: ...
    def object_types(self) -> set[str]: ...


@dataclass
class Instance:
    """One ground-truth object of a frame, as the detector sees it."""

    index: int  # index into FrameSample.object_ids
    label: str
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 (pixel edges, x1/y1 exclusive)
    mask: np.ndarray  # (H,W) bool
    reachable: bool


def instances(sample: FrameSample, min_pixels: int = 1) -> list[Instance]:
    """The frame's visible objects with at least ``min_pixels`` pixels, box from the mask."""
    out = []
    present = np.unique(sample.instance)
    for idx in present[present >= 0]:
        idx = int(idx)
        if idx >= len(sample.object_ids):
            raise ValueError(
                f"frame {sample.key}: instance index {idx} but only {len(sample.object_ids)} object ids"
            )
        mask = sample.instance == idx
        if int(mask.sum()) < min_pixels:
            continue
        ys, xs = np.nonzero(mask)
        box = (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))
        out.append(Instance(idx, sample.object_types[idx], box, mask, bool(sample.reachable[idx])))
    return out


def make_target(sample: FrameSample, class_index: dict[str, int], min_pixels: int) -> Target:
    """Torch target dict (boxes, labels, masks, reachable) of a frame's objects of known classes."""
    inst = [i for i in instances(sample, min_pixels) if i.label in class_index]
    h, w = sample.instance.shape
    if not inst:
        return {
            "boxes": torch.zeros((0, 4), dtype=torch.float32),
            "labels": torch.zeros((0,), dtype=torch.int64),
            "masks": torch.zeros((0, h, w), dtype=torch.uint8),
            "reachable": torch.zeros((0,), dtype=torch.float32),
        }
    return {
        "boxes": torch.tensor([i.box for i in inst], dtype=torch.float32),
        "labels": torch.tensor([class_index[i.label] for i in inst], dtype=torch.int64),
        "masks": torch.from_numpy(np.stack([i.mask for i in inst]).astype(np.uint8)),
        "reachable": torch.tensor([float(i.reachable) for i in inst], dtype=torch.float32),
    }


class DetectionDataset(torch.utils.data.Dataset):
    """(image (3,H,W) float, target) pairs from a frame source, for training and evaluation."""

    def __init__(
        self,
        source: FrameSource,
        classes: Sequence[str],
        min_pixels: int = 16,
        transforms: Callable[[Tensor, Target], tuple[Tensor, Target]] | None = None,
    ) -> None:
        self.source = source
        self.classes = list(classes)
        self.class_index = {c: i for i, c in enumerate(self.classes) if i > 0}
        self.min_pixels = min_pixels
        self.transforms = transforms

    def __len__(self) -> int:
        return len(self.source)

    def __getitem__(self, i: int) -> tuple[Tensor, Target]:
        sample = self.source[i]
        image = to_tensor(sample.rgb)
        target = make_target(sample, self.class_index, self.min_pixels)
        target["image_id"] = torch.tensor(i)
        if self.transforms is not None:
            image, target = self.transforms(image, target)
        return image, target


def collate(batch: list[tuple[Tensor, Target]]) -> tuple[list[Tensor], list[Target]]:
    """Detection batches are lists (frames may differ in object count)."""
    images, targets = zip(*batch, strict=True)
    return list(images), list(targets)


def class_list(types: set[str] | Sequence[str]) -> list[str]:
    """Background first, then the object types in sorted order (stable across runs)."""
    return ["__background__", *sorted(set(types))]


class EvenSubset:
    """Every k-th frame of a source so that at most ``n`` remain: a quick score that still spans all scenes."""

    def __init__(self, source: FrameSource, n: int) -> None:
        self.source = source
        total = len(source)
        self.indices = list(range(total)) if n <= 0 or n >= total else list(np.linspace(0, total - 1, n).astype(int))

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int) -> FrameSample:
        return self.source[self.indices[i]]

    def object_types(self) -> set[str]:
        return self.source.object_types()

    def frame_types(self, min_pixels: int = 1) -> list[set[str]]:
        if hasattr(self.source, "frame_types"):
            every = self.source.frame_types(min_pixels)
            return [every[i] for i in self.indices]
        return [{i.label for i in instances(self[k], min_pixels)} for k in range(len(self))]
