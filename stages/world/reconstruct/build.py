"""Assembling a scene: the floor plan's fixtures by :data:`FIXTURE_RULES` (cached), then one trajectory's
objects and states by :data:`SCENE_RULES`."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from pathlib import Path

from stages.alfred.reader import locate
from stages.alfred.records import Trajectory
from stages.errors import MtrackError
from stages.world.reconstruct import clearance, fixtures, movables, placement, sight_lines
from stages.world.reconstruct.boxes import _copy_obj
from stages.world.reconstruct.index import DEFAULT_AGENT_Y, FloorPlanIndex, floor_plan_index, layout_stamp
from stages.world.reconstruct.rules import Rule, apply_rules
from stages.world.scene import GRID, AgentPose, Scene, WorldObject

WALL_GAP = 0.05  # the walls stand this far past every object


@dataclass
class FixtureContext:
    """What the fixture rules read (the floor plan's index, a task whose sight lines are left out) and add to."""

    index: FloorPlanIndex
    leave_out: str | None = None
    problems: list[str] = field(default_factory=list)
    aliases: dict[str, str] = field(default_factory=dict)  # merged duplicate ids -> the id kept


@dataclass
class SceneContext:
    """What the scene rules read (the trajectory, the floor plan's aliases, whether its own sight lines cut) and add to."""

    traj: Trajectory
    aliases: dict[str, str]
    own_sight_lines: bool = True
    warnings: list[str] = field(default_factory=list)


# The floor plan's fixtures, in order: placed at their ids, merged, fitted to each other, then cut
# back along the experts' lines of sight.
FIXTURE_RULES: tuple[Rule, ...] = (
    Rule(fixtures.place_fixtures_at_their_ids, needs=("index", "problems")),
    Rule(fixtures.basins_imply_their_sinks, needs=("index",)),
    Rule(fixtures.report_unknown_types, needs=("index", "problems")),
    Rule(fixtures.merge_duplicate_ids, needs=("index", "aliases")),
    Rule(fixtures.separate_same_type_fixtures),
    Rule(fixtures.long_surfaces_reach_where_experts_used_them, needs=("index",)),
    Rule(fixtures.cut_sinks_out_of_counters),
    Rule(fixtures.end_cabinets_below_basins),
    Rule(fixtures.open_up_furniture_with_drawers),
    Rule(fixtures.stand_burners_on_counters),
    Rule(fixtures.stand_appliances_on_surfaces),
    Rule(fixtures.stand_faucets_on_sinks),
    Rule(sight_lines.clear_expert_sight_lines, needs=("index", "leave_out")),
    Rule(sight_lines.clear_fixture_sight_lines, needs=("index",)),
    Rule(fixtures.no_inverted_boxes),
    Rule(fixtures.number_fixture_appearances),
)

# One trajectory's scene, in order, on a copy of its floor plan's fixtures: its objects and states,
# where they rest and what holds them, then furniture cleared around them.
SCENE_RULES: tuple[Rule, ...] = (
    Rule(movables.add_posed_objects, needs=("traj", "warnings")),
    Rule(movables.add_what_the_actions_name, needs=("traj", "aliases", "warnings")),
    Rule(movables.open_what_starts_open),
    Rule(movables.apply_object_toggles, needs=("traj",)),
    Rule(movables.dirty_what_can_be_dirty, needs=("traj",)),
    Rule(placement.lift_above_floor),
    Rule(placement.grow_tubs_to_what_lies_at_their_floor),
    Rule(placement.infer_containment),
    Rule(placement.lower_containers_to_contents),
    Rule(placement.free_what_is_taken_from_closed, needs=("traj", "aliases")),
    Rule(placement.separate_overlapping_movables),
    Rule(sight_lines.clear_trajectory_sight_lines, needs=("traj", "aliases"), when="own_sight_lines"),
    Rule(clearance.clear_furniture_from_objects),
    Rule(clearance.open_tables_above_what_stands_under),
    Rule(placement.basins_hold_what_lies_in_sinks),
    Rule(placement.settle_unsupported),
)


@functools.lru_cache(maxsize=64)
def _static_objects(json_dir: str, layouts_dir: str, floor_plan: str, scene_num: int,
                    leave_out: str | None = None,
                    stamp: tuple = ()) -> tuple[dict[str, WorldObject], tuple[str, ...], dict[str, str]]:
    """The floor plan's fixtures, its problems and its aliases; ``leave_out``: a task_id whose sight lines are not used."""
    ctx = FixtureContext(floor_plan_index(json_dir, layouts_dir, floor_plan, scene_num, stamp), leave_out)
    objs: dict[str, WorldObject] = {}
    apply_rules(FIXTURE_RULES, objs, ctx)
    return objs, tuple(ctx.problems), ctx.aliases


def _resolve_root(alfred_root: str | os.PathLike | None, traj: Trajectory) -> tuple[Path, Path]:
    """The json_2.1.0 and layouts directories of the ALFRED root (by default the one ``traj`` lies in)."""
    if alfred_root is None:
        # traj_data.json lives at <root>/json_2.1.0/<split>/<task>/<trial>/traj_data.json
        alfred_root = Path(traj.path).parents[4]
    root = locate(alfred_root)
    if root.layouts_dir is None:
        raise MtrackError(f"{root.root}: no layouts/ directory (needed for floor plan '{traj.scene.floor_plan}')")
    return root.json_dir, root.layouts_dir


def load_alfred_scene(traj: Trajectory, alfred_root: str | os.PathLike | None = None,
                      own_sight_lines: bool = True) -> Scene:
    """The scene of ``traj``: its floor plan (cached) with its own objects, toggles and start pose.

    ``own_sight_lines=False`` builds it without the lines of sight of ``traj``'s own expert (only
    the other trajectories' cut the floor plan's boxes, and none cut its movables): a leave-one-out
    scene, to measure how far the reconstruction holds for a trajectory it has not seen.
    """
    json_dir, layouts_dir = _resolve_root(alfred_root, traj)
    fp = traj.scene.floor_plan
    stamp = layout_stamp(layouts_dir, fp)
    idx = floor_plan_index(str(json_dir), str(layouts_dir), fp, traj.scene.scene_num, stamp)
    leave_out = None if own_sight_lines else traj.task_id
    statics, problems, aliases = _static_objects(str(json_dir), str(layouts_dir), fp, traj.scene.scene_num, leave_out,
                                                 stamp)
    objects = {k: _copy_obj(v) for k, v in statics.items()}
    ctx = SceneContext(traj, aliases, own_sight_lines, list(problems))
    apply_rules(SCENE_RULES, objects, ctx)

    init = traj.scene.init_action
    start = AgentPose(x=float(init["x"]), z=float(init["z"]), rotation=int(round(float(init["rotation"]))) % 360,
                      horizon=int(round(float(init["horizon"]))), y=float(init.get("y", DEFAULT_AGENT_Y)))
    if (round(start.x / GRID), round(start.z / GRID)) not in idx.reachable:
        ctx.warnings.append(f"{traj.path}: init_action ({start.x}, {start.z}) is not a reachable grid cell")
    # The walls enclose every object (static ones near walls, movable ones on wall shelves).
    bounds = list(idx.bounds)
    for o in objects.values():
        lo, hi = o.lo, o.hi
        bounds = [min(bounds[0], lo[0] - WALL_GAP), max(bounds[1], hi[0] + WALL_GAP),
                  min(bounds[2], lo[2] - WALL_GAP), max(bounds[3], hi[2] + WALL_GAP)]
    return Scene(floor_plan=fp, reachable=set(idx.reachable), objects=objects, bounds=tuple(bounds), start=start,
                 warnings=ctx.warnings, aliases=dict(aliases))
