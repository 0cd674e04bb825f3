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
from torchvision.ops import masks_to_boxes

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


class RandomCrop:
    """A random ``size`` x ``size`` window of the frame at its own scale (frames no larger pass unchanged).

    Boxes are recomputed from the cropped masks, and objects left with fewer than
    ``min_pixels`` pixels are dropped, as they would be in a frame of that size. A 288-px crop of
    a 300-px frame needs no padding to the backbone's stride of 32 (300 pads to 320), so a step
    costs less, and the shifted window is itself an augmentation.
    """

    def __init__(self, size: int, min_pixels: int = 1, generator: torch.Generator | None = None) -> None:
        self.size = size
        self.min_pixels = max(1, min_pixels)
        self.generator = generator

    def __call__(self, image: Tensor, target: Target) -> tuple[Tensor, Target]:
        h, w = image.shape[-2:]
        if self.size <= 0 or (h <= self.size and w <= self.size):
            return image, target
        ch, cw = min(h, self.size), min(w, self.size)
        y0 = int(torch.randint(0, h - ch + 1, (1,), generator=self.generator))
        x0 = int(torch.randint(0, w - cw + 1, (1,), generator=self.generator))
        image = image[:, y0 : y0 + ch, x0 : x0 + cw]
        masks = target["masks"][:, y0 : y0 + ch, x0 : x0 + cw]
        keep = masks.flatten(1).sum(1) >= self.min_pixels
        masks = masks[keep]
        # masks_to_boxes gives inclusive maxima; make_target's boxes are pixel edges (x1/y1 exclusive).
        boxes = masks_to_boxes(masks) + torch.tensor([0.0, 0.0, 1.0, 1.0])  # (N,4)
        out = {k: (v[keep] if k in ("labels", "reachable") else v) for k, v in target.items()}
        out["masks"], out["boxes"] = masks.contiguous(), boxes
        return image.contiguous(), out


def train_transforms(
    flip: float, jitter: float, generator: torch.Generator | None = None, crop: int = 0, min_pixels: int = 1
) -> Compose:
    """The training augmentation: a random crop (``crop`` > 0), horizontal flip and brightness/contrast jitter."""
    steps: list = [RandomCrop(crop, min_pixels, generator)] if crop > 0 else []
    return Compose([*steps, RandomHorizontalFlip(flip, generator), ColorJitter(jitter, generator)])
