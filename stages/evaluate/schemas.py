"""The evaluation artifacts' schemas (docs/architecture.md, "Evaluation artifacts")."""

from __future__ import annotations

import pyarrow as pa

from stages.artifacts import Schema

_S, _I, _F, _B = pa.string(), pa.int32(), pa.float64(), pa.bool_()

EPISODES = Schema(
    "evaluate.episodes",
    1,
    {
        "run": _S, "split": _S, "task": _S, "repeat_idx": _I, "task_type": _S, "agent": _S, "tracker": _S,
        "perception": _S, "success": _B, "gc_met": _I, "gc_total": _I, "expert_length": _I, "steps": _I,
        "failed_actions": _I, "plw_sr": _F, "plw_gc": _F, "subtasks_total": _I, "subtasks_completed": _I,
        "crashed": _B, "error": _S, "injected": pa.list_(_S),
    },
)

# v2 added the replay's columns (stages/evaluate/recorded.py): mask (COCO RLE counts), fed (sentence
# indices), checklist, grounded and rejected_boxes (flattened boxes). v1 files still serve readers
# that ask for v1's columns only (the report's tables); the replay needs v2.
_IL = pa.list_(_I)
STEPS = Schema(
    "evaluate.steps",
    2,
    {
        "run": _S, "task": _S, "repeat_idx": _I, "t": _I, "subtask": _I, "action": _S, "object_id": _S,
        "success": _B, "error": _S, "rank": _I, "rejected": pa.list_(_S), "milestone": _S, "verdict": _S,
        "agent_x": _F, "agent_z": _F, "rotation": _I, "horizon": _I, "target_distance": _F,
        "target_reachable": _B, "next_target_distance": _F,
        "mask": _S, "fed": _IL, "checklist": pa.list_(_B), "grounded": _IL, "rejected_boxes": _IL,
    },
    readable={1},
)

METRICS = "evaluate.metrics"

# The file that makes a folder a run's: its settings' fingerprint and the spec, run name included.
RUN_INFO = "run.json"
