"""Typed records for one ALFRED json_2.1.0 trajectory (``traj_data.json``).

The released files and the trimmed copy (no per-frame ``images``, no interaction ``mask``) both
parse: those fields are optional. Fields this reader does not know are collected in
``Trajectory.unknown_fields`` so that a caller can report them instead of silently dropping data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

# Top-level and nested keys of json_2.1.0 that the reader understands.
KNOWN_TOP = {"task_id", "task_type", "pddl_params", "plan", "scene", "turk_annotations", "images",
             "root", "repeat_idx"}
KNOWN_SCENE = {"dirty_and_empty", "floor_plan", "init_action", "object_poses", "object_toggles",
               "random_seed", "scene_num"}
KNOWN_PLAN = {"high_pddl", "low_actions"}
KNOWN_ANN = {"assignment_id", "high_descs", "task_desc", "votes"}

TASK_TYPES = (
    "pick_and_place_simple",
    "pick_two_obj_and_place",
    "look_at_obj_in_light",
    "pick_clean_then_place_in_recep",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_and_place_with_movable_recep",
)


@dataclass(frozen=True)
class PddlParams:
    """The task's arguments; empty strings where ALFRED leaves an argument unused."""

    object_target: str
    parent_target: str
    toggle_target: str
    mrecep_target: str
    object_sliced: bool


@dataclass(frozen=True)
class Annotation:
    """One human annotation: a goal sentence and one step sentence per subgoal."""

    repeat_idx: int
    task_desc: str
    high_descs: tuple[str, ...]
    assignment_id: str = ""
    votes: tuple[int, ...] = ()


@dataclass(frozen=True)
class Subgoal:
    """One ``plan.high_pddl`` entry: a discrete action with its (lower-case) arguments."""

    high_idx: int
    action: str  # GotoLocation, PickupObject, PutObject, HeatObject, ..., NoOp
    args: tuple[str, ...]
    planner_action: dict[str, Any]

    @property
    def object_id(self) -> str | None:
        return self.planner_action.get("objectId")

    @property
    def receptacle_object_id(self) -> str | None:
        return self.planner_action.get("receptacleObjectId")


@dataclass(frozen=True)
class LowAction:
    """One ``plan.low_actions`` entry, the API call the expert made."""

    high_idx: int
    action: str  # the API action: MoveAhead, RotateLeft, PickupObject, ...
    discrete: str  # the discrete name: MoveAhead_25, LookDown_15, PickupObject, ...
    object_id: str | None
    receptacle_object_id: str | None
    bbox: tuple[int, int, int, int] | None = None
    point: tuple[int, int] | None = None
    mask: Any = None  # ALFRED's compressed mask where the release has it; None in the trimmed copy
    api: dict[str, Any] = field(default_factory=dict, repr=False)


@dataclass(frozen=True)
class ObjectPose:
    object_name: str  # e.g. Statue_e620c55b
    position: tuple[float, float, float]
    rotation: tuple[float, float, float]

    @property
    def object_type(self) -> str:
        return self.object_name.split("_", 1)[0]


@dataclass(frozen=True)
class SceneSpec:
    floor_plan: str
    scene_num: int
    init_action: dict[str, Any]
    object_poses: tuple[ObjectPose, ...]
    object_toggles: tuple[dict[str, Any], ...]
    dirty_and_empty: bool
    random_seed: int | None


@dataclass(frozen=True)
class Trajectory:
    """One expert demonstration with all its annotations."""

    task: str  # "<task dir>/<trial>", the key the splits file uses
    task_id: str
    split: str
    task_type: str
    pddl: PddlParams
    scene: SceneSpec
    subgoals: tuple[Subgoal, ...]
    low_actions: tuple[LowAction, ...]
    annotations: tuple[Annotation, ...]
    path: str
    n_images: int | None = None
    unknown_fields: tuple[str, ...] = ()

    @property
    def expert_length(self) -> int:
        """L*: the number of expert low actions (ALFRED's path-length weight)."""
        return len(self.low_actions)

    @property
    def real_subgoals(self) -> tuple[Subgoal, ...]:
        """Subgoals without the closing NoOp (``End``); one step sentence each."""
        return tuple(s for s in self.subgoals if s.action != "NoOp")

    def annotation(self, repeat_idx: int) -> Annotation:
        for a in self.annotations:
            if a.repeat_idx == repeat_idx:
                return a
        raise KeyError(repeat_idx)
