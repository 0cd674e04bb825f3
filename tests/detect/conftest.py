"""Tiny detector configs and synthetic frame shards shared by the detect tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from stages.detect.model import MaskRCNNConfig
from stages.detect.params import DetectParams, TrainParams
from stages.detect.shards import write_shard
from stages.detect.synthetic import SyntheticFrames

SIZE = 96  # tiny frames keep every test to seconds


def tiny_model() -> MaskRCNNConfig:
    return MaskRCNNConfig(
        small_widths=[8, 16, 16, 32],
        small_blocks=[1, 1, 1, 1],
        fpn_channels=16,
        min_size=SIZE,
        max_size=SIZE,
        representation_size=32,
        mask_layers=[16],
        mask_dim_reduced=16,
        reach_hidden=16,
        rpn_pre_nms_top_n_train=200,
        rpn_post_nms_top_n_train=100,
        rpn_pre_nms_top_n_test=100,
        rpn_post_nms_top_n_test=50,
        box_batch_size_per_image=64,
        rpn_batch_size_per_image=64,
    )


def tiny_params(steps: int = 6) -> DetectParams:
    return DetectParams(
        model=tiny_model(),
        train=TrainParams(steps=steps, batch_size=2, warmup_steps=2, checkpoint_every=3, log_every=3, num_threads=1),
        eval_score_thresh=0.0,
        min_pixels=4,
    )


TINY_YAML = """
detect:
  min_pixels: 4
  eval_score_thresh: 0.0
  model:
    small_widths: [8, 16, 16, 32]
    small_blocks: [1, 1, 1, 1]
    fpn_channels: 16
    min_size: 96
    max_size: 96
    representation_size: 32
    mask_layers: [16]
    mask_dim_reduced: 16
    reach_hidden: 16
    rpn_post_nms_top_n_test: 50
  train:
    steps: 4
    batch_size: 2
    warmup_steps: 2
    checkpoint_every: 2
    log_every: 2
    num_threads: 1
"""


def write_split(root: Path, split: str, n: int, seed: int, per_shard: int = 4) -> Path:
    src = SyntheticFrames(n, seed=seed, size=SIZE)
    d = root / split
    samples = [src[i] for i in range(n)]
    for s, k in enumerate(range(0, n, per_shard)):
        write_shard(d / f"shard_{s:05d}.npz", samples[k : k + per_shard])
    return d


@pytest.fixture
def frames_root(tmp_path: Path) -> Path:
    """data/world/render-like root with synthetic 'train' (12 frames) and 'valid_unseen' (4) splits."""
    root = tmp_path / "render"
    write_split(root, "train", 12, seed=0)
    write_split(root, "valid_unseen", 4, seed=1)
    return root
