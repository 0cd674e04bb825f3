"""Flips and crops keep boxes, masks, labels and reachability consistent."""

from __future__ import annotations

import numpy as np
import torch

from stages.detect.data import class_list, make_target
from stages.detect.model import build_model
from stages.detect.synthetic import SyntheticFrames
from stages.detect.transforms import ColorJitter, RandomCrop, RandomHorizontalFlip, to_tensor
from tests.detect.conftest import tiny_model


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


def _square(x0, y0, x1, y1, size=64):
    m = torch.zeros((size, size), dtype=torch.uint8)
    m[y0:y1, x0:x1] = 1
    return m


def test_crop_recomputes_boxes_from_the_cropped_masks_and_drops_vanished_objects():
    image = torch.rand(3, 64, 64)
    masks = torch.stack([_square(0, 0, 10, 10), _square(20, 20, 40, 44), _square(60, 60, 64, 64)])
    target = {"boxes": torch.tensor([[0.0, 0, 10, 10], [20, 20, 40, 44], [60, 60, 64, 64]]),
              "labels": torch.tensor([1, 2, 3]), "masks": masks, "reachable": torch.tensor([1.0, 0.0, 1.0]),
              "image_id": torch.tensor(5)}
    crop = RandomCrop(48, min_pixels=16, generator=torch.Generator().manual_seed(0))
    seen = set()
    for _ in range(20):
        img, t = crop(image, target)
        assert img.shape == (3, 48, 48)
        # Find the window from the image itself, then check every kept object against it.
        (y0, x0), = [(y, x) for y in range(17) for x in range(17) if torch.equal(image[:, y:y + 48, x:x + 48], img)]
        seen.add((y0, x0))
        kept = [k for k in range(3) if int(masks[k, y0:y0 + 48, x0:x0 + 48].sum()) >= 16]
        assert t["labels"].tolist() == [k + 1 for k in kept]
        assert t["reachable"].tolist() == [target["reachable"][k].item() for k in kept]
        assert t["image_id"] == 5 and len(t["boxes"]) == len(t["masks"]) == len(kept)
        for box, mask in zip(t["boxes"], t["masks"], strict=True):
            ys, xs = np.nonzero(mask.numpy())
            assert box.tolist() == [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]
    assert len(seen) > 5  # the window moves


def test_crop_leaves_frames_no_larger_than_the_crop():
    image = torch.rand(3, 64, 64)
    t = {"boxes": torch.zeros((0, 4)), "masks": torch.zeros((0, 64, 64), dtype=torch.uint8),
         "labels": torch.zeros(0, dtype=torch.int64), "reachable": torch.zeros(0)}
    assert RandomCrop(64)(image, t)[0] is image
    img, out = RandomCrop(32)(image, t)
    assert img.shape == (3, 32, 32) and out["boxes"].shape == (0, 4) and out["masks"].shape == (0, 32, 32)


def test_model_never_enlarges_a_frame_but_still_shrinks_big_ones():
    model = build_model(tiny_model(), 3).eval()  # min_size = max_size = 96
    batch, _ = model.transform([torch.rand(3, 80, 80), torch.rand(3, 96, 96)])
    assert batch.image_sizes == [(80, 80), (96, 96)]
    batch, _ = model.transform([torch.rand(3, 192, 192)])
    assert batch.image_sizes == [(96, 96)]
