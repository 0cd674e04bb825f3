"""From a world frame to a policy's input: perceive the view (and, for the panoramic agent, the
other three headings rendered in place), then tabulate it (``features``)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from stages.agents.learned.features import Seen, StepInput, object_table, seen, side_table, thumbnail
from stages.detect.detection import Detection

SIDE_TURNS = (90, 180, 270)  # right, behind, left of the current heading


def panorama(sim, perceive: Callable[[object], list[Seen]]) -> list[list[Seen]]:
    """What is seen at the other three headings at the current horizon, no action taken."""
    out = []
    for turn in SIDE_TURNS:
        with sim.looking(sim.pose.rotation + turn):
            out.append(perceive(sim))
    return out


def oracle_seen(sim) -> list[Seen]:
    """The renderer's ground truth of the current view without masks (side views need none)."""
    return [Seen(v.object_type, 1.0, tuple(float(b) for b in v.bbox), int(v.pixels), float(v.reachable))
            for v in sim.visible_objects() if v.pixels > 0]


def detector_seen(perceive: Callable[[object], list[Detection]]) -> Callable[[object], list[Seen]]:
    """Side views through a detector: its detections without their masks."""
    return lambda sim: [seen(d) for d in perceive(sim)]


def oracle_perceive(sim) -> list[Detection]:
    """The renderer's ground truth as detections of the current view."""
    from stages.detect.oracle import OracleDetector

    return OracleDetector().predict([sim.render().rgb], [sim])[0]


def step_input(rgb: np.ndarray, detections: Sequence[Detection], side: Sequence[Sequence[Seen]] | None,
               prev_action: int, prev_success: bool, class_index: dict[str, int], max_objects: int,
               side_objects: int, frame_size: int):
    """The policy input of one step and the current view's object table (rows -> detections)."""
    hw = rgb.shape[:2]
    table = object_table(detections, max_objects, class_index, hw)
    side_classes = side_feats = None
    if side is not None:
        tables = [side_table(objs, side_objects, class_index, hw) for objs in side]
        side_classes = np.stack([c for c, _ in tables])
        side_feats = np.stack([f for _, f in tables])
    x = StepInput(table.classes, table.features, thumbnail(rgb, frame_size), int(prev_action), bool(prev_success),
                  side_classes, side_feats)
    return x, table
