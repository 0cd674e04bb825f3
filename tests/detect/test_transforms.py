"""Flips keep boxes, masks and reachability consistent."""

from __future__ import annotations

import numpy as np
import torch

from stages.detect.data import class_list, make_target
from stages.detect.synthetic import SyntheticFrames
from stages.detect.transforms import ColorJitter, RandomHorizontalFlip, to_tensor


def test_flip_moves_boxes_with_masks():
    src = SyntheticFrames(3, seed=4, size=64)
    classes = class_list(src.object_types())
    for i in range(3):
        s = src[i]
        target = make_target(s, {c: k for k, c in enumerate(classes) if k}, 1)
        image = to_tensor(s.rgb)
        fimg, ft = RandomHorizontalFlip(p=1.0)(image, target)
        assert torch.equal(fimg, image.flip(-1))
        for box, mask in zip(ft["boxes"], ft["masks"], strict=True):
            ys, xs = np.nonzero(mask.numpy())
            assert box.tolist() == [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]
        assert torch.equal(ft["reachable"], target["reachable"])
        assert torch.equal(ft["labels"], target["labels"])


def test_flip_with_p0_is_identity_and_jitter_keeps_range():
    s = SyntheticFrames(1, seed=0, size=64)[0]
    image = to_tensor(s.rgb)
    t = {"boxes": torch.zeros((0, 4)), "masks": torch.zeros((0, 64, 64), dtype=torch.uint8)}
    assert RandomHorizontalFlip(p=0.0)(image, t)[0] is image
    j, _ = ColorJitter(0.5, torch.Generator().manual_seed(1))(image.clone(), t)
    assert j.min() >= 0 and j.max() <= 1 and not torch.equal(j, image)
