"""What a step row records for its replay (`mtrack report episode`): the executed mask, the fed
sentences, the checklist, and the boxes of the grounded and the rejected instances.

Masks are run lengths over the frame's pixels in row-major order, the first run counting False
pixels (COCO's uncompressed RLE, row-major); boxes are (x0, y0, x1, y1) ints, x1 and y1 exclusive,
flattened four to an instance. Nothing here perceives: grounded boxes are recorded only for frames
whose detections the step had read anyway, so recording costs the evaluation no detector run.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from stages.actions import is_interaction

# The steps table's columns written for the replay (stages/evaluate/schemas.py, STEPS v2).
REPLAY_COLUMNS = ("mask", "fed", "checklist", "grounded", "rejected_boxes")


def rle_encode(mask: np.ndarray | None) -> list[int]:
    """Run lengths of a boolean mask, row-major, starting with a (possibly empty) run of False."""
    if mask is None:
        return []
    flat = np.asarray(mask, dtype=bool).ravel()
    if flat.size == 0:
        return []
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    bounds = np.concatenate(([0], change, [flat.size]))
    runs = np.diff(bounds).tolist()
    return ([0] + runs) if flat[0] else runs


def rle_decode(runs: Sequence[int], shape: tuple[int, int]) -> np.ndarray | None:
    """The mask of :func:`rle_encode` (None for an empty list); ValueError when the runs do not
    cover ``shape`` exactly."""
    if len(runs) == 0:
        return None
    r = np.asarray(runs, dtype=np.int64)
    if (r < 0).any() or int(r.sum()) != shape[0] * shape[1]:
        raise ValueError(f"mask runs cover {int(r.sum())} pixels, the frame has {shape[0]}x{shape[1]}")
    values = np.arange(len(r)) % 2 == 1
    return np.repeat(values, r).reshape(shape)


def box_of(mask: np.ndarray | None) -> list[int]:
    """(x0, y0, x1, y1) of a mask's pixels, x1/y1 exclusive; [] for an empty or absent mask."""
    if mask is None:
        return []
    m = np.asarray(mask, dtype=bool)
    ys, xs = np.nonzero(m)
    if len(xs) == 0:
        return []
    return [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1]


def boxes(flat: Sequence[int]) -> list[tuple[int, int, int, int]]:
    """A flattened box column back as (x0, y0, x1, y1) tuples."""
    v = [int(x) for x in flat]
    return [tuple(v[i : i + 4]) for i in range(0, len(v) - 3, 4)]  # type: ignore[misc]


def replay_fields(tracker, choice, candidates: Sequence[Any], n_sentences: int,
                  detections: Sequence[Any] | None) -> dict[str, Any]:
    """One step's replay columns, taken after the tracker chose and before the world stepped.

    ``detections``: the acted-on frame's detections if the step read them, else None.
    """
    seg = tracker.segment if tracker.tracking else None
    fed = [i for i in seg.steps if i < n_sentences] if seg is not None else list(range(n_sentences))
    checker = tracker.checker
    checklist = list(checker.checklist.checked) if seg is not None and checker and checker.checklist else []
    grounded: list[int] = []
    if seg is not None and checker is not None and detections is not None:
        seen: set[tuple] = set()
        for target in seg.targets:
            for d in checker.grounded(target, detections):
                box = tuple(int(round(v)) for v in d.box)
                if box not in seen:
                    seen.add(box)
                    grounded += list(box)
    rejected: list[int] = []
    for entry in choice.rejected:
        rank = int(str(entry).split(":", 1)[0])
        rejected += box_of(candidates[rank].mask) or [0, 0, 0, 0]
    mask = choice.candidate.mask if is_interaction(choice.candidate.action) else None
    return {"mask": rle_encode(mask), "fed": fed, "checklist": checklist, "grounded": grounded,
            "rejected_boxes": rejected}


def unrecorded(n: int) -> dict[str, list]:
    """Empty replay columns for ``n`` rows (steps not recorded by the runner: synthetic runs)."""
    return {c: [[] for _ in range(n)] for c in REPLAY_COLUMNS}
