"""The one action set: its index order is a contract (the env's action ids, learned agents' heads)."""

from __future__ import annotations

from stages.actions import (
    ACTION_INDEX,
    ACTIONS,
    INTERACT_ACTIONS,
    NAV_ACTIONS,
    STOP,
    is_interaction,
    is_navigation,
)


def test_index_order_is_pinned():
    # Reordering would silently remap every saved action head: this list may only grow at the end.
    assert ACTIONS == ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown", "PickupObject", "PutObject",
                       "OpenObject", "CloseObject", "ToggleObjectOn", "ToggleObjectOff", "SliceObject", "Stop")
    assert [ACTION_INDEX[a] for a in ACTIONS] == list(range(13))


def test_navigation_interaction_and_stop_partition_the_set():
    assert len(NAV_ACTIONS) == 5 and len(INTERACT_ACTIONS) == 7
    for a in ACTIONS:
        kinds = [is_navigation(a), is_interaction(a), a == STOP]
        assert sum(kinds) == 1, a
    assert not is_interaction("Teleport") and not is_navigation("Teleport")
