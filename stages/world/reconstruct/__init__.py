"""Rebuild an ALFRED floor plan as a :class:`~stages.world.scene.Scene` for one trajectory.

Sources, in the order they are used:
  1. ``layouts/FloorPlanN-layout.npy``: the navigable 0.25 m grid (no layout: an error naming it);
  2. the floor plan's static objects: every objectId of a non-pickupable type in
     ``FloorPlanN-openable.json`` and in any trajectory of that floor plan (objectIds encode
     positions), each with the agent poses from which it was interacted with (used to orient it);
  3. the trajectory's own ``object_poses`` (the movable objects, ids rebuilt the way AI2-THOR
     forms them), ``object_toggles``, ``dirty_and_empty`` and ``init_action``.
Parts 1-2 are built once per floor plan and cached in memory; containment (what is in or on
what) is inferred from the boxes. Problems go to ``Scene.warnings`` or raise
:class:`~stages.errors.MtrackError`, never a silent wrong scene.

The reconstruction is three ordered lists of named rules (``rules.Rule``), each applied by
``rules.apply_rules``: ``PIVOT_RULES`` place one fixture's box from its id (``pivots``);
``FIXTURE_RULES`` build the floor plan's fixtures (``fixtures``, ``sight_lines``); ``SCENE_RULES``
add one trajectory's objects and fit the scene around them (``movables``, ``placement``,
``sight_lines``, ``clearance``). ``build`` holds the two lists and the cached assembly, ``index``
what is read from the files.
"""

from stages.world.reconstruct.boxes import _center_from_anchor, _segment_interval
from stages.world.reconstruct.build import (
    FIXTURE_RULES,
    SCENE_RULES,
    _resolve_root,
    _static_objects,
    load_alfred_scene,
)
from stages.world.reconstruct.clearance import (
    clear_furniture_from_objects,
    open_tables_above_what_stands_under,
)
from stages.world.reconstruct.fixtures import (
    LONG_SURFACES,
    cut_sinks_out_of_counters,
    end_cabinets_below_basins,
    long_surfaces_reach_where_experts_used_them,
    merge_duplicate_ids,
    open_up_furniture_with_drawers,
    stand_appliances_on_surfaces,
    stand_burners_on_counters,
    stand_faucets_on_sinks,
)
from stages.world.reconstruct.index import FloorPlanIndex, _sight_lines, check_layouts, floor_plan_index
from stages.world.reconstruct.pivots import PIVOT_RULES, fixture_from_id
from stages.world.reconstruct.placement import (
    basins_hold_what_lies_in_sinks,
    free_what_is_taken_from_closed,
    grow_tubs_to_what_lies_at_their_floor,
    infer_containment,
    lift_above_floor,
    lower_containers_to_contents,
    settle_unsupported,
)
from stages.world.reconstruct.rules import Rule, apply_rules
from stages.world.reconstruct.sight_lines import (
    _clear_sight_lines,
    _fixture_sight_lines,
    clear_trajectory_sight_lines,
)

__all__ = [
    "FIXTURE_RULES", "LONG_SURFACES", "PIVOT_RULES", "SCENE_RULES", "FloorPlanIndex", "Rule", "_center_from_anchor",
    "_clear_sight_lines", "_fixture_sight_lines", "_resolve_root", "_segment_interval", "_sight_lines",
    "_static_objects", "apply_rules", "basins_hold_what_lies_in_sinks", "check_layouts", "clear_furniture_from_objects",
    "clear_trajectory_sight_lines", "cut_sinks_out_of_counters", "end_cabinets_below_basins", "fixture_from_id",
    "floor_plan_index", "free_what_is_taken_from_closed", "grow_tubs_to_what_lies_at_their_floor",
    "infer_containment", "lift_above_floor", "load_alfred_scene", "long_surfaces_reach_where_experts_used_them",
    "lower_containers_to_contents", "merge_duplicate_ids", "open_tables_above_what_stands_under",
    "open_up_furniture_with_drawers", "settle_unsupported", "stand_appliances_on_surfaces",
    "stand_burners_on_counters", "stand_faucets_on_sinks",
]
