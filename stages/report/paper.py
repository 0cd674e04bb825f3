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

# Supplementary table: first fatal error on valid_unseen (821 episodes); L = LSTM-L, V = VLN-BERT-L.
ERROR_RUNS = ("L", "L+M-Track", "V", "V+M-Track")
ERROR_TABLE: tuple[tuple[str, str, tuple[int, int, int, int]], ...] = (
    ("No error", "", (76, 129, 83, 134)),
    ("Interaction failure", "", (231, 255, 178, 199)),
    ("", "Collision", (87, 99, 100, 121)),
    ("", "Interact with other object", (31, 23, 31, 54)),
    ("", "Wander endlessly", (66, 130, 22, 24)),
    ("", "Navigate to next subtask location", (47, 0, 33, 0)),
    ("Navigation failure", "", (513, 436, 559, 487)),
    ("", "Collision", (205, 288, 245, 296)),
    ("", "Interact with other object", (24, 18, 33, 13)),
    ("", "Wander endlessly", (183, 130, 203, 172)),
    ("", "Navigate to next subtask location", (101, 0, 78, 0)),
)
