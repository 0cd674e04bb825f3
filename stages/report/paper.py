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

# The learned agents' names in the paper (enhanced: RL + the ALFRED-trained detector).
AGENT_NAMES: dict[str, str] = {"lstm": "LSTM-L", "vlnbert": "VLN-BERT-L"}

# Table 1: ALFRED *test* unseen / seen, (SR, PLWSR, GC) in %, per agent without and with M-Track.
TEST_RESULTS: dict[tuple[str, bool], dict[str, dict[str, float]]] = {
    ("lstm", False): {"unseen": {"SR": 8.70, "PLWSR": 4.05, "GC": 16.97}, "seen": {"SR": 14.04, "PLWSR": 7.20, "GC": 21.73}},
    ("lstm", True): {"unseen": {"SR": 13.28, "PLWSR": 6.25, "GC": 20.20}, "seen": {"SR": 22.05, "PLWSR": 12.83, "GC": 30.48}},
    ("vlnbert", False): {"unseen": {"SR": 12.23, "PLWSR": 5.60, "GC": 19.64},
                         "seen": {"SR": 21.46, "PLWSR": 11.56, "GC": 28.99}},
    ("vlnbert", True): {"unseen": {"SR": 16.29, "PLWSR": 7.66, "GC": 22.60},
                        "seen": {"SR": 24.79, "PLWSR": 13.88, "GC": 33.35}},
}

# Table 3: valid unseen SR (%) by M-Track at training x at test, per agent: (train, test) -> SR.
TRAIN_TEST_SR: dict[str, dict[tuple[bool, bool], float]] = {
    "lstm": {(False, False): 9.37, (False, True): 10.48, (True, False): 12.20, (True, True): 15.83},
    "vlnbert": {(False, False): 10.35, (False, True): 13.29, (True, False): 13.17, (True, True): 17.29},
}

# Table 4 (ablation, validation): per agent, row -> (unseen SR, unseen GC, seen SR, seen GC) in %.
# Rows: imitation only; + RL; + RL + ALFRED-OD (our counterpart: detector perception); then, with
# both, + Binary / + Passive / + Proactive checking, and gt milestones (the upper bound).
ABLATION_ROWS = ("imitation", "rl", "detector", "binary", "passive", "proactive", "gt")
ABLATION: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "lstm": {"imitation": (1.82, 3.09, 9.26, 11.09), "rl": (8.03, 9.83, 11.88, 17.75),
             "detector": (9.37, 12.56, 15.00, 18.37), "binary": (10.83, 13.39, 17.68, 20.46),
             "passive": (15.22, 18.88, 20.97, 24.73), "proactive": (15.83, 20.34, 21.70, 25.45),
             "gt": (20.36, 30.79, 25.12, 31.41)},
    "vlnbert": {"imitation": (3.66, 7.19, 14.51, 20.11), "rl": (9.37, 16.42, 16.83, 23.12),
                "detector": (10.35, 18.94, 21.32, 25.67), "binary": (14.85, 22.13, 22.92, 28.90),
                "passive": (17.05, 27.37, 25.48, 32.07), "proactive": (17.29, 28.98, 26.70, 33.21),
                "gt": (24.38, 39.34, 31.95, 46.27)},
}

# The supplementary error table's columns: (agent, with M-Track) -> its name in ERROR_RUNS.
ERROR_COLUMNS: dict[tuple[str, bool], str] = {("lstm", False): "L", ("lstm", True): "L+M-Track",
                                              ("vlnbert", False): "V", ("vlnbert", True): "V+M-Track"}

# Supplementary table: VLN-BERT-L + M-Track's completion rate (%) by task type, valid unseen / seen.
TASK_COMPLETION: dict[str, dict[str, float]] = {
    "unseen": {"pick_and_place_simple": 48, "pick_and_place_with_movable_recep": 28, "pick_two_obj_and_place": 32,
               "look_at_obj_in_light": 50, "pick_heat_then_place_in_recep": 19, "pick_cool_then_place_in_recep": 32,
               "pick_clean_then_place_in_recep": 27},
    "seen": {"pick_and_place_simple": 63, "pick_and_place_with_movable_recep": 25, "pick_two_obj_and_place": 38,
             "look_at_obj_in_light": 69, "pick_heat_then_place_in_recep": 18, "pick_cool_then_place_in_recep": 29,
             "pick_clean_then_place_in_recep": 29},
}
