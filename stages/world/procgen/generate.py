"""The generator's entry point: floor plans, tasks, language, ALFRED files, and replay checks.

``generate(params, out_dir)`` writes an ALFRED root (json_2.1.0/<split>/<task>/<trial>/
traj_data.json, layouts/FloorPlanN-{layout.npy,objects.json,openable.json}, splits/oct21.json)
and ``procgen.json`` (schema ``generate.summary/v1``: params, counts, floor plans per split and
the replay figures).
Every random choice comes from a generator seeded by (seed, split, task index, attempt), so the
same seed gives the same bytes. With ``validate="world"`` each task is replayed in the world's
Simulator and a failing task is replaced by a fresh draw.
"""

from __future__ import annotations

import functools
import io
import json
import os
import random
import shutil
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from stages.artifacts import atomic_path, write_json
from stages.errors import MtrackError
from stages.progress import track
from stages.world.procgen import vocab as V
from stages.world.procgen.geometry import AGENT_Y
from stages.world.procgen.language import annotate
from stages.world.procgen.params import GenerateParams
from stages.world.procgen.rooms import FloorPlan, generate_floor_plan
from stages.world.procgen.tasks import PlanError, PlannedTask, TaskSpec, plan_task, sample_spec

SPLITS = ("train", "valid_seen", "valid_unseen")
# ALFRED's train mix of task types (share of trajectories), used as sampling weights.
TYPE_WEIGHTS = {
    "pick_and_place_simple": 0.16, "pick_two_obj_and_place": 0.13, "look_at_obj_in_light": 0.10,
    "pick_clean_then_place_in_recep": 0.15, "pick_heat_then_place_in_recep": 0.15,
    "pick_cool_then_place_in_recep": 0.16, "pick_and_place_with_movable_recep": 0.15,
}
ROOMS_FOR = {
    "pick_heat_then_place_in_recep": (V.KITCHEN,), "pick_cool_then_place_in_recep": (V.KITCHEN,),
    "pick_clean_then_place_in_recep": (V.KITCHEN, V.BATHROOM),
    "look_at_obj_in_light": (V.LIVING, V.BEDROOM),
    "pick_and_place_with_movable_recep": (V.KITCHEN, V.LIVING, V.BEDROOM),
}
SLICE_TYPES = {"pick_and_place_simple", "pick_two_obj_and_place", "pick_clean_then_place_in_recep",
               "pick_heat_then_place_in_recep", "pick_cool_then_place_in_recep", "pick_and_place_with_movable_recep"}


@dataclass
class GeneratedInfo:
    """What was written: counts per split, floor plans per split, and replay figures."""

    out_dir: Path
    counts: dict[str, int]
    floor_plans: dict[str, list[str]]
    replayed: dict[str, int] = field(default_factory=dict)
    replay_success: dict[str, int] = field(default_factory=dict)
    replaced: int = 0
    validate: str = "world"


def _dumps(doc: object) -> bytes:
    return json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()


def _write_bytes(path: Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def floor_plans(params: GenerateParams) -> dict[str, list[FloorPlan]]:
    """Train (also valid_seen) and unseen floor plans of every room kind."""
    seen, unseen = [], []
    for kind in V.ROOM_KINDS:
        for i in range(1, params.train_floor_plans + 1):
            seen.append(generate_floor_plan(kind, i, params.seed))
        for i in range(params.train_floor_plans + 1, params.train_floor_plans + params.unseen_floor_plans + 1):
            unseen.append(generate_floor_plan(kind, i, params.seed))
    return {"train": seen, "valid_seen": seen, "valid_unseen": unseen}


def _trial_name(rng: random.Random) -> str:
    day = rng.randint(1, 28)
    return (f"trial_T201909{day:02d}_{rng.randint(0, 23):02d}{rng.randint(0, 59):02d}{rng.randint(0, 59):02d}"
            f"_{rng.randint(0, 999999):06d}")


def draw_task(params: GenerateParams, split: str, index: int, attempt: int,
              fps: list[FloorPlan]) -> tuple[FloorPlan, str, dict] | None:
    """One task of ``split``: (floor plan, task key, traj_data document), or None when this
    attempt's draw cannot be planned. A pure function of (params, split, index, attempt)."""
    rng = random.Random(f"task:{params.seed}:{split}:{index}:{attempt}")
    types = list(TYPE_WEIGHTS)
    # The type is fixed per task index (so that types that are harder to plan keep their share);
    # only after many failed draws does the index get another type.
    trng = random.Random(f"tasktype:{params.seed}:{split}:{index}:{attempt // 40}")
    task_type = trng.choices(types, weights=[TYPE_WEIGHTS[t] for t in types])[0]
    kinds = ROOMS_FOR.get(task_type, V.ROOM_KINDS)
    cands = [fp for fp in fps if fp.kind in kinds]
    fp = rng.choice(cands)
    sliced = task_type in SLICE_TYPES and fp.kind == V.KITCHEN and rng.random() < params.sliced_fraction * 2
    try:
        spec = sample_spec(fp, task_type, rng, sliced)
        task = plan_task(fp, spec, rng, params.objects_per_task)
    except PlanError:
        return None
    trial = _trial_name(rng)
    key = f"{spec.dir_name(fp.scene_num)}/{trial}"
    return fp, key, trajectory_doc(task, fp, trial, rng, params.annotations)


MAX_DRAWS = 200


def draw_from(params: GenerateParams, split: str, index: int, attempt: int,
              fps: list[FloorPlan]) -> tuple[int, str, str, dict]:
    """The first plannable draw at or after ``attempt``: (attempt, floor plan name, key, doc)."""
    for a in range(attempt, MAX_DRAWS):
        got = draw_task(params, split, index, a, fps)
        if got is not None:
            fp, key, doc = got
            return a, fp.name, key, doc
    raise MtrackError(f"could not generate task {index} of {split} in {MAX_DRAWS} draws (seed {params.seed})")


@functools.lru_cache(maxsize=4)
def _cached_floor_plans(params_key: tuple) -> dict[str, list[FloorPlan]]:
    return floor_plans(GenerateParams(**dict(params_key)))


def _draw_chunk(params_key: tuple, split: str, indices: list[int]) -> list[tuple[int, str, str, dict]]:
    """Draw the tasks ``indices`` of ``split`` (in a worker process: floor plans rebuilt once)."""
    params = GenerateParams(**dict(params_key))
    fps = _cached_floor_plans(params_key)[split]
    return [draw_from(params, split, i, 0, fps) for i in indices]


def _draw_all(params: GenerateParams, split: str, n: int, fps: list[FloorPlan]) -> list[tuple[int, str, str, dict]]:
    """First draws of tasks 0..n-1 of ``split``, in ``params.workers`` processes."""
    if params.workers <= 1 or n < 40:
        return [draw_from(params, split, i, 0, fps) for i in track(range(n), f"generate {split}")]
    from stages.workers import process_pool

    key = tuple(sorted(asdict(params).items()))
    step = max(10, n // (params.workers * 4))
    chunks = [list(range(k, min(n, k + step))) for k in range(0, n, step)]
    out: list[tuple[int, str, str, dict]] = []
    with process_pool(params.workers) as ex:
        for res in track(ex.map(_draw_chunk, [key] * len(chunks), [split] * len(chunks), chunks),
                         f"generate {split}", total=len(chunks)):
            out.extend(res)
    return out


def trajectory_doc(task: PlannedTask, fp: FloorPlan, trial: str, rng: random.Random, n_ann: int) -> dict:
    """The traj_data.json document of a planned task, field by field as ALFRED's."""
    s: TaskSpec = task.spec
    poses = [{"objectName": m.name, "position": {"x": m.pos[0], "y": m.pos[1], "z": m.pos[2]},
              "rotation": {"x": 0.0, "y": m.rot_y, "z": 0.0}} for m in task.objects]
    return {
        "pddl_params": {"mrecep_target": s.mrecep_target, "object_sliced": s.object_sliced,
                        "object_target": s.object_target, "parent_target": s.parent_target,
                        "toggle_target": s.toggle_target},
        "plan": {"high_pddl": task.plan.high, "low_actions": task.plan.low},
        # ALFRED starts many cleaning tasks with dirty dishes (dirty_and_empty)
        "scene": {"dirty_and_empty": s.task_type == "pick_clean_then_place_in_recep" and rng.random() < 0.5,
                  "floor_plan": fp.name,
                  "init_action": {"action": "TeleportFull", "horizon": task.start.horizon, "rotateOnTeleport": True,
                                  "rotation": task.start.rotation, "x": task.start.x, "y": AGENT_Y,
                                  "z": task.start.z},
                  "object_poses": poses, "object_toggles": task.toggles,
                  "random_seed": rng.getrandbits(31), "scene_num": fp.scene_num},
        "task_id": trial,
        "task_type": s.task_type,
        "turk_annotations": {"anns": annotate(task, rng, n_ann)},
    }


def write_layouts(out_dir: Path, fps: list[FloorPlan], movable_types: dict[str, set[str]]) -> None:
    lay = out_dir / "layouts"
    for fp in fps:
        buf = io.BytesIO()
        np.save(buf, fp.layout_array())
        _write_bytes(lay / f"{fp.name}-layout.npy", buf.getvalue())
        _write_bytes(lay / f"{fp.name}-objects.json", _dumps(fp.objects_json(movable_types.get(fp.name, set()))))
        _write_bytes(lay / f"{fp.name}-openable.json", _dumps(fp.openable_json()))


def _replay_chunk(out_dir: Path, jobs: list[tuple[str, int, str, str]]) -> list[bool]:
    """Replay jobs (split, index, task key, floor plan) with one shared renderer (its ray tables
    and textures are built once)."""
    import warnings

    from stages.alfred.reader import load_trajectory
    from stages.world import Renderer, replay_trajectory

    renderer = Renderer(width=300, height=300, fov=60.0)
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for split, _, key, _ in jobs:
            traj = load_trajectory(out_dir / "json_2.1.0" / split / key / "traj_data.json", split, key)
            out.append(replay_trajectory(traj, out_dir, renderer=renderer).success)
    return out


def _replay_all(out_dir: Path, jobs: list[tuple[str, int, str, str]], workers: int) -> list[bool]:
    """Replay every job; in ``workers`` processes, one floor plan's tasks per chunk so that each
    process builds a floor plan once."""
    order = sorted(range(len(jobs)), key=lambda k: (jobs[k][3], k))
    chunks: list[list[int]] = []
    for k in order:
        if not chunks or jobs[chunks[-1][0]][3] != jobs[k][3] or len(chunks[-1]) >= 40:
            chunks.append([])
        chunks[-1].append(k)
    results: list[bool] = [False] * len(jobs)
    if workers <= 1:
        for c in track(chunks, "replay"):
            for k, ok in zip(c, _replay_chunk(out_dir, [jobs[k] for k in c]), strict=True):
                results[k] = ok
        return results
    from stages.workers import process_pool

    with process_pool(workers) as ex:
        futs = [(c, ex.submit(_replay_chunk, out_dir, [jobs[k] for k in c])) for c in chunks]
        for c, f in track(futs, "replay"):
            for k, ok in zip(c, f.result(), strict=True):
                results[k] = ok
    return results


def _clear_world_caches() -> None:
    from stages.world import reconstruct

    reconstruct.floor_plan_index.cache_clear()
    reconstruct._static_objects.cache_clear()


# What a generated root consists of; procgen.json, its mark, is replaced last.
WORLD_ENTRIES = ("json_2.1.0", "layouts", "splits")
MARK = "procgen.json"
STAGING_PREFIX = ".generate-"


def generate(params: GenerateParams, out_dir: str | Path) -> GeneratedInfo:
    """Write a generated ALFRED root into ``out_dir``, replacing a previous one there whole.

    The world is generated (and replay-checked) in a staging folder inside ``out_dir`` and swapped in
    only when complete, so an interrupted run leaves the old world as it was.
    """
    out_dir = Path(out_dir)
    if params.validate not in ("world", "geometry"):
        raise MtrackError(f"params.yaml: field 'generate.validate' must be 'world' or 'geometry', got '{params.validate}'")
    if (out_dir / "json_2.1.0").exists() and not (out_dir / MARK).exists():
        # never wipe a real ALFRED copy: only a root this generator wrote (it has procgen.json)
        raise MtrackError(f"{out_dir}: holds a json_2.1.0/ that was not generated here (no procgen.json); "
                          "refusing to overwrite it, choose another --out")
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob(f"{STAGING_PREFIX}*"):  # left by a run that was killed
        shutil.rmtree(stale, ignore_errors=True)
    staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out_dir))
    try:
        info = _generate_into(params, staging)
        _swap_in(staging, out_dir)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        _clear_world_caches()  # they are keyed by the staging folder's paths
    info.out_dir = out_dir
    return info


def _swap_in(staging: Path, out_dir: Path) -> None:
    """Replace ``out_dir``'s world (and the prepare tables made from it) by the one in ``staging``.

    Everything old is moved aside first, the new entries are renamed in, procgen.json last; renames
    within one file system, so a reader sees the old world or the new one, not a mix of the two.
    """
    from stages.alfred.prepare import SCHEMAS

    old = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}old-", dir=out_dir))
    derived = [f"{name}.parquet" for name in SCHEMAS] + ["summary.json"]  # describe the old world
    for name in (*WORLD_ENTRIES, *derived):
        if (out_dir / name).exists():
            os.replace(out_dir / name, old / name)
    for name in (*WORLD_ENTRIES, MARK):
        os.replace(staging / name, out_dir / name)
    shutil.rmtree(old, ignore_errors=True)


def _generate_into(params: GenerateParams, out_dir: Path) -> GeneratedInfo:
    """Generate the world into the empty folder ``out_dir``."""
    fps_by_split = floor_plans(params)
    counts = {"train": params.n_train, "valid_seen": params.n_valid, "valid_unseen": params.n_valid}
    # per split: index -> (key, doc, fp)
    chosen: dict[str, dict[int, tuple[str, dict, FloorPlan]]] = {s: {} for s in SPLITS}
    attempts: dict[tuple[str, int], int] = {}
    taken: set[str] = set()
    seen_dirs: set[str] = set()

    fp_by_name = {fp.name: fp for fps in fps_by_split.values() for fp in fps}

    def accept(split: str, index: int, drawn: tuple[int, str, str, dict]) -> None:
        """Take the first draw that is new (and, for valid_seen, a task dir train does not have)."""
        a, fp_name, key, doc = drawn
        while key in taken or (split == "valid_seen" and key.split("/")[0] in seen_dirs):
            a, fp_name, key, doc = draw_from(params, split, index, a + 1, fps_by_split[split])
        attempts[(split, index)] = a + 1
        taken.add(key)
        if split == "train":
            seen_dirs.add(key.split("/")[0])
        chosen[split][index] = (key, doc, fp_by_name[fp_name])

    def fill(split: str, index: int) -> None:
        accept(split, index, draw_from(params, split, index, attempts[(split, index)], fps_by_split[split]))

    for split in SPLITS:
        for i, drawn in enumerate(_draw_all(params, split, counts[split], fps_by_split[split])):
            accept(split, i, drawn)

    def write_all() -> None:
        movable: dict[str, set[str]] = {}
        for split in SPLITS:
            for _key, doc, fp in chosen[split].values():
                movable.setdefault(fp.name, set()).update(p["objectName"].split("_")[0] for p in doc["scene"]["object_poses"])
        all_fps = {fp.name: fp for fps in fps_by_split.values() for fp in fps}
        write_layouts(out_dir, list(all_fps.values()), movable)
        splits_doc = {}
        for split in SPLITS:
            entries = []
            for i in sorted(chosen[split]):
                key, doc, fp = chosen[split][i]
                _write_bytes(out_dir / "json_2.1.0" / split / key / "traj_data.json", _dumps(doc))
                entries += [{"repeat_idx": r, "task": key} for r in range(len(doc["turk_annotations"]["anns"]))]
            splits_doc[split] = entries
        _write_bytes(out_dir / "splits" / "oct21.json", json.dumps(splits_doc, indent=1, sort_keys=True).encode())

    write_all()
    info = GeneratedInfo(out_dir, counts, {s: sorted({fp.name for fp in fps_by_split[s]}) for s in SPLITS},
                         validate=params.validate)
    if params.validate == "world":
        dirty: set[str] | None = None
        ok_total = dict.fromkeys(SPLITS, 0)
        for _round in range(params.max_attempts):
            _clear_world_caches()
            failed = []
            ok = dict.fromkeys(SPLITS, 0)
            # a floor plan's scene depends on all its trajectories: replay every task of the floor
            # plans that changed (all of them in the first round)
            jobs = [(split, i, chosen[split][i][0], chosen[split][i][2].name) for split in SPLITS
                    for i in sorted(chosen[split]) if dirty is None or chosen[split][i][2].name in dirty]
            for (split, i, _, _), success in zip(jobs, _replay_all(out_dir, jobs, params.workers), strict=True):
                if success:
                    ok[split] += 1
                else:
                    failed.append((split, i))
            if dirty is None:
                ok_total = ok
            else:  # tasks of untouched floor plans keep their earlier result (success)
                ok_total = {s: ok[s] + sum(1 for i in chosen[s] if chosen[s][i][2].name not in dirty) for s in SPLITS}
            info.replayed = {s: len(chosen[s]) for s in SPLITS}
            info.replay_success = ok_total
            if not failed:
                break
            dirty = {chosen[split][i][2].name for split, i in failed}
            for split, i in failed:
                key = chosen[split].pop(i)[0]
                taken.discard(key)
                info.replaced += 1
                fill(split, i)
                dirty.add(chosen[split][i][2].name)
            shutil.rmtree(out_dir / "json_2.1.0")
            write_all()
        else:
            raise MtrackError(f"{out_dir}: {len(failed)} generated tasks still fail replay after "
                              f"{params.max_attempts} rounds (field 'generate.max_attempts')")
    # everything that determines the data (workers only changes how fast it is checked)
    summary = {"params": {k: v for k, v in asdict(params).items() if k != "workers"}, "counts": info.counts, "floor_plans": info.floor_plans,
               "validate": info.validate, "replayed": info.replayed, "replay_success": info.replay_success,
               "replaced": info.replaced}
    write_json(summary, out_dir / MARK, "generate.summary")
    return info
