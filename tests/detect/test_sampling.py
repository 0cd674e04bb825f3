"""Repeat-factor sampling: rare classes' frames repeat, every epoch order is seeded, resumes stay exact."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from stages.detect import stage
from stages.detect.checkpoint import read_checkpoint
from stages.detect.data import EvenSubset, instances
from stages.detect.shards import ShardFrames, write_shard
from stages.detect.synthetic import SyntheticFrames
from tests.detect.conftest import SIZE, tiny_params, write_split


def test_repeat_factors_follow_the_rarest_class_of_each_frame():
    # "a" is in every frame, "b" in half, "c" in one of ten.
    types = [{"a", "b"} if i % 2 else {"a"} for i in range(10)]
    types[0] = {"a", "c"}
    r = stage.repeat_factors(types, 0.4)
    assert r[0] == math.sqrt(0.4 / 0.1)  # the rare class sets the factor
    assert all(r[i] == 1.0 for i in range(2, 10, 2))  # common classes never repeat
    assert np.allclose(r[1::2], 1.0)  # f_b = 0.5 > thresh
    assert np.array_equal(stage.repeat_factors(types, 0.0), np.ones(10))


def test_epoch_order_repeats_frames_by_their_factor_within_shard_groups(tmp_path: Path):
    frames = ShardFrames(write_split(tmp_path, "s", 12, seed=0, per_shard=4), cache_shards=1)
    repeats = np.array([1.0] * 11 + [2.5])
    for epoch in range(4):
        order = stage.epoch_order(frames, 0, epoch, repeats)
        counts = np.bincount(order, minlength=12)
        assert np.all(counts[:11] == 1) and counts[11] in (2, 3)
        # cache_shards=1: each shard's frames come together (one decode per shard per epoch)
        shards = order // 4
        assert (np.diff(shards) != 0).sum() == 2
    assert np.array_equal(stage.epoch_order(frames, 0, 1, repeats), stage.epoch_order(frames, 0, 1, repeats))


def test_frame_types_read_from_metadata_drop_small_objects(tmp_path: Path):
    src = SyntheticFrames(3, seed=0, size=SIZE)
    path = write_shard(tmp_path / "shard_00000.npz", [src[i] for i in range(3)])
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    for rec in meta:
        rec["pixels"] = [3] + [100] * (len(rec["object_types"]) - 1)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez_compressed(path, **arrays)
    frames = ShardFrames(tmp_path)
    every = frames.frame_types(1)
    big = frames.frame_types(4)
    for rec, a, b in zip(meta, every, big, strict=True):
        assert a == set(rec["object_types"]) and b == set(rec["object_types"][1:])
    assert EvenSubset(frames, 2).frame_types(1) == [every[0], every[2]]
    # Sources without metadata are read frame by frame.
    assert stage.frame_types(src, 1) == [{i.label for i in instances(src[k], 1)} for k in range(3)]


def test_resume_with_repeat_sampling_equals_an_uninterrupted_run(tmp_path: Path):
    src = SyntheticFrames(4, seed=0, size=SIZE)  # 2 to 4 steps an epoch: 5 steps cross epochs

    def params(steps: int):
        p = tiny_params(steps)
        p.train.repeat_thresh = 0.9  # most frames repeat: epochs differ in length
        return p

    logs: list[str] = []
    stage.train(params(5), src, tmp_path / "a", log=logs.append)
    assert any("repeat-factor sampling" in m for m in logs)
    stage.train(params(3), src, tmp_path / "b", log=lambda m: None)
    stage.train(params(5), src, tmp_path / "b", log=lambda m: None)
    a = read_checkpoint(tmp_path / "a" / "checkpoint.pt")["model"]
    b = read_checkpoint(tmp_path / "b" / "checkpoint.pt")["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
