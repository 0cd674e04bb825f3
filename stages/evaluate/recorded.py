"""What a step row records for its replay (`mtrack report episode`): the executed mask, the fed
sentences, the checklist, and the boxes of the grounded and the rejected instances.

Masks are COCO compressed RLE counts of a frame-sized mask (the detect stage's encoding; the
frame's size is the run's world width and height); boxes are (x0, y0, x1, y1) ints, x1 and y1 exclusive,
flattened four to an instance. Nothing here perceives: grounded boxes are recorded only for frames
whose detections the step had read anyway, so recording costs the evaluation no detector run.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from stages.actions import is_interaction
from stages.detect.detection import decode_mask, encode_mask

# The steps table's columns written for the replay (stages/evaluate/schemas.py, STEPS v2).
REPLAY_COLUMNS = ("mask", "fed", "checklist", "grounded", "rejected_boxes")


def rle_encode(mask: np.ndarray | None) -> str:
    """A mask's COCO compressed RLE counts (stages.detect.detection.encode_mask); "" for none."""
    return "" if mask is None else encode_mask(np.asarray(mask, dtype=bool))["counts"]


def rle_decode(counts: str | None, shape: tuple[int, int]) -> np.ndarray | None:
    """The mask of :func:`rle_encode` on a frame of ``shape`` (None for ""); ValueError when the counts
    do not describe a mask of that size."""
    if not counts:
        return None
    try:
        m = decode_mask({"size": list(shape), "counts": counts})
    except Exception as exc:  # pycocotools raises assorted errors on foreign counts
        raise ValueError(f"mask counts do not decode for a {shape[0]}x{shape[1]} frame ({exc})") from exc
    if m.shape != tuple(shape):
        raise ValueError(f"mask counts decode to {m.shape[0]}x{m.shape[1]}, the frame is {shape[0]}x{shape[1]}")
    return m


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
    return {c: ["" if c == "mask" else [] for _ in range(n)] for c in REPLAY_COLUMNS}
