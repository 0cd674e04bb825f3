"""Sight-line rules: what an expert interacted with was in view, so the boxes that hid it are too big there.

AI2-THOR only lets the expert act on what it sees. Our boxes fill the gaps of AI2-THOR's meshes (the
space under a shelf, a cabinet's underside) and our typical extents are bigger than many a statue or
bottle, so a box that crosses the line from an expert's camera to its target is cut back from it.
"""

from __future__ import annotations

import numpy as np

from stages.alfred.records import Trajectory
from stages.world.reconstruct.boxes import _segment_interval
from stages.world.reconstruct.index import FloorPlanIndex, _sight_lines, _trajectory_ids
from stages.world.render.camera import CAMERA_HEIGHT
from stages.world.scene import WorldObject

# A line of sight cuts a box back by at most MAX_SIGHT_CUT of its size, to CUT_MARGIN past the line; the
# line stops SHORT_OF_TARGET before its target (not the target's own box), and a line shorter than
# MIN_SIGHT_LINE says nothing.
MAX_SIGHT_CUT = 0.5
CUT_MARGIN = 0.005
SHORT_OF_TARGET = 0.02
MIN_SIGHT_LINE = 0.05
# The points a cut must keep in their holders: where the floor plan's movable objects stand, just above
# each pose's bottom.
KEEP_ABOVE_BOTTOM = 0.01
# The cuts tried, as (axis, side): from the low side (0) or the high side (1) along x and z, or from
# the bottom up.
CUTS = ((0, 0), (0, 1), (2, 0), (2, 1), (1, 0))


def _fixture_sight_lines(objs: dict[str, WorldObject], poses: dict[str, list[tuple[float, float, int, int]]],
                         agent_y: float) -> np.ndarray:
    """(N, 6) lines from each pose an expert (or ALFRED's openable list) used a fixture from to the middle
    of the fixture's face towards it (its height's middle): that face was in sight."""
    rows = []
    for oid in sorted(poses):
        o = objs.get(oid)
        if o is None:
            continue
        for x, z, _, _ in sorted(set(poses[oid])):
            cam = np.array([x, agent_y + CAMERA_HEIGHT, z])
            aim = np.clip(cam, o.lo, o.hi)
            aim[1] = o.center[1]
            rows.append((*cam, *aim))
    return np.asarray(rows, dtype=np.float64).reshape(-1, 6)


def _least_cut(o: WorldObject, cam: np.ndarray, end: np.ndarray, keep: np.ndarray | None,
               max_cut: float) -> tuple[int, int, float] | None:
    """(axis, side, new bound) of the cut that frees the segment ``cam``-``end`` from ``o``'s box at the
    least share of it (at most ``max_cut``) and keeps the points ``keep`` it holds (if not openable)."""
    lo, hi = o.lo, o.hi
    if _segment_interval(cam, end, lo, hi) is None:
        return None
    held = None
    if keep is not None and len(keep) and not o.openable:
        held = keep[np.all((keep >= lo) & (keep <= hi), axis=1)]
    best = None
    for k, side in CUTS:
        others = tuple(j for j in (0, 1, 2) if j != k)
        iv = _segment_interval(cam, end, lo, hi, others)
        if iv is None:
            continue
        ka = cam[k] + iv[0] * (end[k] - cam[k])
        kb = cam[k] + iv[1] * (end[k] - cam[k])
        if side == 0:
            new = min(max(ka, kb), hi[k]) + CUT_MARGIN
            cut = new - lo[k]
        else:
            new = max(min(ka, kb), lo[k]) - CUT_MARGIN
            cut = hi[k] - new
        frac = cut / max(o.size[k], 1e-9)
        if held is not None and len(held) and (held[:, k] < new if side == 0 else held[:, k] > new).any():
            continue  # it would no longer hold what stands in it
        if frac < 1.0 and (best is None or frac < best[0]):
            best = (frac, k, side, new)
    if best is None or best[0] > max_cut:
        return None
    return best[1:]


def _clear_sight_lines(objs: dict[str, WorldObject], lines: np.ndarray, max_cut: float = MAX_SIGHT_CUT,
                       skip_in_openable: bool = True, keep: np.ndarray | None = None) -> None:
    """Cut back each box of ``objs`` that crosses one of ``lines`` (camera x, y, z, target x, y, z).

    A box is cut from a side, or its bottom up, whichever frees the line at the least share of it, at
    most ``max_cut``, and never so that one of the points ``keep`` falls out of an open-topped holder:
    a garbage can or a basin goes on holding what the trajectories put in it (an openable's contents
    are seen only once it is open, and its box is often what wrongly covers a shelf below). A target
    inside an openable (whose contents move when it opens) or inside the crossing box itself says
    nothing."""
    fixtures = [objs[k] for k in sorted(objs)]
    if not fixtures or len(lines) == 0:
        return
    openable = np.array([o.openable for o in fixtures])
    los = np.array([o.lo for o in fixtures])
    his = np.array([o.hi for o in fixtures])
    for row in lines:
        cam, tgt = row[:3], row[3:]
        holds = np.all(los <= tgt, axis=1) & np.all(tgt <= his, axis=1)
        if skip_in_openable and (holds & openable).any():
            continue
        ray = tgt - cam
        length = float(np.linalg.norm(ray))
        if length < MIN_SIGHT_LINE:
            continue
        end = tgt - ray * (SHORT_OF_TARGET / length)  # stop short of the target itself
        # Slab test of the segment against every box at once; the few it crosses are cut one by one.
        d = np.where(np.abs(end - cam) < 1e-12, 1e-12, end - cam)
        u, v = (los - cam) / d, (his - cam) / d
        t0 = np.maximum(np.minimum(u, v).max(axis=1), 0.0)
        t1 = np.minimum(np.maximum(u, v).min(axis=1), 1.0)
        for i in np.flatnonzero((t0 < t1) & ~holds):
            o = fixtures[i]
            cut = _least_cut(o, cam, end, keep, max_cut)
            if cut is None:
                continue
            k, side, new = cut
            lo, hi = o.lo.copy(), o.hi.copy()
            (lo if side == 0 else hi)[k] = new
            o.set_bounds(lo, hi)
            los[i], his[i] = lo, hi


def _standing_points(index: FloorPlanIndex) -> np.ndarray | None:
    """Where the floor plan's movable objects stand, over all its trajectories (just above their bottoms)."""
    pts = index.pose_points
    return pts[:, :3] + np.array([0.0, KEEP_ABOVE_BOTTOM, 0.0]) if len(pts) else None


def clear_expert_sight_lines(objs: dict[str, WorldObject], index: FloorPlanIndex, leave_out: str | None) -> None:
    """Each expert of the floor plan (but ``leave_out``) saw the movable objects it acted on past the fixtures."""
    _clear_sight_lines(objs, index.sight_lines_without(leave_out), keep=_standing_points(index))


def clear_fixture_sight_lines(objs: dict[str, WorldObject], index: FloorPlanIndex) -> None:
    """Each expert saw the face of the fixture it used: a box between them is cut back (a dresser top over a drawer)."""
    lines = _fixture_sight_lines(objs, index.static_ids, index.agent_y)
    _clear_sight_lines(objs, lines, skip_in_openable=False, keep=_standing_points(index))


def clear_trajectory_sight_lines(objects: dict[str, WorldObject], traj: Trajectory, aliases: dict[str, str]) -> None:
    """The trajectory's expert saw its targets past its movable objects too: a crossing movable box is cut back."""
    # Only boxes not yet moved at that line; what the trajectory handles itself, and what holds
    # something, keep their boxes (they are to be seen, or to go on holding).
    doc = {"scene": {"init_action": traj.scene.init_action},
           "plan": {"low_actions": [{"api_action": a.api} for a in traj.low_actions]}}
    handled = {aliases.get(i, i) for i in _trajectory_ids(traj)}
    holders = {o.parent for o in objects.values() if o.parent}
    for line, moved in _sight_lines(doc, with_moved=True):
        moved = {aliases.get(m, m) for m in moved}
        movables = {k: o for k, o in objects.items() if not o.static and k not in moved and o.parent not in moved
                    and k not in handled and k not in holders}
        _clear_sight_lines(movables, np.asarray([line], dtype=np.float64))
