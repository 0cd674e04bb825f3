"""A hand-built json_2.1.0 trajectory for reader tests that must run without ALFRED on disk."""

from __future__ import annotations

import json
from pathlib import Path


def trajectory(task_type: str = "pick_and_place_simple", n_anns: int = 3) -> dict:
    """A small but complete traj_data.json document: go to the counter, pick a mug, put it in the sink."""
    mug = "Mug|+00.50|+00.91|-01.25"
    sink = "Sink|-00.70|+00.93|-00.65|SinkBasin"
    move = {"api_action": {"action": "MoveAhead", "forceAction": True, "moveMagnitude": 0.25},
            "discrete_action": {"action": "MoveAhead_25", "args": {}}}
    lows = [
        {**move, "high_idx": 0},
        {"api_action": {"action": "PickupObject", "objectId": mug},
         "discrete_action": {"action": "PickupObject", "args": {"bbox": [10, 20, 40, 60], "point": [25, 40]}},
         "high_idx": 1},
        {**move, "high_idx": 2},
        {"api_action": {"action": "PutObject", "forceAction": True, "objectId": mug, "placeStationary": True,
                        "receptacleObjectId": sink},
         "discrete_action": {"action": "PutObject", "args": {"bbox": [0, 0, 90, 90], "point": [45, 45]}},
         "high_idx": 3},
    ]
    high = [
        {"discrete_action": {"action": "GotoLocation", "args": ["countertop"]}, "high_idx": 0,
         "planner_action": {"action": "GotoLocation", "location": "loc|2|-4|1|30"}},
        {"discrete_action": {"action": "PickupObject", "args": ["mug"]}, "high_idx": 1,
         "planner_action": {"action": "PickupObject", "objectId": mug, "coordinateObjectId": ["Mug", [0, 0, 0, 0, 0, 0]],
                            "coordinateReceptacleObjectId": ["CounterTop", [0, 0, 0, 0, 0, 0]], "forceVisible": True}},
        {"discrete_action": {"action": "GotoLocation", "args": ["sinkbasin"]}, "high_idx": 2,
         "planner_action": {"action": "GotoLocation", "location": "loc|-1|-3|0|30"}},
        {"discrete_action": {"action": "PutObject", "args": ["mug", "sinkbasin"]}, "high_idx": 3,
         "planner_action": {"action": "PutObject", "objectId": mug, "receptacleObjectId": sink}},
        {"discrete_action": {"action": "NoOp", "args": []}, "high_idx": 4,
         "planner_action": {"action": "End", "value": 1}},
    ]
    anns = [
        {"assignment_id": f"A{i}", "task_desc": f"Put a mug in the sink ({i}).",
         "high_descs": ["Walk to the counter.", "Pick up the mug.", "Turn and go to the sink.", "Put the mug in the sink."],
         "votes": [1, 1]}
        for i in range(n_anns)
    ]
    return {
        "task_id": "trial_T20990101_000000_000001",
        "task_type": task_type,
        "pddl_params": {"object_target": "Mug", "parent_target": "SinkBasin", "toggle_target": "",
                        "mrecep_target": "", "object_sliced": False},
        "plan": {"high_pddl": high, "low_actions": lows},
        "scene": {"dirty_and_empty": False, "floor_plan": "FloorPlan1001", "scene_num": 1001,
                  "init_action": {"action": "TeleportFull", "horizon": 30, "rotateOnTeleport": True,
                                  "rotation": 90, "x": 0.5, "y": 0.9, "z": -1.0},
                  "object_poses": [{"objectName": "Mug_a1b2c3", "position": {"x": 0.5, "y": 0.91, "z": -1.25},
                                    "rotation": {"x": 0.0, "y": 0.0, "z": 0.0}}],
                  "object_toggles": [], "random_seed": 1},
        "turk_annotations": {"anns": anns},
    }


TASK = "pick_and_place_simple-Mug-None-SinkBasin-1001/trial_T20990101_000000_000001"


def write_root(root: Path, docs: dict[str, dict] | None = None, split: str = "train", splits_file: bool = True) -> Path:
    """Write a tiny ALFRED root: ``docs`` maps task keys to documents (default: one factory trajectory)."""
    docs = docs if docs is not None else {TASK: trajectory()}
    entries = []
    for task, doc in docs.items():
        d = root / "json_2.1.0" / split / task
        d.mkdir(parents=True, exist_ok=True)
        (d / "traj_data.json").write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
        n = len(doc["turk_annotations"]["anns"]) if isinstance(doc, dict) else 3
        entries += [{"task": task, "repeat_idx": r} for r in range(n)]
    if splits_file:
        (root / "splits").mkdir(parents=True, exist_ok=True)
        (root / "splits" / "oct21.json").write_text(json.dumps({split: entries}))
    return root
