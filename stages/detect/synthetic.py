"""Box-world frames drawn with numpy, for tests and benchmarks that must not need the renderer.

Each class has a colour and a shape; each object sits at a random distance, so its apparent size
shrinks and it rises towards the horizon as it gets farther, and it is reachable when that
distance is at most 1.5 m, the rule the renderer's ground truth follows. Objects drawn later
occlude earlier ones, so the instance map is exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stages.detect.data import FrameSample

REACH_M = 1.5  # ALFRED's interaction distance


@dataclass(frozen=True)
class SyntheticClass:
    name: str
    color: tuple[int, int, int]
    width_m: float  # physical extent that, with the distance, sets the drawn size
    height_m: float


DEFAULT_CLASSES = (
    SyntheticClass("Apple", (200, 30, 30), 0.25, 0.25),
    SyntheticClass("Mug", (30, 90, 200), 0.2, 0.25),
    SyntheticClass("Bread", (190, 140, 60), 0.45, 0.25),
    SyntheticClass("Fridge", (220, 220, 225), 0.8, 1.6),
    SyntheticClass("CounterTop", (90, 70, 50), 1.6, 0.5),
    SyntheticClass("Plate", (240, 240, 180), 0.35, 0.12),
)


def synthetic_frame(
    rng: np.random.Generator,
    size: int = 300,
    classes: tuple[SyntheticClass, ...] = DEFAULT_CLASSES,
    max_objects: int = 6,
    key: str = "synthetic",
) -> FrameSample:
    """One frame with 1..max_objects objects; ``reachable`` is distance <= 1.5 m."""
    h = w = size
    focal = w / (2 * np.tan(np.radians(30)))  # 60 degree horizontal field of view
    yy = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
    rgb = (np.array([120, 130, 140]) * (1 - yy) + np.array([70, 60, 55]) * yy).repeat(w, axis=1)
    rgb = rgb + rng.normal(0, 6, size=(h, w, 3))
    instance = np.full((h, w), -1, dtype=np.int32)
    n = int(rng.integers(1, max_objects + 1))
    dist = rng.uniform(0.6, 4.0, size=n)
    order = np.argsort(-dist)  # far objects first, near ones occlude them
    ids, types, reach, dists = [], [], [], []
    for i in order:
        cls = classes[int(rng.integers(len(classes)))]
        d = float(dist[i])
        bw = max(3, int(focal * cls.width_m / d))
        bh = max(3, int(focal * cls.height_m / d))
        cy = int(h * 0.45 + (h * 0.55) * (0.6 / d))  # nearer objects sit lower in the frame
        cx = int(rng.integers(0, w))
        x0, x1 = np.clip([cx - bw // 2, cx + bw // 2], 0, w)
        y0, y1 = np.clip([cy - bh // 2, cy + bh // 2], 0, h)
        if x1 - x0 < 2 or y1 - y0 < 2:
            continue
        k = len(ids)
        shade = rng.uniform(0.85, 1.1)
        rgb[y0:y1, x0:x1] = np.clip(np.array(cls.color) * shade, 0, 255)
        instance[y0:y1, x0:x1] = k
        ids.append(f"{cls.name}|{k}")
        types.append(cls.name)
        reach.append(d <= REACH_M)
        dists.append(d)
    # Keep only objects that are still visible after occlusion, re-indexed densely.
    keep = [j for j in range(len(ids)) if (instance == j).any()]
    remap = np.full(len(ids) + 1, -1, dtype=np.int32)
    for new, old in enumerate(keep):
        remap[old] = new
    instance = np.where(instance >= 0, remap[np.clip(instance, 0, None)], -1).astype(np.int32)
    return FrameSample(
        key=key,
        rgb=np.clip(rgb, 0, 255).astype(np.uint8),
        instance=instance,
        object_ids=[ids[j] for j in keep],
        object_types=[types[j] for j in keep],
        reachable=[bool(reach[j]) for j in keep],
        distance=[float(dists[j]) for j in keep],
    )


class SyntheticFrames:
    """A fixed, seeded sequence of synthetic frames behind the FrameSource interface."""

    def __init__(self, n: int, seed: int = 0, size: int = 300, max_objects: int = 6) -> None:
        self.n, self.seed, self.size, self.max_objects = n, seed, size, max_objects

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> FrameSample:
        if not 0 <= i < self.n:
            raise IndexError(i)
        rng = np.random.default_rng([self.seed, i])
        return synthetic_frame(rng, self.size, max_objects=self.max_objects, key=f"synthetic/{self.seed}/{i:06d}")

    def object_types(self) -> set[str]:
        return {c.name for c in DEFAULT_CLASSES}
