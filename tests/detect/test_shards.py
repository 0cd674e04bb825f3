"""Reading render shards, and the errors for missing or corrupt ones."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stages.detect.shards import ShardFrames, write_shard
from stages.detect.synthetic import SyntheticFrames
from stages.errors import ArtifactError, MtrackError
from tests.detect.conftest import write_split


def test_round_trip_and_blocks(tmp_path: Path):
    d = write_split(tmp_path, "s", 10, seed=0, per_shard=4)
    frames = ShardFrames(d, cache_shards=1)
    src = SyntheticFrames(10, seed=0, size=96)
    assert len(frames) == 10
    assert [len(b) for b in frames.blocks()] == [4, 4, 2]
    for i in (0, 5, 9, 3):  # out of order: shards are re-read through the cache
        a, b = frames[i], src[i]
        assert a.key == b.key and np.array_equal(a.rgb, b.rgb) and np.array_equal(a.instance, b.instance)
        assert a.object_types == b.object_types and a.reachable == b.reachable
    assert frames.object_types() <= src.object_types()


def test_reads_world_core_layout_with_depth_and_extra_fields(tmp_path: Path):
    s = SyntheticFrames(2, seed=1, size=32)
    recs = [{"key": f"t/{i}", "task": "t", "t": i, "object_ids": s[i].object_ids, "object_types": s[i].object_types,
             "reachable": s[i].reachable, "distance": s[i].distance, "boxes": [], "pixels": []} for i in range(2)]
    np.savez_compressed(tmp_path / "shard_00000.npz", rgb=np.stack([s[i].rgb for i in range(2)]),
                        instance=np.stack([s[i].instance for i in range(2)]).astype(np.int16),
                        depth=np.zeros((2, 32, 32), np.float16), meta=np.array(json.dumps(recs)))
    frames = ShardFrames(tmp_path)
    assert frames[1].key == "t/1" and frames[1].instance.dtype == np.int32


def test_missing_directory_and_empty_directory(tmp_path: Path):
    with pytest.raises(MtrackError, match="frame directory not found"):
        ShardFrames(tmp_path / "nope")
    with pytest.raises(MtrackError, match="no shard_"):
        ShardFrames(tmp_path)


def test_corrupt_shard_names_the_file(tmp_path: Path):
    d = write_split(tmp_path, "s", 4, seed=0, per_shard=2)
    bad = d / "shard_00001.npz"
    bad.write_bytes(bad.read_bytes()[:100])
    with pytest.raises(ArtifactError, match="shard_00001.npz: corrupt frame shard"):
        ShardFrames(d)


def test_shard_without_rgb_or_meta_fields(tmp_path: Path):
    np.savez_compressed(tmp_path / "shard_00000.npz", meta=np.array(json.dumps([{"key": "k"}])))
    with pytest.raises(ArtifactError, match="lacks field 'object_ids'"):
        ShardFrames(tmp_path)
    s = SyntheticFrames(1, seed=0, size=16)[0]
    write_shard(tmp_path / "shard_00000.npz", [s])
    np.savez_compressed(tmp_path / "shard_00000.npz", meta=np.array(json.dumps([
        {"key": "k", "object_ids": [], "object_types": [], "reachable": []}])))
    with pytest.raises(ArtifactError, match="shard field 'rgb' is missing"):
        ShardFrames(tmp_path)[0]


def test_shard_listed_in_index_but_missing(tmp_path: Path):
    d = write_split(tmp_path, "s", 4, seed=0, per_shard=2)
    pd.DataFrame({"shard": ["shard_00000.npz", "shard_00001.npz", "shard_00002.npz"]}).to_parquet(d / "index.parquet")
    with pytest.raises(ArtifactError, match="shard_00002.npz, which is missing"):
        ShardFrames(d)
