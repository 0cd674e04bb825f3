"""Training-time transforms on (image, target) pairs, as in torchvision's detection references.

An image is a (3,H,W) float tensor in [0,1]; a target holds ``boxes`` (N,4 xyxy float),
``labels`` (N int64), ``masks`` (N,H,W uint8) and ``reachable`` (N float 0/1). Every transform
keeps the four consistent (a flip moves boxes and masks together; reachability never changes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import Tensor

Target = dict[str, Tensor]


class Compose:
    """Apply transforms in order."""

    def __init__(self, transforms: Sequence[Callable[[Tensor, Target], tuple[Tensor, Target]]]) -> None:
        self.transforms = list(transforms)

    def __call__(self, image: Tensor, target: Target) -> tuple[Tensor, Target]:
        for t in self.transforms:
            image, target = t(image, target)
        return image, target


def to_tensor(rgb: np.ndarray) -> Tensor:
    """(H,W,3) uint8 -> (3,H,W) float32 in [0,1]."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an (H,W,3) RGB frame, got shape {rgb.shape}")
    return torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).float().div_(255.0)


class RandomHorizontalFlip:
    """Mirror the frame left-right with probability ``p`` (a mirrored kitchen is still a kitchen)."""

    def __init__(self, p: float = 0.5, generator: torch.Generator | None = None) -> None:
        self.p = p
        self.generator = generator

    def __call__(self, image: Tensor, target: Target) -> tuple[Tensor, Target]:
        if torch.rand(1, generator=self.generator).item() >= self.p:
            return image, target
        w = image.shape[-1]
        image = image.flip(-1)
        target = dict(target)
        boxes = target["boxes"].clone()
        boxes[:, [0, 2]] = w - target["boxes"][:, [2, 0]]
        target["boxes"] = boxes
        target["masks"] = target["masks"].flip(-1)
        return image, target


class ColorJitter:
    """Scale brightness and contrast by random factors in [1-s, 1+s]: lighting varies between rooms."""

    def __init__(self, strength: float = 0.2, generator: torch.Generator | None = None) -> None:
        self.strength = strength
        self.generator = generator

    def __call__(self, image: Tensor, target: Target) -> tuple[Tensor, Target]:
        if self.strength <= 0:
            return image, target
        b, c = (1.0 + (torch.rand(2, generator=self.generator) * 2 - 1) * self.strength).tolist()
        mean = image.mean()
        image = ((image - mean) * c + mean) * b
        return image.clamp_(0.0, 1.0), target


def train_transforms(flip: float, jitter: float, generator: torch.Generator | None = None) -> Compose:
    """The training augmentation: horizontal flip and brightness/contrast jitter."""
    return Compose([RandomHorizontalFlip(flip, generator), ColorJitter(jitter, generator)])
