"""Read an ALFRED json_2.1.0 root into :mod:`stages.alfred.records`.

A root is a directory holding ``json_2.1.0/<split>/<task>/<trial>/traj_data.json`` (or the split
directories directly), optionally ``splits/oct21.json`` and ``layouts/``. Annotations are resolved
the way ALFRED's splits file does it: an entry ``{"task": ..., "repeat_idx": r}`` selects
``turk_annotations.anns[r]`` of that trajectory.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stages.alfred.records import (
    KNOWN_ANN,
    KNOWN_PLAN,
    KNOWN_SCENE,
    KNOWN_TOP,
    TASK_TYPES,
    Annotation,
    LowAction,
    ObjectPose,
    PddlParams,
    SceneSpec,
    Subgoal,
    Trajectory,
)
from stages.errors import MtrackError

SPLITS = ("train", "valid_seen", "valid_unseen", "tests_seen", "tests_unseen")
DEFAULT_SPLITS_FILE = "splits/oct21.json"


class TrajectoryError(MtrackError):
    """A traj_data.json that cannot be read; the message names the file and the field."""

    def __init__(self, path: str | os.PathLike, field: str, problem: str):
        self.path = os.fspath(path)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.path}: field '{field}': {problem}")


@dataclass(frozen=True)
class AlfredRoot:
    """Where the parts of an ALFRED copy live."""

    root: Path
    json_dir: Path
    splits_file: Path | None
    layouts_dir: Path | None

    def split_dir(self, split: str) -> Path:
        return self.json_dir / split

    def traj_path(self, split: str, task: str) -> Path:
        return self.json_dir / split / task / "traj_data.json"


def locate(root: str | os.PathLike, splits_file: str | os.PathLike | None = None,
           layouts_dir: str | os.PathLike | None = None) -> AlfredRoot:
    """Find json_2.1.0, the splits file and layouts under ``root``; raise if it is not an ALFRED root."""
    root = Path(root)
    if not root.is_dir():
        raise MtrackError(f"{root}: not a directory (expected an ALFRED root holding json_2.1.0/)")
    if (root / "json_2.1.0").is_dir():
        json_dir = root / "json_2.1.0"
    elif any((root / s).is_dir() for s in SPLITS):
        json_dir = root
    else:
        raise MtrackError(
            f"{root}: not a json_2.1.0 root (no json_2.1.0/ directory and no split directories "
            f"{', '.join(SPLITS[:3])})"
        )
    if splits_file is not None:
        sf: Path | None = Path(splits_file)
        if not sf.is_file():
            raise MtrackError(f"{sf}: splits file not found")
    else:
        cand = root / DEFAULT_SPLITS_FILE
        sf = cand if cand.is_file() else None
    if layouts_dir is not None:
        ld: Path | None = Path(layouts_dir)
        if not ld.is_dir():
            raise MtrackError(f"{ld}: layouts directory not found")
    else:
        ld = root / "layouts" if (root / "layouts").is_dir() else None
    return AlfredRoot(root=root, json_dir=json_dir, splits_file=sf, layouts_dir=ld)


def read_splits(path: str | os.PathLike, splits: Sequence[str] | None = None) -> dict[str, list[tuple[str, int]]]:
    """Read a splits file into ``{split: [(task, repeat_idx), ...]}``, checking split names."""
    from stages.artifacts import read_json_file  # pandas and pyarrow: only once a splits file is read

    path = Path(path)
    doc = read_json_file(path)
    if not isinstance(doc, dict):
        raise MtrackError(f"{path}: expected a mapping of split name to entries")
    if splits is not None:
        unknown = [s for s in splits if s not in doc]
        if unknown:
            raise MtrackError(f"{path}: unknown split '{unknown[0]}' (the file has {', '.join(sorted(doc))})")
    out: dict[str, list[tuple[str, int]]] = {}
    for name, entries in doc.items():
        if splits is not None and name not in splits:
            continue
        if not isinstance(entries, list):
            raise MtrackError(f"{path}: split '{name}' must be a list")
        rows = []
        for i, e in enumerate(entries):
            try:
                rows.append((str(e["task"]), int(e["repeat_idx"])))
            except (KeyError, TypeError, ValueError, OverflowError) as exc:
                raise MtrackError(f"{path}: field '{name}[{i}]' needs 'task' and an integer 'repeat_idx'") from exc
        out[name] = rows
    return out


# --- parsing one file ---------------------------------------------------------------------

def _get(d: Any, key: str, typ: type | tuple[type, ...], path: str, where: str) -> Any:
    if not isinstance(d, dict):
        raise TrajectoryError(path, where.rsplit(".", 1)[0] if "." in where else where, "expected an object")
    if key not in d:
        raise TrajectoryError(path, where, "missing")
    v = d[key]
    if typ is float and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    if not isinstance(v, typ) or (typ is int and isinstance(v, bool)):
        name = typ.__name__ if isinstance(typ, type) else "/".join(t.__name__ for t in typ)
        raise TrajectoryError(path, where, f"expected {name}, got {type(v).__name__}")
    return v


def _opt_str(d: dict[str, Any], key: str, path: str, where: str) -> str | None:
    v = d.get(key)
    if v is not None and not isinstance(v, str):
        raise TrajectoryError(path, where, f"expected str, got {type(v).__name__}")
    return v


def _ints(v: Any, n: int, path: str, where: str) -> tuple[int, ...] | None:
    if v is None:
        return None
    if not isinstance(v, list) or len(v) != n or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v):
        raise TrajectoryError(path, where, f"expected a list of {n} numbers")
    return tuple(int(x) for x in v)


def _xyz(d: Any, path: str, where: str) -> tuple[float, float, float]:
    return tuple(float(_get(d, k, (int, float), path, f"{where}.{k}")) for k in ("x", "y", "z"))  # type: ignore[return-value]


def parse_trajectory(doc: Any, path: str | os.PathLike, split: str, task: str) -> Trajectory:
    """Turn one parsed traj_data.json into a :class:`Trajectory`, validating required fields."""
    p = os.fspath(path)
    if not isinstance(doc, dict):
        raise TrajectoryError(p, "<root>", "expected a JSON object")
    unknown = sorted(set(doc) - KNOWN_TOP)
    task_id = _get(doc, "task_id", str, p, "task_id")
    task_type = _get(doc, "task_type", str, p, "task_type")
    if task_type not in TASK_TYPES:
        raise TrajectoryError(p, "task_type", f"unknown task type '{task_type}'")

    pp = _get(doc, "pddl_params", dict, p, "pddl_params")
    pddl = PddlParams(
        object_target=_get(pp, "object_target", str, p, "pddl_params.object_target"),
        parent_target=_get(pp, "parent_target", str, p, "pddl_params.parent_target"),
        toggle_target=_get(pp, "toggle_target", str, p, "pddl_params.toggle_target"),
        mrecep_target=_get(pp, "mrecep_target", str, p, "pddl_params.mrecep_target"),
        object_sliced=bool(_get(pp, "object_sliced", (bool, int), p, "pddl_params.object_sliced")),
    )

    sc = _get(doc, "scene", dict, p, "scene")
    unknown += [f"scene.{k}" for k in sorted(set(sc) - KNOWN_SCENE)]
    init = _get(sc, "init_action", dict, p, "scene.init_action")
    for k in ("x", "y", "z", "rotation", "horizon"):
        _get(init, k, (int, float), p, f"scene.init_action.{k}")
    poses = []
    for i, op in enumerate(_get(sc, "object_poses", list, p, "scene.object_poses")):
        w = f"scene.object_poses[{i}]"
        poses.append(ObjectPose(
            object_name=_get(op, "objectName", str, p, f"{w}.objectName"),
            position=_xyz(_get(op, "position", dict, p, f"{w}.position"), p, f"{w}.position"),
            rotation=_xyz(_get(op, "rotation", dict, p, f"{w}.rotation"), p, f"{w}.rotation"),
        ))
    toggles = _get(sc, "object_toggles", list, p, "scene.object_toggles")
    floor_plan = _get(sc, "floor_plan", str, p, "scene.floor_plan")
    scene_num = _get(sc, "scene_num", int, p, "scene.scene_num")
    seed = sc.get("random_seed")
    scene = SceneSpec(
        floor_plan=floor_plan,
        scene_num=scene_num,
        init_action=dict(init),
        object_poses=tuple(poses),
        object_toggles=tuple(dict(t) for t in toggles if isinstance(t, dict)),
        dirty_and_empty=bool(sc.get("dirty_and_empty", False)),
        random_seed=int(seed) if isinstance(seed, int | float) else None,
    )

    plan = _get(doc, "plan", dict, p, "plan")
    unknown += [f"plan.{k}" for k in sorted(set(plan) - KNOWN_PLAN)]
    subgoals = []
    for i, h in enumerate(_get(plan, "high_pddl", list, p, "plan.high_pddl")):
        w = f"plan.high_pddl[{i}]"
        da = _get(h, "discrete_action", dict, p, f"{w}.discrete_action")
        args = _get(da, "args", list, p, f"{w}.discrete_action.args")
        pa_ = _get(h, "planner_action", dict, p, f"{w}.planner_action")
        for key in ("objectId", "receptacleObjectId"):  # they become string columns and scene lookups
            _opt_str(pa_, key, p, f"{w}.planner_action.{key}")
        subgoals.append(Subgoal(
            high_idx=_get(h, "high_idx", int, p, f"{w}.high_idx"),
            action=_get(da, "action", str, p, f"{w}.discrete_action.action"),
            args=tuple(str(a) for a in args),
            planner_action=dict(pa_),
        ))
    if not subgoals:
        raise TrajectoryError(p, "plan.high_pddl", "empty")
    lows = []
    n_high = len(subgoals)
    for i, a in enumerate(_get(plan, "low_actions", list, p, "plan.low_actions")):
        w = f"plan.low_actions[{i}]"
        api = _get(a, "api_action", dict, p, f"{w}.api_action")
        da = _get(a, "discrete_action", dict, p, f"{w}.discrete_action")
        dargs = da.get("args") or {}
        hi = _get(a, "high_idx", int, p, f"{w}.high_idx")
        if not 0 <= hi < n_high:
            raise TrajectoryError(p, f"{w}.high_idx", f"{hi} is outside high_pddl (0..{n_high - 1})")
        bbox = _ints(dargs.get("bbox") if isinstance(dargs, dict) else None, 4, p, f"{w}.discrete_action.args.bbox")
        point = _ints(dargs.get("point") if isinstance(dargs, dict) else None, 2, p, f"{w}.discrete_action.args.point")
        lows.append(LowAction(
            high_idx=hi,
            action=_get(api, "action", str, p, f"{w}.api_action.action"),
            discrete=_get(da, "action", str, p, f"{w}.discrete_action.action"),
            object_id=_opt_str(api, "objectId", p, f"{w}.api_action.objectId"),
            receptacle_object_id=_opt_str(api, "receptacleObjectId", p, f"{w}.api_action.receptacleObjectId"),
            bbox=bbox,  # type: ignore[arg-type]
            point=point,  # type: ignore[arg-type]
            mask=dargs.get("mask") if isinstance(dargs, dict) else None,
            api=dict(api),
        ))
    if not lows:
        raise TrajectoryError(p, "plan.low_actions", "empty")

    ta = _get(doc, "turk_annotations", dict, p, "turk_annotations")
    anns = []
    for i, an in enumerate(_get(ta, "anns", list, p, "turk_annotations.anns")):
        w = f"turk_annotations.anns[{i}]"
        if isinstance(an, dict):
            unknown += [f"{w}.{k}" for k in sorted(set(an) - KNOWN_ANN)]
        descs = _get(an, "high_descs", list, p, f"{w}.high_descs")
        for j, s in enumerate(descs):
            if not isinstance(s, str):
                raise TrajectoryError(p, f"{w}.high_descs[{j}]", f"expected str, got {type(s).__name__}")
        votes = an.get("votes", [])
        anns.append(Annotation(
            repeat_idx=i,
            task_desc=_get(an, "task_desc", str, p, f"{w}.task_desc"),
            high_descs=tuple(descs),
            assignment_id=str(an.get("assignment_id", "")),
            votes=tuple(int(v) for v in votes if isinstance(v, int | float)) if isinstance(votes, list) else (),
        ))
    if not anns:
        raise TrajectoryError(p, "turk_annotations.anns", "empty")

    images = doc.get("images")
    return Trajectory(
        task=task,
        task_id=task_id,
        split=split,
        task_type=task_type,
        pddl=pddl,
        scene=scene,
        subgoals=tuple(subgoals),
        low_actions=tuple(lows),
        annotations=tuple(anns),
        path=p,
        n_images=len(images) if isinstance(images, list) else None,
        unknown_fields=tuple(unknown),
    )


def load_trajectory(path: str | os.PathLike, split: str = "", task: str | None = None) -> Trajectory:
    """Read and parse one traj_data.json file."""
    path = Path(path)
    if task is None:
        task = f"{path.parent.parent.name}/{path.parent.name}"
    try:
        text = path.read_bytes()
    except FileNotFoundError as exc:
        raise TrajectoryError(path, "<file>", "not found") from exc
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        where = f"line {exc.lineno}: {exc.msg}" if isinstance(exc, json.JSONDecodeError) else str(exc)
        raise TrajectoryError(path, "<file>", f"malformed JSON ({where})") from exc
    try:
        return parse_trajectory(doc, path, split, task)
    except TrajectoryError:
        raise
    except (TypeError, ValueError, AttributeError, KeyError) as exc:  # a shape no check above foresaw
        raise TrajectoryError(path, "<structure>", f"malformed ({type(exc).__name__}: {exc})") from exc


def split_tasks(root: AlfredRoot, split: str) -> list[str]:
    """Trajectory keys ``<task>/<trial>`` of a split: from the splits file where there is one."""
    if root.splits_file is not None:
        entries = read_splits(root.splits_file, [split])[split]
        seen: dict[str, None] = {}
        for task, _ in entries:
            seen.setdefault(task, None)
        return list(seen)
    d = root.split_dir(split)
    if not d.is_dir():
        raise MtrackError(f"{d}: split directory not found")
    return sorted(f"{p.parent.parent.name}/{p.parent.name}" for p in d.glob("*/*/traj_data.json"))


def iter_split(root: AlfredRoot, split: str) -> Iterator[Trajectory]:
    """Yield every trajectory of a split in the splits file's order (errors propagate)."""
    for task in split_tasks(root, split):
        yield load_trajectory(root.traj_path(split, task), split, task)
