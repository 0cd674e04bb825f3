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
"""

from stages.world.reconstruct.boxes import _center_from_anchor, _segment_interval
from stages.world.reconstruct.build import _resolve_root, _static_objects, load_alfred_scene
from stages.world.reconstruct.clearance import (
    clear_furniture_from_objects,
    open_tables_above_what_stands_under,
)
from stages.world.reconstruct.fixtures import (
    LONG_SURFACES,
    _end_cabinets_below_basins,
    _make_static,
    _stand_appliances_on_surfaces,
    _stand_faucets_on_sinks,
)
from stages.world.reconstruct.index import FloorPlanIndex, _sight_lines, floor_plan_index
from stages.world.reconstruct.placement import (
    _free_what_is_taken_from_closed,
    basins_hold_what_lies_in_sinks,
    grow_tubs_to_what_lies_at_their_floor,
    infer_containment,
    lift_above_floor,
    lower_containers_to_contents,
    settle_unsupported,
)
from stages.world.reconstruct.sight_lines import (
    _clear_sight_lines,
    _clear_trajectory_sight_lines,
    _fixture_sight_lines,
)

__all__ = [
    "LONG_SURFACES", "FloorPlanIndex", "_center_from_anchor", "_clear_sight_lines", "_clear_trajectory_sight_lines",
    "_end_cabinets_below_basins", "_fixture_sight_lines", "_free_what_is_taken_from_closed", "_make_static",
    "_resolve_root", "_segment_interval", "_sight_lines", "_stand_appliances_on_surfaces", "_stand_faucets_on_sinks",
    "_static_objects", "basins_hold_what_lies_in_sinks", "clear_furniture_from_objects", "floor_plan_index",
    "grow_tubs_to_what_lies_at_their_floor", "infer_containment", "lift_above_floor", "load_alfred_scene",
    "lower_containers_to_contents", "open_tables_above_what_stands_under", "settle_unsupported",
]
