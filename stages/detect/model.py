"""Mask R-CNN with a fourth RoI head that predicts whether each detected object is within reach.

torchvision's MaskRCNN supplies the RPN and the box and mask heads; :class:`ReachRoIHeads` extends
its RoIHeads with a reachability branch (paper supplementary S.4): a small MLP on the box head's
RoI feature plus the box's place and size in the frame (RoIAlign normalises scale away, and
apparent size is most of what tells near from far), with one logit per class as the mask head
has one mask per class. Training adds ``loss_reachable`` (binary cross-entropy on positive
proposals, targets from the matched ground truth), so the total loss is
classification + box regression + mask + reachability (+ the RPN's two terms).

Masks go back into the frame by :func:`paste_masks`, at their exact float boxes rather than
torchvision's whole-pixel ones, which raises mask AP (docs/history.md).

Backbones are built with weights=None (trained from scratch, no downloads) and trainable
BatchNorm, since frozen BatchNorm with untrained statistics would be the identity.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.models import mobilenet_v3_large, resnet18, resnet50
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import BackboneWithFPN
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.models.detection.roi_heads import RoIHeads, project_masks_on_boxes
from torchvision.models.detection.transform import GeneralizedRCNNTransform, resize_boxes
from torchvision.models.resnet import BasicBlock
from torchvision.ops import MultiScaleRoIAlign
from torchvision.ops import boxes as box_ops
from torchvision.ops.feature_pyramid_network import LastLevelMaxPool
from torchvision.ops.poolers import _setup_scales  # torchvision's own FPN level scales (pinned 0.29)

BACKBONES = ("small_resnet", "resnet18", "resnet50", "mobilenet_v3")


@dataclass
class MaskRCNNConfig:
    """Architecture and RoI sampling of the detector; the defaults are the fast CPU model."""

    # "resnet50" is the paper's ResNet-50-FPN; "small_resnet" is a reduced-width ResNet for CPUs.
    backbone: str = "small_resnet"
    small_widths: list[int] = field(default_factory=lambda: [24, 48, 96, 160])  # small_resnet stages
    small_blocks: list[int] = field(default_factory=lambda: [1, 1, 2, 1])  # BasicBlocks per stage
    fpn_channels: int = 64
    # Input size: min_size = max_size = the frame size means torchvision never rescales a frame.
    min_size: int = 300
    max_size: int = 300
    anchor_sizes: list[int] = field(default_factory=lambda: [16, 32, 64, 128, 256])  # one per FPN level
    # Each level's anchors are its size times each scale (RetinaNet's octave scales): [0.5, 1.0]
    # adds 8-px anchors on the stride-4 level, so small objects get more than one positive anchor.
    anchor_scales: list[float] = field(default_factory=lambda: [1.0])
    aspect_ratios: list[float] = field(default_factory=lambda: [0.5, 1.0, 2.0])
    rpn_fg_iou_thresh: float = 0.7  # anchor IoU that makes an RPN positive (torchvision: 0.7)
    rpn_bg_iou_thresh: float = 0.3
    rpn_pre_nms_top_n_train: int = 600
    rpn_post_nms_top_n_train: int = 300
    rpn_pre_nms_top_n_test: int = 300
    rpn_post_nms_top_n_test: int = 100
    rpn_batch_size_per_image: int = 128
    box_batch_size_per_image: int = 128
    box_detections_per_img: int = 50
    box_score_thresh: float = 0.05
    box_nms_thresh: float = 0.5
    # RoIAlign samples per bin edge (torchvision: 2); 1 quarters RoIAlign's cost, whose CPU
    # backward pass is a large share of a training step at 2.
    roi_sampling_ratio: int = 2
    representation_size: int = 256  # box head MLP width (torchvision: 1024)
    mask_layers: list[int] = field(default_factory=lambda: [64, 64])  # torchvision: 4 x 256
    mask_dim_reduced: int = 64
    reach_hidden: int = 128
    reach_samples_per_image: int = 64  # positive proposals per image for the reachability loss
    reach_loss_weight: float = 1.0

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone is {self.backbone!r}, expected one of {', '.join(BACKBONES)}")
        if len(self.small_widths) != 4 or len(self.small_blocks) != 4:
            raise ValueError("small_widths and small_blocks need 4 entries (one per ResNet stage)")
        if len(self.anchor_sizes) != 5:
            raise ValueError("anchor_sizes needs 5 entries (4 FPN levels + the max-pool level)")
        if not self.anchor_scales or min(self.anchor_scales) <= 0:
            raise ValueError("anchor_scales needs at least one positive scale")


# ---------------------------------------------------------------------------------------------
# Backbones (small to large)


class SmallResNet(nn.Module):
    """A ResNet-18-style body with configurable widths: stem /4, then four stages at /4 /8 /16 /32."""

    def __init__(self, widths: list[int], blocks: list[int]) -> None:
        super().__init__()
        w0 = widths[0]
        self.stem = nn.Sequential(  # (B,3,H,W) -> (B,w0,H/4,W/4)
            nn.Conv2d(3, w0, 3, stride=2, padding=1, bias=False),
            nn.BatchNorm2d(w0),
            nn.ReLU(inplace=True),
            nn.Conv2d(w0, w0, 3, stride=2, padding=1, bias=False),
            nn.BatchNorm2d(w0),
            nn.ReLU(inplace=True),
        )
        in_ch = w0
        for i, (width, n) in enumerate(zip(widths, blocks, strict=True)):
            stride = 1 if i == 0 else 2
            self.add_module(f"layer{i + 1}", self._stage(in_ch, width, n, stride))
            in_ch = width

    @staticmethod
    def _stage(in_ch: int, out_ch: int, n: int, stride: int) -> nn.Sequential:
        down = None
        if stride != 1 or in_ch != out_ch:
            down = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride=stride, bias=False), nn.BatchNorm2d(out_ch))
        layers = [BasicBlock(in_ch, out_ch, stride=stride, downsample=down)]
        layers += [BasicBlock(out_ch, out_ch) for _ in range(n - 1)]
        return nn.Sequential(*layers)

    def forward(self, x: Tensor) -> Tensor:  # only used through IntermediateLayerGetter
        x = self.stem(x)
        for i in range(1, 5):
            x = getattr(self, f"layer{i}")(x)
        return x


def _resnet_body(name: str) -> nn.Module:
    net = {"resnet18": resnet18, "resnet50": resnet50}[name](weights=None, norm_layer=nn.BatchNorm2d)
    # IntermediateLayerGetter keeps children up to the last returned layer; drop the classifier.
    return nn.Sequential(
        OrderedDict(
            (k, getattr(net, k)) for k in ("conv1", "bn1", "relu", "maxpool", "layer1", "layer2", "layer3", "layer4")
        )
    )


def _mobilenet_body() -> tuple[nn.Module, dict[str, str]]:
    feats = mobilenet_v3_large(weights=None).features
    # Stages ending at strides 4, 8, 16, 32 (the last conv before each downsampling).
    picks = [i for i, m in enumerate(feats) if getattr(m, "_is_cn", False)]  # blocks that stride
    ends = [i - 1 for i in picks[1:]] + [len(feats) - 1]
    return feats, {str(i): str(k) for k, i in enumerate(ends[-4:])}


# Training precisions (detect.train.precision) and the backbone's autocast dtype for each.
PRECISION_DTYPES: dict[str, torch.dtype | None] = {"float32": None, "bfloat16": torch.bfloat16}


class MixedPrecisionFPN(BackboneWithFPN):
    """BackboneWithFPN that can run its convolutions under autocast (``autocast_dtype``).

    The feature maps come back as float32, so the RPN's box decoding and the RoI heads keep full
    precision (box coordinates in bfloat16 would move by up to 2 px, a lot for a small object);
    the body and FPN are where the time goes. None (the default) is plain float32.
    """

    autocast_dtype: torch.dtype | None = None

    def forward(self, x: Tensor) -> dict[str, Tensor]:
        if self.autocast_dtype is None:
            return super().forward(x)
        with torch.autocast(device_type=x.device.type, dtype=self.autocast_dtype):
            out = super().forward(x)
        return OrderedDict((k, v.float()) for k, v in out.items())


def build_backbone(cfg: MaskRCNNConfig) -> MixedPrecisionFPN:
    """The configured body with a 4-level FPN (+ max-pool level): feature maps "0".."3", "pool"."""
    if cfg.backbone == "small_resnet":
        body: nn.Module = SmallResNet(cfg.small_widths, cfg.small_blocks)
        return_layers = {f"layer{i}": str(i - 1) for i in range(1, 5)}
    elif cfg.backbone in ("resnet18", "resnet50"):
        body = _resnet_body(cfg.backbone)
        return_layers = {f"layer{i}": str(i - 1) for i in range(1, 5)}
    else:
        body, return_layers = _mobilenet_body()
    in_channels = _probe_channels(body, return_layers)
    return MixedPrecisionFPN(body, return_layers, in_channels, cfg.fpn_channels, extra_blocks=LastLevelMaxPool())


def _probe_channels(body: nn.Module, return_layers: dict[str, str]) -> list[int]:
    """Channel count of each returned layer, found by one tiny forward pass (no table to drift)."""
    from torchvision.models._utils import IntermediateLayerGetter

    getter = IntermediateLayerGetter(body, return_layers=dict(return_layers))
    was_training = body.training
    body.eval()
    with torch.no_grad():
        out = getter(torch.zeros(1, 3, 64, 64))
    body.train(was_training)
    return [t.shape[1] for t in out.values()]


# ---------------------------------------------------------------------------------------------
# RoIAlign by bilinear grid sampling


def grid_roi_align(feat: Tensor, rois: Tensor, output_size: tuple[int, int], scale: float, sampling_ratio: int) -> Tensor:
    """torchvision's ``roi_align(aligned=False)`` with a fixed ``sampling_ratio`` >= 1, as one ``grid_sample``.

    feat (B,C,H,W), rois (K,5) [image index, x0, y0, x1, y1] -> (K,C,oh,ow). Each bin averages
    sampling_ratio^2 bilinear samples at the same points as torchvision's kernel (borders clamp
    as it does). Why: torchvision's CPU backward is a serial scalar loop and a sizeable share of a
    training step here; grid_sample's is vectorised and parallel over images, and faster.
    """
    b_, c_, h_, w_ = feat.shape
    oh, ow = output_size
    k, s = len(rois), sampling_ratio
    if k == 0:
        return feat.new_zeros((0, c_, oh, ow))
    with torch.no_grad():  # sample positions: boxes get no gradient, as in torchvision
        r = rois.detach().to(feat.dtype)
        img = r[:, 0].long()
        x0, y0 = r[:, 1] * scale, r[:, 2] * scale
        w = (r[:, 3] * scale - x0).clamp(min=1.0)  # torchvision's minimum RoI size of one cell
        h = (r[:, 4] * scale - y0).clamp(min=1.0)
        fx = (torch.arange(ow * s, dtype=feat.dtype, device=feat.device) + 0.5) / (ow * s)
        fy = (torch.arange(oh * s, dtype=feat.dtype, device=feat.device) + 0.5) / (oh * s)
        xs = x0[:, None] + fx[None] * w[:, None]  # (K, ow*s) feature-map coordinates
        ys = y0[:, None] + fy[None] * h[:, None]  # (K, oh*s)
        # torchvision reads 0 for samples more than a cell outside the map.
        inside = ((ys >= -1) & (ys <= h_))[:, :, None] & ((xs >= -1) & (xs <= w_))[:, None, :]
        gx = xs * (2.0 / max(w_ - 1, 1)) - 1  # align_corners=True: cell i's centre at -1 + 2i/(W-1)
        gy = ys * (2.0 / max(h_ - 1, 1)) - 1
        grid = torch.stack([gx[:, None, :].expand(k, oh * s, ow * s), gy[:, :, None].expand(k, oh * s, ow * s)], -1)
        # One grid per image, padded to the largest RoI count, so grid_sample runs the batch at once.
        counts = torch.bincount(img, minlength=b_)
        kmax = int(counts.max())
        order = torch.argsort(img, stable=True)
        slot = torch.empty_like(img)
        slot[order] = torch.arange(k, device=img.device) - (torch.cumsum(counts, 0) - counts)[img[order]]
        padded = grid.new_zeros((b_, kmax, oh * s, ow * s, 2))
        padded[img, slot] = grid
    out = F.grid_sample(
        feat, padded.view(b_, kmax * oh * s, ow * s, 2), mode="bilinear", padding_mode="border", align_corners=True
    )  # (B,C,kmax*oh*s,ow*s)
    out = out.view(b_, c_, kmax, oh * s, ow * s).permute(0, 2, 1, 3, 4)[img, slot]  # (K,C,oh*s,ow*s)
    out = out * inside[:, None].to(out.dtype)
    return F.avg_pool2d(out, s) if s > 1 else out


class GridRoIAlign(MultiScaleRoIAlign):
    """torchvision's MultiScaleRoIAlign (same FPN level per box) with :func:`grid_roi_align` per level.

    Only where gradients flow: without them torchvision's own kernel computes the same values
    faster; its backward is the slow part.
    """

    def forward(self, x: dict[str, Tensor], boxes: list[Tensor], image_shapes: list[tuple[int, int]]) -> Tensor:
        if not torch.is_grad_enabled():
            return super().forward(x, boxes, image_shapes)
        feats = [v for k, v in x.items() if k in self.featmap_names]
        if self.scales is None or self.map_levels is None:
            self.scales, self.map_levels = _setup_scales(feats, image_shapes, self.canonical_scale, self.canonical_level)
        rois = torch.cat(
            [torch.cat([torch.full_like(b[:, :1], i), b], dim=1) for i, b in enumerate(boxes)]
        )  # (K,5)
        levels = self.map_levels(boxes)
        size = tuple(self.output_size)
        result = feats[0].new_zeros((len(rois), feats[0].shape[1], *size))
        for level, (feat, scale) in enumerate(zip(feats, self.scales, strict=True)):
            idx = torch.where(levels == level)[0]
            if len(idx):
                result[idx] = grid_roi_align(feat, rois[idx], size, scale, self.sampling_ratio).to(result.dtype)
        return result


def roi_pool(levels: list[str], output_size: int, sampling_ratio: int) -> MultiScaleRoIAlign:
    """The RoI pooler: :class:`GridRoIAlign` for a fixed sampling ratio, torchvision's for adaptive (<= 0)."""
    cls = GridRoIAlign if sampling_ratio >= 1 else MultiScaleRoIAlign
    return cls(featmap_names=levels, output_size=output_size, sampling_ratio=sampling_ratio)


# ---------------------------------------------------------------------------------------------
# The reachability head


def box_geometry(boxes: Tensor, image_size: tuple[int, int]) -> Tensor:
    """(N,4) xyxy boxes -> (N,6) [x0, y0, x1, y1 (fractions of the frame), log w, log h (fractions)]."""
    h, w = image_size
    scale = boxes.new_tensor([w, h, w, h])
    rel = boxes / scale
    wh = (rel[:, 2:] - rel[:, :2]).clamp(min=1e-3)
    return torch.cat([rel, wh.log()], dim=1)


class ReachabilityHead(nn.Module):
    """MLP on [RoI feature, box geometry] -> one reachability logit per class."""

    def __init__(self, in_features: int, hidden: int, num_classes: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(in_features + 6, hidden)
        self.fc2 = nn.Linear(hidden, num_classes)

    def forward(self, roi_features: Tensor, geometry: Tensor, labels: Tensor) -> Tensor:
        # roi_features (N,R), geometry (N,6), labels (N,) -> logits (N,)
        x = F.relu(self.fc1(torch.cat([roi_features, geometry], dim=1)))
        logits = self.fc2(x)  # (N, num_classes)
        return logits.gather(1, labels.view(-1, 1)).squeeze(1)


def upsample_2x2(x: Tensor, deconv: nn.ConvTranspose2d) -> Tensor:
    """``deconv(x)`` for a 2x2, stride-2 transposed convolution, as one matrix product.

    (N,C,H,W) -> (N,O,2H,2W). Each input cell writes its own 2x2 output block, so the layer is a
    per-cell linear map, which runs faster on CPU than oneDNN's transposed convolution.
    """
    n, c, h, w = x.shape
    o = deconv.out_channels
    y = x.permute(0, 2, 3, 1).reshape(-1, c) @ deconv.weight.reshape(c, o * 4)  # (N*H*W, O*2*2)
    y = y.view(n, h, w, o, 2, 2).permute(0, 3, 1, 4, 2, 5).reshape(n, o, 2 * h, 2 * w)
    return y + deconv.bias[None, :, None, None]


class ReachRoIHeads(RoIHeads):
    """torchvision's box and mask RoI heads plus the reachability head.

    Inference adds ``reachable`` (probability, (N,)) and ``features`` (the box head's RoI
    feature of each final box, (N, representation_size)) to every result dict. Training adds
    ``loss_reachable``: positive proposals (IoU >= fg threshold, ground-truth boxes included)
    are sampled on their own, so the box and mask losses run exactly as in torchvision.

    Masks are class-selective: torchvision computes every class's 28x28 mask logits and then
    keeps the one of each RoI's class; here only that class's row of the last 1x1 convolution
    is applied (same weights, same values), which saves computing the other ~95 classes' masks in a
    CPU training step. ``class_selective_masks = False`` runs torchvision's branch.
    """

    class_selective_masks = True
    # Inference only: run the box head once more on each final box, then average the two class
    # probabilities and the box with its regressed box (iterative box regression). Off by default,
    # as in torchvision; the predictor switches it on (params.yaml detect.refine).
    refine = False

    def __init__(self, reach_head: ReachabilityHead, reach_samples: int, reach_weight: float, **kwargs) -> None:
        super().__init__(**kwargs)
        self.reach_head = reach_head
        self.reach_samples = reach_samples
        self.reach_weight = reach_weight

    def roi_features(self, features: dict[str, Tensor], boxes: list[Tensor], image_shapes) -> Tensor:
        """Box head features of given boxes: (sum N_i, representation_size)."""
        return self.box_head(self.box_roi_pool(features, boxes, image_shapes))

    def _geometry(self, boxes: list[Tensor], image_shapes) -> Tensor:
        return torch.cat([box_geometry(b, s) for b, s in zip(boxes, image_shapes, strict=True)])

    def has_mask(self) -> bool:
        # False hides the mask branch from RoIHeads.forward while the class-selective one runs instead.
        return not self.class_selective_masks and super().has_mask()

    def select_training_samples(self, proposals, targets):
        # The sampled proposals, matches and labels, kept for the class-selective mask branch.
        self._samples = super().select_training_samples(proposals, targets)
        return self._samples

    def class_mask_logits(self, mask_features: Tensor, labels: Tensor) -> Tensor:
        """(N,L,14,14) mask-head features, (N,) classes -> (N,28,28) logits of each RoI's own class."""
        pred = self.mask_predictor
        up = pred.conv5_mask if torch.is_grad_enabled() else lambda f: upsample_2x2(f, pred.conv5_mask)
        x = F.relu(up(mask_features))  # (N,D,28,28)
        weight = pred.mask_fcn_logits.weight[labels, :, 0, 0]  # (N,D): the 1x1 conv's rows of those classes
        return torch.einsum("ndhw,nd->nhw", x, weight) + pred.mask_fcn_logits.bias[labels][:, None, None]

    def _masks(self, features, image_shapes, result, targets) -> dict[str, Tensor]:
        """The mask branch of RoIHeads.forward, on each RoI's class only; the loss when training."""
        if self.training:
            proposals, matched_idxs, labels, _ = self._samples
            self._samples = None
            pos = [torch.where(lab > 0)[0] for lab in labels]  # masks train on positive proposals only
            boxes = [p[i] for p, i in zip(proposals, pos, strict=True)]
            matched = [m[i] for m, i in zip(matched_idxs, pos, strict=True)]
            classes = torch.cat([lab[i] for lab, i in zip(labels, pos, strict=True)])
        else:
            boxes = [r["boxes"] for r in result]
            classes = torch.cat([r["labels"] for r in result])
        feats = self.mask_head(self.mask_roi_pool(features, boxes, image_shapes))  # (N,L,14,14)
        logits = self.class_mask_logits(feats, classes)  # (N,28,28)
        if not self.training:
            for r, prob in zip(result, logits.sigmoid()[:, None].split([len(b) for b in boxes]), strict=True):
                r["masks"] = prob  # (n_i,1,28,28), as torchvision's maskrcnn_inference
            return {}
        size = logits.shape[-1]
        mask_targets = [
            project_masks_on_boxes(t["masks"], b, m, size) for t, b, m in zip(targets, boxes, matched, strict=True)
        ]
        mask_targets = torch.cat(mask_targets)  # (N,28,28)
        if mask_targets.numel() == 0:
            return {"loss_mask": logits.sum() * 0}
        return {"loss_mask": F.binary_cross_entropy_with_logits(logits, mask_targets)}

    def forward(self, features, proposals, image_shapes, targets=None):
        if self.training and targets is not None:
            for t in targets:
                if "reachable" not in t:
                    raise ValueError("every training target needs a 'reachable' tensor (one 0/1 per box)")
        # Sample the reachability proposals before the parent mutates nothing of ours.
        reach_batch = self._reach_samples(proposals, targets) if self.training else None
        result, losses = super().forward(features, proposals, image_shapes, targets)
        if self.refine and not self.training:
            self._refine(features, result, image_shapes)
        if self.class_selective_masks:
            losses.update(self._masks(features, image_shapes, result, targets))
        if self.training:
            boxes, labels, target = reach_batch
            n = sum(len(b) for b in boxes)
            if n == 0:
                losses["loss_reachable"] = sum(p.sum() for p in self.reach_head.parameters()) * 0.0
                return result, losses
            feats = self.roi_features(features, boxes, image_shapes)
            logits = self.reach_head(feats, self._geometry(boxes, image_shapes), torch.cat(labels))
            loss = F.binary_cross_entropy_with_logits(logits, torch.cat(target))
            losses["loss_reachable"] = loss * self.reach_weight
            return result, losses
        boxes = [r["boxes"] for r in result]
        if sum(len(b) for b in boxes) == 0:
            for r in result:
                r["reachable"] = r["boxes"].new_zeros((0,))
                r["features"] = r["boxes"].new_zeros((0, self.reach_head.fc1.in_features - 6))
            return result, losses
        feats = self.roi_features(features, boxes, image_shapes)
        probs = torch.sigmoid(
            self.reach_head(feats, self._geometry(boxes, image_shapes), torch.cat([r["labels"] for r in result]))
        )
        counts = [len(b) for b in boxes]
        for r, p, f in zip(result, probs.split(counts), feats.split(counts), strict=True):
            r["reachable"] = p
            r["features"] = f
        return result, losses

    def _refine(self, features, result, image_shapes) -> None:
        """The second box-head pass on the final boxes (see ``refine``); masks and reachability follow the new boxes."""
        boxes = [r["boxes"] for r in result]
        if sum(len(b) for b in boxes) == 0:
            return
        logits, regression = self.box_predictor(self.roi_features(features, boxes, image_shapes))
        labels = torch.cat([r["labels"] for r in result])
        rows = torch.arange(len(labels), device=labels.device)
        again = torch.softmax(logits, -1)[rows, labels]  # (N,) the class's probability on the final box
        regressed = self.box_coder.decode(regression, boxes)[rows, labels]  # (N,4)
        counts = [len(b) for b in boxes]
        for r, s, b, size in zip(result, again.split(counts), regressed.split(counts), image_shapes, strict=True):
            r["scores"] = (r["scores"] + s) / 2
            r["boxes"] = (r["boxes"] + box_ops.clip_boxes_to_image(b, size)) / 2

    def _reach_samples(self, proposals: list[Tensor], targets) -> tuple[list[Tensor], list[Tensor], list[Tensor]]:
        """Positive proposals per image with their matched labels and reachability targets."""
        gt_boxes = [t["boxes"].to(proposals[0].dtype) for t in targets]
        props = self.add_gt_proposals([p.detach() for p in proposals], gt_boxes)
        matched, labels = self.assign_targets_to_proposals(props, gt_boxes, [t["labels"] for t in targets])
        out_boxes, out_labels, out_target = [], [], []
        for p, m, lab, t in zip(props, matched, labels, targets, strict=True):
            pos = torch.where(lab > 0)[0]
            if len(pos) > self.reach_samples:
                pos = pos[torch.randperm(len(pos), device=pos.device)[: self.reach_samples]]
            out_boxes.append(p[pos])
            out_labels.append(lab[pos])
            out_target.append(t["reachable"][m[pos]].to(p.dtype))
        return out_boxes, out_labels, out_target


# ---------------------------------------------------------------------------------------------
# The whole detector


class NativeSizeTransform(GeneralizedRCNNTransform):
    """torchvision's normalise-resize-batch transform that never enlarges a frame.

    A frame no larger than ``max_size`` keeps its size, so training crops of a frame stay at the
    frame's scale (torchvision would scale a 288-px crop up to ``min_size``); larger frames are
    scaled down exactly as torchvision does.
    """

    def resize(self, image: Tensor, target=None):
        if max(image.shape[-2:]) <= self.max_size:
            return image, target
        return super().resize(image, target)

    def postprocess(self, result, image_shapes, original_image_sizes):
        """Boxes back to frame pixels, and masks pasted at their exact boxes by :func:`paste_masks`."""
        if self.training:
            return result
        for pred, size, frame_size in zip(result, image_shapes, original_image_sizes, strict=True):
            boxes = pred["boxes"]
            pred["boxes"] = resize_boxes(boxes, size, frame_size)
            if "masks" in pred:
                # Mask targets come from roi_align(aligned=False), which samples its cells half a
                # pixel right of and below the box: the mask's own frame is the box moved by +0.5.
                mask_boxes = resize_boxes(boxes + 0.5, size, frame_size)
                pred["masks"] = paste_masks(pred["masks"], pred["boxes"], frame_size, mask_boxes)
        return result


def paste_masks(masks: Tensor, boxes: Tensor, size: tuple[int, int], mask_boxes: Tensor) -> Tensor:
    """(N,1,M,M) mask probabilities -> (N,1,H,W): each mask sampled at the pixel centres inside its box.

    ``boxes`` (N,4) are the detections' float boxes; ``mask_boxes`` (N,4) the frames their masks
    span. torchvision's paste rounds each box to whole pixels and adds one to its
    width, which makes an 8-px object's mask a quarter too wide, and small objects are where the
    mask AP is lost. Samples past the mask's edge take its border cell, not zero padding: a pixel
    centre on the edge would otherwise get half its cell's probability.
    """
    h, w = size
    out = masks.new_zeros((len(boxes), 1, h, w))
    # One small grid per box over just the pixels whose centres lie inside it (centre j + 0.5 in
    # [x0, x1]): a frame-sized grid per detection would cost more than torchvision's pasting.
    pairs = zip(boxes.tolist(), mask_boxes.tolist(), strict=True)
    for i, ((bx0, by0, bx1, by1), (fx0, fy0, fx1, fy1)) in enumerate(pairs):
        xa, xb = max(math.ceil(bx0 - 0.5), 0), min(math.floor(bx1 - 0.5) + 1, w)
        ya, yb = max(math.ceil(by0 - 0.5), 0), min(math.floor(by1 - 0.5) + 1, h)
        if xb <= xa or yb <= ya:
            continue
        px = torch.arange(xa, xb, dtype=masks.dtype, device=masks.device) + 0.5
        py = torch.arange(ya, yb, dtype=masks.dtype, device=masks.device) + 0.5
        # grid_sample's [-1, 1] spans the mask's outer cell edges (align_corners=False) = the frame's edges.
        gx = (px - fx0) / max(fx1 - fx0, 1e-3) * 2 - 1  # (w_i,)
        gy = (py - fy0) / max(fy1 - fy0, 1e-3) * 2 - 1  # (h_i,)
        grid = torch.stack([gx[None, :].expand(len(py), -1), gy[:, None].expand(-1, len(px))], -1)[None]
        out[i, 0, ya:yb, xa:xb] = F.grid_sample(
            masks[i : i + 1], grid, mode="bilinear", padding_mode="border", align_corners=False
        )[0, 0]
    return out


class ReachMaskRCNN(MaskRCNN):
    """MaskRCNN whose RoI heads are :class:`ReachRoIHeads`; built from a :class:`MaskRCNNConfig`."""

    def __init__(self, cfg: MaskRCNNConfig, num_classes: int) -> None:
        backbone = build_backbone(cfg)
        ch = backbone.out_channels
        anchors = AnchorGenerator(
            sizes=tuple(tuple(s * k for k in cfg.anchor_scales) for s in cfg.anchor_sizes),
            aspect_ratios=(tuple(cfg.aspect_ratios),) * len(cfg.anchor_sizes),
        )
        levels, ratio = ["0", "1", "2", "3"], cfg.roi_sampling_ratio
        box_pool = roi_pool(levels, 7, ratio)
        mask_pool = roi_pool(levels, 14, ratio)
        box_head = TwoMLPHead(ch * 7 * 7, cfg.representation_size)  # (N,ch,7,7) -> (N,R)
        box_predictor = FastRCNNPredictor(cfg.representation_size, num_classes)
        mask_head = MaskRCNNHeads(ch, list(cfg.mask_layers), 1)  # (N,ch,14,14) -> (N,L,14,14)
        mask_predictor = MaskRCNNPredictor(cfg.mask_layers[-1], cfg.mask_dim_reduced, num_classes)  # -> (N,C,28,28)
        super().__init__(
            backbone,
            num_classes=None,
            min_size=cfg.min_size,
            max_size=cfg.max_size,
            rpn_anchor_generator=anchors,
            rpn_pre_nms_top_n_train=cfg.rpn_pre_nms_top_n_train,
            rpn_pre_nms_top_n_test=cfg.rpn_pre_nms_top_n_test,
            rpn_post_nms_top_n_train=cfg.rpn_post_nms_top_n_train,
            rpn_post_nms_top_n_test=cfg.rpn_post_nms_top_n_test,
            rpn_batch_size_per_image=cfg.rpn_batch_size_per_image,
            rpn_fg_iou_thresh=cfg.rpn_fg_iou_thresh,
            rpn_bg_iou_thresh=cfg.rpn_bg_iou_thresh,
            box_roi_pool=box_pool,
            box_head=box_head,
            box_predictor=box_predictor,
            box_score_thresh=cfg.box_score_thresh,
            box_nms_thresh=cfg.box_nms_thresh,
            box_detections_per_img=cfg.box_detections_per_img,
            box_batch_size_per_image=cfg.box_batch_size_per_image,
            mask_roi_pool=mask_pool,
            mask_head=mask_head,
            mask_predictor=mask_predictor,
        )
        t = self.transform
        self.transform = NativeSizeTransform(cfg.min_size, cfg.max_size, t.image_mean, t.image_std)
        base = self.roi_heads
        self.roi_heads = ReachRoIHeads(
            ReachabilityHead(cfg.representation_size, cfg.reach_hidden, num_classes),
            cfg.reach_samples_per_image,
            cfg.reach_loss_weight,
            box_roi_pool=base.box_roi_pool,
            box_head=base.box_head,
            box_predictor=base.box_predictor,
            fg_iou_thresh=base.proposal_matcher.high_threshold,
            bg_iou_thresh=base.proposal_matcher.low_threshold,
            batch_size_per_image=base.fg_bg_sampler.batch_size_per_image,
            positive_fraction=base.fg_bg_sampler.positive_fraction,
            bbox_reg_weights=base.box_coder.weights,
            score_thresh=base.score_thresh,
            nms_thresh=base.nms_thresh,
            detections_per_img=base.detections_per_img,
            mask_roi_pool=base.mask_roi_pool,
            mask_head=base.mask_head,
            mask_predictor=base.mask_predictor,
        )
        self.config = cfg
        self.num_classes = num_classes

    @torch.no_grad()
    def reachability(self, images: list[Tensor], boxes: list[Tensor], labels: list[Tensor]) -> list[Tensor]:
        """Reachable probability of given boxes (xyxy, frame pixels) of given classes, per image.

        Scores the reachability head alone, on boxes it did not propose (e.g. ground truth).
        """
        was_training = self.training
        self.eval()
        batch, _ = self.transform(images)
        # The transform may rescale frames; boxes follow the same scale.
        scaled = []
        for b, (h, w), im in zip(boxes, batch.image_sizes, images, strict=True):
            sy, sx = h / im.shape[-2], w / im.shape[-1]
            scaled.append(b * b.new_tensor([sx, sy, sx, sy]))
        feats = self.backbone(batch.tensors)
        heads = self.roi_heads
        roi = heads.roi_features(feats, scaled, batch.image_sizes)
        geom = heads._geometry(scaled, batch.image_sizes)
        probs = torch.sigmoid(heads.reach_head(roi, geom, torch.cat(labels))) if len(roi) else roi.new_zeros(0)
        self.train(was_training)
        return list(probs.split([len(b) for b in boxes]))


def build_model(cfg: MaskRCNNConfig, num_classes: int) -> ReachMaskRCNN:
    """The detector for ``num_classes`` classes (background included, index 0)."""
    if num_classes < 2:
        raise ValueError(f"num_classes is {num_classes}: need background plus at least one object type")
    return ReachMaskRCNN(cfg, num_classes)
