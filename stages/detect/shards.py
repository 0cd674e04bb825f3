"""Read rendered frames with ground truth from a directory of ``shard_NNNNN.npz`` files.

The layout is world-core's (stages/world/stage.py): each shard holds ``rgb`` (N,H,W,3) uint8,
``instance`` (N,H,W) int (index into the frame's object list, -1 = none), optionally ``depth``,
and ``meta``, a JSON list of N records {key, object_ids, object_types, reachable, distance, ...};
``index.parquet`` beside the shards lists them (world.frames/v1). Shards are decoded whole and kept in a small LRU cache, so readers should
visit frames shard by shard (:meth:`ShardFrames.blocks` tells the training sampler how).
"""

from __future__ import annotations

import json
import zipfile
from collections import OrderedDict
from pathlib import Path

import numpy as np

from stages.detect.data import FrameSample
from stages.errors import ArtifactError, MtrackError

META_FIELDS = ("key", "object_ids", "object_types", "reachable")


class ShardFrames:
    """A FrameSource over the shards in ``root`` (sorted by name)."""

    def __init__(self, root: str | Path, cache_shards: int = 4) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise MtrackError(f"{self.root}: frame directory not found (render frames with `mtrack world render`)")
        self.paths = sorted(self.root.glob("shard_*.npz"))
        self._check_index()
        if not self.paths:
            raise MtrackError(f"{self.root}: no shard_*.npz frame shards")
        self.cache_shards = cache_shards
        self._cache: OrderedDict[int, tuple[np.ndarray, np.ndarray, list[dict]]] = OrderedDict()
        self._meta = [self._read_meta(p) for p in self.paths]
        self._starts = np.cumsum([0] + [len(m) for m in self._meta])

    def _check_index(self) -> None:
        """Where ``index.parquet`` (world.frames/v1) lists the shards, each must be present."""
        index = self.root / "index.parquet"
        if not index.exists():
            return
        import pyarrow.parquet as pq

        try:
            listed = set(pq.read_table(index, columns=["shard"]).column("shard").to_pylist())
        except Exception as exc:  # pyarrow raises several types for a damaged file
            raise ArtifactError(f"{index}: not a readable frame index ({exc})") from exc
        missing = sorted(listed - {p.name for p in self.paths})
        if missing:
            raise ArtifactError(f"{index}: lists frame shard {self.root / missing[0]}, which is missing")

    def _read_meta(self, path: Path) -> list[dict]:
        try:
            with np.load(path) as z:
                if "meta" not in z.files:
                    raise ArtifactError(f"{path}: shard field 'meta' is missing")
                meta = json.loads(str(z["meta"]))
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise ArtifactError(f"{path}: corrupt frame shard ({type(exc).__name__}: {exc})") from exc
        for i, rec in enumerate(meta):
            for f in META_FIELDS:
                if f not in rec:
                    raise ArtifactError(f"{path}: frame {i} lacks field '{f}'")
        return meta

    def _shard(self, s: int) -> tuple[np.ndarray, np.ndarray, list[dict]]:
        if s in self._cache:
            self._cache.move_to_end(s)
            return self._cache[s]
        path = self.paths[s]
        try:
            with np.load(path) as z:
                for f in ("rgb", "instance"):
                    if f not in z.files:
                        raise ArtifactError(f"{path}: shard field '{f}' is missing")
                rgb, inst = z["rgb"], z["instance"].astype(np.int32)
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise ArtifactError(f"{path}: corrupt frame shard ({type(exc).__name__}: {exc})") from exc
        meta = self._meta[s]
        if rgb.ndim != 4 or rgb.shape[0] != len(meta) or inst.shape != rgb.shape[:3]:
            raise ArtifactError(
                f"{path}: field 'rgb' {rgb.shape} / 'instance' {inst.shape} do not fit {len(meta)} frames"
            )
        self._cache[s] = (rgb, inst, meta)
        while len(self._cache) > self.cache_shards:
            self._cache.popitem(last=False)
        return self._cache[s]

    def __len__(self) -> int:
        return int(self._starts[-1])

    def __getitem__(self, i: int) -> FrameSample:
        if not 0 <= i < len(self):
            raise IndexError(i)
        s = int(np.searchsorted(self._starts, i, side="right") - 1)
        rgb, inst, meta = self._shard(s)
        j = i - int(self._starts[s])
        rec = meta[j]
        return FrameSample(
            key=rec["key"],
            rgb=rgb[j],
            instance=inst[j],
            object_ids=list(rec["object_ids"]),
            object_types=list(rec["object_types"]),
            reachable=[bool(r) for r in rec["reachable"]],
            distance=rec.get("distance"),
        )

    def object_types(self) -> set[str]:
        return {t for m in self._meta for rec in m for t in rec["object_types"]}

    def frame_types(self, min_pixels: int = 1) -> list[set[str]]:
        """Each frame's object types from the metadata alone (objects with fewer than
        ``min_pixels`` pixels left out where the metadata has ``pixels``)."""
        out = []
        for m in self._meta:
            for rec in m:
                px = rec.get("pixels")
                types = rec["object_types"]
                out.append({t for k, t in enumerate(types) if px is None or px[k] >= min_pixels})
        return out

    def blocks(self) -> list[range]:
        """Frame index ranges, one per shard: sample within a few at a time to stay in the cache."""
        return [range(int(a), int(b)) for a, b in zip(self._starts[:-1], self._starts[1:], strict=True)]


def write_shard(path: str | Path, samples: list[FrameSample]) -> Path:
    """Write frames in the shard layout above (atomically): for tests and ad-hoc frame sets."""
    from stages.artifacts import atomic_path

    meta = [
        {
            "key": s.key,
            "object_ids": list(s.object_ids),
            "object_types": list(s.object_types),
            "reachable": [bool(r) for r in s.reachable],
            "distance": None if s.distance is None else [float(d) for d in s.distance],
        }
        for s in samples
    ]
    with atomic_path(path, ".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                rgb=np.stack([s.rgb for s in samples]),
                instance=np.stack([s.instance for s in samples]).astype(np.int16),
                meta=np.array(json.dumps(meta)),
            )
    return Path(path)
