"""ALFRED's action set, defined once for the world, the agents, the tracker and the report.

ALFRED's five navigation actions, its seven interactions (each takes an object mask) and Stop.
The order of ``ACTIONS`` is part of the contract: the env's discrete action space and learned
agents' action heads index it, so append, never reorder.
"""

from __future__ import annotations

NAV_ACTIONS = ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown")
INTERACT_ACTIONS = ("PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn",
                    "ToggleObjectOff", "SliceObject")
STOP = "Stop"
# Navigation that turns the camera or the body in place: the agent's position never changes.
TURN_ACTIONS = ("RotateLeft", "RotateRight", "LookUp", "LookDown")
ACTIONS = NAV_ACTIONS + INTERACT_ACTIONS + (STOP,)
# The index of each action in ACTIONS (the env's and the learned agents' action ids).
ACTION_INDEX = {a: i for i, a in enumerate(ACTIONS)}


def is_interaction(action: str) -> bool:
    """An action that acts on an object (and so takes a mask)."""
    return action in INTERACT_ACTIONS


def is_navigation(action: str) -> bool:
    """An action that moves or turns the agent (Stop is neither navigation nor interaction)."""
    return action in NAV_ACTIONS
