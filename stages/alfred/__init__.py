"""Reading ALFRED json_2.1.0 (real or generated) into typed records; ``mtrack prepare`` builds tables."""

from stages.alfred.reader import (
    AlfredRoot,
    TrajectoryError,
    iter_split,
    load_trajectory,
    locate,
    parse_trajectory,
    read_splits,
    split_tasks,
)
from stages.alfred.records import (
    TASK_TYPES,
    Annotation,
    LowAction,
    ObjectPose,
    PddlParams,
    SceneSpec,
    Subgoal,
    Trajectory,
)

__all__ = [
    "TASK_TYPES", "AlfredRoot", "Annotation", "LowAction", "ObjectPose", "PddlParams", "SceneSpec",
    "Subgoal", "Trajectory", "TrajectoryError", "iter_split", "load_trajectory", "locate",
    "parse_trajectory", "read_splits", "split_tasks",
]
