"""The paper's published figures that our tables are shown beside (M-Track, CVPR 2022)."""

from __future__ import annotations

# Table 2: milestone builder entity F1 (%) on ALFRED validation.
BUILDER_F1: dict[str, dict[str, float]] = {
    "valid_seen": {"navigation": 90.16, "interaction": 96.85},
    "valid_unseen": {"navigation": 90.62, "interaction": 97.17},
}

# The paper's names of ALFRED's task types (supplementary completion-by-task-type table).
TASK_TYPE_NAMES: dict[str, str] = {
    "pick_and_place_simple": "Pick & Place",
    "pick_and_place_with_movable_recep": "Stack & Place",
    "pick_two_obj_and_place": "Place Two",
    "look_at_obj_in_light": "Examine",
    "pick_heat_then_place_in_recep": "Heat & Place",
    "pick_cool_then_place_in_recep": "Cool & Place",
    "pick_clean_then_place_in_recep": "Clean & Place",
}
