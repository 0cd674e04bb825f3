"""The reachability RoI head inside torchvision's Mask R-CNN."""

from __future__ import annotations

import pytest
import torch

from stages.detect.model import MaskRCNNConfig, ReachRoIHeads, box_geometry, build_model
from tests.detect.conftest import SIZE, tiny_model

LOSSES = {"loss_classifier", "loss_box_reg", "loss_mask", "loss_reachable", "loss_objectness", "loss_rpn_box_reg"}


def _target(reach: list[int]) -> dict[str, torch.Tensor]:
    boxes = torch.tensor([[4.0, 6.0, 40.0, 50.0], [50.0, 40.0, 90.0, 90.0]])[: len(reach)]
    masks = torch.zeros((len(reach), SIZE, SIZE), dtype=torch.uint8)
    for k, (x0, y0, x1, y1) in enumerate(boxes.int().tolist()):
        masks[k, y0:y1, x0:x1] = 1
    return {"boxes": boxes, "labels": torch.tensor([1, 2])[: len(reach)], "masks": masks,
            "reachable": torch.tensor(reach, dtype=torch.float32)}


def test_training_returns_the_four_roi_losses_and_rpn_losses():
    torch.manual_seed(0)
    model = build_model(tiny_model(), 3).train()
    losses = model([torch.rand(3, SIZE, SIZE)], [_target([1, 0])])
    assert set(losses) == LOSSES
    total = sum(losses.values())
    total.backward()
    # The reachability loss reaches its own head and, through the shared RoI feature, the box head.
    assert model.roi_heads.reach_head.fc1.weight.grad.abs().sum() > 0
    assert isinstance(model.roi_heads, ReachRoIHeads)


def test_reachability_targets_come_from_the_matched_ground_truth():
    model = build_model(tiny_model(), 3).train()
    heads = model.roi_heads
    t = _target([1, 0])
    # Proposals exactly on the two objects (plus far-off noise) must carry their own truth.
    proposals = [torch.cat([t["boxes"], torch.tensor([[0.0, 80.0, 6.0, 95.0]])])]
    boxes, labels, target = heads._reach_samples(proposals, [t])
    got = {tuple(b.tolist()): (int(lab), float(r)) for b, lab, r in zip(boxes[0], labels[0], target[0], strict=True)}
    assert got[(4.0, 6.0, 40.0, 50.0)] == (1, 1.0)
    assert got[(50.0, 40.0, 90.0, 90.0)] == (2, 0.0)
    assert (0.0, 80.0, 6.0, 95.0) not in got  # a background proposal gets no reachability target


def test_missing_reachable_target_is_an_error():
    model = build_model(tiny_model(), 3).train()
    t = _target([1, 0])
    del t["reachable"]
    with pytest.raises(ValueError, match="reachable"):
        model([torch.rand(3, SIZE, SIZE)], [t])


def test_inference_adds_reachable_probability_and_features():
    torch.manual_seed(0)
    cfg = tiny_model()
    cfg.box_score_thresh = 0.0  # an untrained model: keep every box so the heads run
    model = build_model(cfg, 3).eval()
    with torch.no_grad():
        out = model([torch.rand(3, SIZE, SIZE), torch.rand(3, SIZE, SIZE)])
    assert len(out) == 2
    for o in out:
        n = len(o["boxes"])
        assert n > 0
        assert o["reachable"].shape == (n,) and ((o["reachable"] >= 0) & (o["reachable"] <= 1)).all()
        assert o["features"].shape == (n, cfg.representation_size)
        assert o["masks"].shape == (n, 1, SIZE, SIZE)  # no rescaling: masks at frame size


def test_reach_head_uses_the_detections_class():
    model = build_model(tiny_model(), 3).eval()
    head = model.roi_heads.reach_head
    feats, geom = torch.rand(2, 32), torch.rand(2, 6)
    a = head(feats, geom, torch.tensor([1, 1]))
    b = head(feats, geom, torch.tensor([2, 2]))
    assert not torch.allclose(a, b)


def test_box_geometry_is_relative_to_the_frame():
    g = box_geometry(torch.tensor([[0.0, 0.0, 150.0, 75.0]]), (300, 300))
    assert torch.allclose(g[0, :4], torch.tensor([0.0, 0.0, 0.5, 0.25]))
    assert torch.allclose(g[0, 4:], torch.log(torch.tensor([0.5, 0.25])))


def test_config_rejects_unknown_backbone():
    with pytest.raises(ValueError, match="backbone"):
        MaskRCNNConfig(backbone="vgg")


@pytest.mark.parametrize("backbone", ["resnet18", "mobilenet_v3"])
def test_other_backbones_build_and_run(backbone):
    cfg = tiny_model()
    cfg.backbone = backbone
    model = build_model(cfg, 3).train()
    losses = model([torch.rand(3, SIZE, SIZE)], [_target([1, 0])])
    assert set(losses) == LOSSES and all(torch.isfinite(v) for v in losses.values())


def test_anchor_scales_add_small_anchors_and_rpn_settings_reach_torchvision():
    cfg = tiny_model()
    cfg.anchor_scales = [0.5, 1.0]
    cfg.rpn_fg_iou_thresh, cfg.roi_sampling_ratio = 0.6, 1
    model = build_model(cfg, 3)
    # 2 scales x 3 aspect ratios per location; the smallest anchor is half the stride-4 level's size.
    assert model.rpn.head.cls_logits.out_channels == 6
    assert min(model.rpn.anchor_generator.sizes[0]) == cfg.anchor_sizes[0] * 0.5
    assert model.rpn.proposal_matcher.high_threshold == 0.6
    assert model.roi_heads.box_roi_pool.sampling_ratio == 1 and model.roi_heads.mask_roi_pool.sampling_ratio == 1
    losses = model.train()([torch.rand(3, SIZE, SIZE)], [_target([1, 0])])
    assert set(losses) == LOSSES and all(torch.isfinite(v) for v in losses.values())
    with pytest.raises(ValueError, match="anchor_scales"):
        MaskRCNNConfig(anchor_scales=[])


def test_bfloat16_runs_the_backbone_only_and_hands_the_heads_float32():
    from stages.detect.engine import backbone_precision

    torch.manual_seed(0)
    model = build_model(tiny_model(), 3).train()
    seen: dict[str, torch.dtype] = {}
    first_conv = next(m for m in model.backbone.body.modules() if isinstance(m, torch.nn.Conv2d))
    first_conv.register_forward_hook(lambda m, i, o: seen.__setitem__("conv", o.dtype))
    model.roi_heads.box_head.register_forward_hook(lambda m, i, o: seen.__setitem__("box_head", o.dtype))
    with backbone_precision(model, "bfloat16"):
        losses = model([torch.rand(3, SIZE, SIZE)], [_target([1, 0])])
        assert model.backbone.autocast_dtype == torch.bfloat16
    assert seen == {"conv": torch.bfloat16, "box_head": torch.float32}
    assert all(v.dtype == torch.float32 and torch.isfinite(v) for v in losses.values())
    sum(losses.values()).backward()
    assert first_conv.weight.grad.dtype == torch.float32 and first_conv.weight.grad.abs().sum() > 0
    # Outside the block the backbone is float32 again (inference and scoring run in float32).
    assert model.backbone.autocast_dtype is None
    model([torch.rand(3, SIZE, SIZE)], [_target([1, 0])])
    assert seen["conv"] == torch.float32


def _both_mask_branches(model, run):
    """``run(model)`` with the class-selective mask branch, then with torchvision's, from the same seed."""
    out = []
    for selective in (True, False):
        model.roi_heads.class_selective_masks = selective
        torch.manual_seed(7)
        out.append(run(model))
    model.roi_heads.class_selective_masks = True
    return out


def test_class_selective_masks_equal_torchvisions_full_mask_branch():
    torch.manual_seed(0)
    cfg = tiny_model()
    cfg.box_score_thresh = 0.0
    model = build_model(cfg, 5)
    images = [torch.rand(3, SIZE, SIZE), torch.rand(3, SIZE, SIZE)]
    model.train()
    targets = [_target([1, 0]), _target([0])]
    ours, theirs = _both_mask_branches(model, lambda m: m(images, targets))
    assert ours.keys() == theirs.keys() == LOSSES
    assert float(theirs["loss_mask"]) > 0
    for k in LOSSES:
        torch.testing.assert_close(ours[k], theirs[k], rtol=1e-5, atol=1e-6)
    model.eval()
    with torch.no_grad():
        ours, theirs = _both_mask_branches(model, lambda m: m(images))
    assert sum(len(o["boxes"]) for o in ours) > 0
    for a, b in zip(ours, theirs, strict=True):
        torch.testing.assert_close(a["boxes"], b["boxes"])
        torch.testing.assert_close(a["masks"], b["masks"], rtol=1e-5, atol=1e-6)


def test_class_mask_logits_pick_each_rois_own_class():
    model = build_model(tiny_model(), 5)
    heads = model.roi_heads
    feats = torch.rand(3, tiny_model().mask_layers[-1], 14, 14)
    labels = torch.tensor([4, 1, 4])
    full = heads.mask_predictor(feats)  # (3,5,28,28): every class
    torch.testing.assert_close(heads.class_mask_logits(feats, labels), full[torch.arange(3), labels], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("ratio", [1, 2])
def test_grid_roi_align_equals_torchvisions_multiscale_roi_align(ratio):
    from collections import OrderedDict

    from torchvision.ops import MultiScaleRoIAlign

    from stages.detect.model import GridRoIAlign

    torch.manual_seed(3)
    size = 512  # FPN levels are chosen by box size against 224 px: large frames reach all four
    feats = OrderedDict(
        (str(i), torch.randn(3, 4, size // 2 ** (i + 2), size // 2 ** (i + 2), requires_grad=True)) for i in range(4)
    )
    feats["pool"] = torch.randn(3, 4, 8, 8)  # not pooled from, as in the FPN
    boxes = []
    for n in (7, 0, 12):  # an image with no boxes too
        xy = torch.rand(n, 2) * size * 0.9
        wh = torch.rand(n, 2) ** 2 * size * 0.9 + 0.3  # tiny boxes and large ones (every FPN level)
        boxes.append(torch.cat([xy, (xy + wh).clamp(max=size)], 1))
    shapes = [(size, size)] * 3
    args = dict(featmap_names=["0", "1", "2", "3"], output_size=7, sampling_ratio=ratio)
    ours, theirs = GridRoIAlign(**args)(feats, boxes, shapes), MultiScaleRoIAlign(**args)(feats, boxes, shapes)
    assert ours.shape == theirs.shape == (19, 4, 7, 7)
    torch.testing.assert_close(ours, theirs, rtol=1e-4, atol=1e-4)
    weights = torch.randn_like(ours)
    levels = list(feats.values())[:4]
    g_ours = torch.autograd.grad((ours * weights).sum(), levels, allow_unused=True)  # a level no box maps to
    g_theirs = torch.autograd.grad((theirs * weights).sum(), levels, allow_unused=True)
    assert sum(g is not None for g in g_ours) >= 3
    for a, b, f in zip(g_ours, g_theirs, levels, strict=True):
        zero = torch.zeros_like(f)
        torch.testing.assert_close(zero if a is None else a, zero if b is None else b, rtol=1e-4, atol=1e-4)


def test_the_model_pools_with_grid_roi_align_for_a_fixed_sampling_ratio():
    from stages.detect.model import GridRoIAlign

    cfg = tiny_model()
    cfg.roi_sampling_ratio = 1
    heads = build_model(cfg, 3).roi_heads
    assert isinstance(heads.box_roi_pool, GridRoIAlign) and isinstance(heads.mask_roi_pool, GridRoIAlign)
    cfg.roi_sampling_ratio = 0  # adaptive: torchvision's own pooler
    assert not isinstance(build_model(cfg, 3).roi_heads.box_roi_pool, GridRoIAlign)


def test_grid_roi_align_leaves_gradient_free_pooling_to_torchvisions_kernel(monkeypatch):
    from collections import OrderedDict

    import stages.detect.model as model_module
    from stages.detect.model import GridRoIAlign

    calls = []
    real = model_module.grid_roi_align
    monkeypatch.setattr(model_module, "grid_roi_align", lambda *a, **k: calls.append(1) or real(*a, **k))
    feats = OrderedDict((str(i), torch.randn(1, 4, 64 // 2**i, 64 // 2**i)) for i in range(4))
    boxes, shapes = [torch.tensor([[2.0, 3.0, 30.0, 40.0]])], [(256, 256)]
    pool = GridRoIAlign(featmap_names=["0", "1", "2", "3"], output_size=7, sampling_ratio=1)
    with torch.no_grad():
        fast = pool(feats, boxes, shapes)
    assert calls == []
    slow = pool(feats, boxes, shapes)  # gradients enabled: the grid path, with its fast backward
    assert calls
    torch.testing.assert_close(fast, slow, rtol=1e-4, atol=1e-4)


def test_grid_roi_align_of_no_boxes_is_empty():
    from stages.detect.model import grid_roi_align

    out = grid_roi_align(torch.randn(2, 4, 10, 10), torch.zeros((0, 5)), (7, 7), 0.25, 1)
    assert out.shape == (0, 4, 7, 7)


@pytest.mark.parametrize("rect", [(10, 12, 7, 5), (3, 40, 4, 9), (51, 7, 12, 12), (20, 20, 31, 17)])
def test_paste_masks_inverts_the_mask_targets_of_small_objects(rect):
    # A mask target is roi_align(aligned=False) of the object's mask over its box; pasting that
    # target back at the box (moved +0.5, as the transform does) must give the object again.
    from torchvision.ops import roi_align

    from stages.detect.model import paste_masks

    x, y, w, h = rect
    gt = torch.zeros(64, 80)
    gt[y : y + h, x : x + w] = 1
    box = torch.tensor([[x, y, x + w, y + h]], dtype=torch.float32)  # pixel edges, as data.instances
    target = roi_align(gt[None, None], torch.cat([torch.zeros(1, 1), box], 1), (28, 28), 1.0)  # (1,1,28,28)
    pasted = paste_masks(target, box, (64, 80), box + 0.5)[0, 0] >= 0.5
    assert pasted.shape == (64, 80)
    assert torch.equal(pasted, gt.bool())


def test_the_transform_pastes_masks_at_frame_scale():
    from stages.detect.model import NativeSizeTransform, paste_masks

    t = NativeSizeTransform(300, 300, [0.0] * 3, [1.0] * 3).eval()
    masks = torch.rand(2, 1, 28, 28)
    boxes = torch.tensor([[10.0, 20.0, 50.0, 60.0], [100.0, 50.0, 107.0, 58.0]])
    # A 600-px frame was scaled to 300: boxes and masks go back to 600 px.
    out = t.postprocess([{"boxes": boxes.clone(), "masks": masks}], [(300, 300)], [(600, 600)])[0]
    assert torch.allclose(out["boxes"], boxes * 2)
    assert out["masks"].shape == (2, 1, 600, 600)
    assert torch.allclose(out["masks"], paste_masks(masks, boxes * 2, (600, 600), (boxes + 0.5) * 2))
    assert paste_masks(masks[:0], boxes[:0], (5, 6), boxes[:0]).shape == (0, 1, 5, 6)


def test_refine_averages_the_score_and_box_of_a_second_box_head_pass():
    torch.manual_seed(0)
    model = build_model(tiny_model(), 3).eval()
    heads = model.roi_heads
    image = torch.rand(3, SIZE, SIZE)
    batch, _ = model.transform([image])
    feats = model.backbone(batch.tensors)
    boxes = torch.tensor([[10.0, 20.0, 30.0, 40.0], [40.0, 40.0, 80.0, 60.0]])

    def refined() -> dict[str, torch.Tensor]:
        result = [{"boxes": boxes.clone(), "scores": torch.tensor([0.9, 0.5]), "labels": torch.tensor([1, 2])}]
        with torch.no_grad():
            heads._refine(feats, result, batch.image_sizes)
        return result[0]

    pred = heads.box_predictor
    with torch.no_grad():
        pred.cls_score.weight.zero_()
        pred.cls_score.bias.zero_()  # the second pass gives every class 1/3
        pred.bbox_pred.weight.zero_()
        pred.bbox_pred.bias.zero_()  # and regresses each box onto itself
    r = refined()
    assert torch.allclose(r["scores"], torch.tensor([(0.9 + 1 / 3) / 2, (0.5 + 1 / 3) / 2]))
    assert torch.allclose(r["boxes"], boxes)
    with torch.no_grad():
        pred.bbox_pred.bias.view(3, 4)[:, 0] = 10 * 0.2  # dx of a fifth of the width (box weights 10, 10, 5, 5)
    r = refined()
    widths = boxes[:, 2] - boxes[:, 0]
    assert torch.allclose(r["boxes"][:, 0], boxes[:, 0] + 0.1 * widths)  # half-way to the regressed box
    assert torch.allclose(r["boxes"][:, 2], boxes[:, 2] + 0.1 * widths)  # both edges move: the width is kept
    assert torch.allclose(r["boxes"][:, 1::2], boxes[:, 1::2])  # no dy, dh: rows stay


def test_refine_changes_the_scores_only_when_switched_on():
    torch.manual_seed(0)
    model = build_model(tiny_model(), 3).eval()
    model.roi_heads.score_thresh = 0.0
    image = [torch.rand(3, SIZE, SIZE)]
    with torch.no_grad():
        plain = model(image)[0]
        model.roi_heads.refine = True
        again = model(image)[0]
    assert len(plain["boxes"]) == len(again["boxes"]) > 0
    assert not torch.allclose(plain["scores"], again["scores"])
    assert again["masks"].shape == plain["masks"].shape


def test_upsample_2x2_equals_the_transposed_convolution():
    from stages.detect.model import upsample_2x2

    torch.manual_seed(0)
    deconv = torch.nn.ConvTranspose2d(6, 5, 2, 2)
    x = torch.randn(3, 6, 7, 9)
    torch.testing.assert_close(upsample_2x2(x, deconv), deconv(x), rtol=1e-5, atol=1e-5)
