"""Replay an expert demonstration in the world, ALFRED's ``replay_checks`` way.

Restore the scene, start at init_action, execute every low action, then test the goal.
Interactions go through the mask->instance resolution an agent's mask would: the trimmed data
has no masks, so the mask is the ground-truth instance segmentation of the api_action's objectId
(the receptacleObjectId for PutObject) in the current rendered frame, resolved by highest IoU.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from stages.actions import ACTIONS, is_interaction
from stages.alfred.records import LowAction, Trajectory
from stages.world.goals import goal_conditions
from stages.world.reconstruct import load_alfred_scene
from stages.world.sim import Simulator


@dataclass(frozen=True)
class ReplayResult:
    """One replayed trajectory: success, where it first failed and why, and its goal figures."""

    task: str
    split: str
    task_type: str
    floor_plan: str
    success: bool
    n_actions: int
    failed_actions: int
    first_fail_step: int  # -1 when no action failed
    first_fail_action: str
    reason: str  # "" on success; the first failure's error, or why the goal is not met
    gc_met: int
    gc_total: int
    warnings: int


def expert_mask(sim: Simulator, action: LowAction) -> tuple[np.ndarray | None, str]:
    """The interaction mask for one expert action: its target's pixels in the current frame."""
    target = action.receptacle_object_id if action.action == "PutObject" else action.object_id
    if not target:
        return None, f"{action.action} has no objectId"
    target = sim.scene.resolve(target)
    if target not in sim.scene.objects:
        return None, f"'{target}' is not in the scene"
    m = sim.object_mask(target)
    if not m.any():
        return None, f"'{target}' is not visible"
    return m, ""


def replay_trajectory(traj: Trajectory, alfred_root: str | os.PathLike | None = None,
                      sim: Simulator | None = None, on_step=None, own_sight_lines: bool = True,
                      **sim_kwargs) -> ReplayResult:
    """Replay ``traj``'s low actions in a fresh Simulator (or ``sim``, reset first).

    ``on_step(sim, t, action, result)`` is called after each action (for rendering frames);
    ``own_sight_lines=False`` replays in the leave-one-out scene (see ``load_alfred_scene``).
    """
    if sim is None:
        sim = Simulator(load_alfred_scene(traj, alfred_root, own_sight_lines), **sim_kwargs)
    else:
        sim.reset()
    first_step, first_action, reason = -1, "", ""
    for t, a in enumerate(traj.low_actions):
        if a.action not in ACTIONS:
            res_err = f"unknown action '{a.action}'"
            sim.state.failures += 1
            res = None
        elif not is_interaction(a.action):
            res = sim.step(a.action)
            res_err = res.error
        else:
            mask, err = expert_mask(sim, a)
            if mask is None:
                sim.state.failures += 1
                sim.state.steps += 1
                res, res_err = None, err
            else:
                res = sim.step(a.action, mask=mask)
                intended = sim.scene.resolve(a.receptacle_object_id if a.action == "PutObject" else a.object_id)
                res_err = res.error
                if res.success and res.object_id != intended:
                    res_err = f"mask resolved to '{res.object_id}', not '{intended}'"
        if res_err and first_step < 0:
            first_step, first_action, reason = t, a.action, res_err
        if on_step is not None:
            on_step(sim, t, a, res)
        if sim.done:
            break
    met, total = goal_conditions(sim, traj.task_type, traj.pddl)
    if first_step < 0 and met < total:
        reason = f"goal not met ({met}/{total} conditions)"
    return ReplayResult(
        task=traj.task, split=traj.split, task_type=traj.task_type, floor_plan=traj.scene.floor_plan,
        success=first_step < 0 and met == total, n_actions=len(traj.low_actions),
        failed_actions=sim.state.failures, first_fail_step=first_step, first_fail_action=first_action,
        reason=reason, gc_met=met, gc_total=total, warnings=len(sim.initial.warnings),
    )
