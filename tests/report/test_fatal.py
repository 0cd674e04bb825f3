"""The first-fatal-error definitions (stages/report/fatal.py) on hand-built episodes."""

from __future__ import annotations

import pandas as pd
import pytest

from stages.report.fatal import classify, classify_run
from stages.report.params import ErrorParams
from tests.report.helpers import Walk, episode_row

P = ErrorParams()


def fatal(walk: Walk, plan=None, task="t/1"):
    return classify(walk.steps(), success=False, crashed=False, params=P, plan=plan, task=task)


def test_success_and_crash_are_not_classified():
    w = Walk().act("MoveAhead", n=3)
    assert classify(w.steps(), True, False, P).failure == "none"
    assert classify(w.steps(), False, True, P).failure == "crashed"


def test_navigation_failure_then_collision():
    # Target 3 m east; the agent faces north and presses into a wall: never within 1.5 m.
    w = Walk(rotation=0).act("MoveAhead", n=2).act("MoveAhead", ok=False, n=5)
    fe = fatal(w)
    assert (fe.failure, fe.next) == ("navigation", "collision")
    assert fe.t_next == 2  # the first failed MoveAhead


def test_two_failed_moves_are_not_yet_a_collision_unless_they_end_the_episode():
    w = Walk(rotation=0).act("MoveAhead", n=2).act("MoveAhead", ok=False, n=2).act("Stop")
    assert fatal(w).next == "other"
    w = Walk(rotation=0).act("MoveAhead", n=2).act("MoveAhead", ok=False, n=2).act("RotateLeft", n=1)
    assert fatal(w).next == "other"
    # The failure limit ended the episode while it pressed into the wall.
    w = Walk(rotation=0).act("MoveAhead", n=2).act("MoveAhead", ok=False, n=2)
    fe = fatal(w)
    assert (fe.next, fe.t_next) == ("collision", 2)


def test_interaction_failure_when_the_agent_got_within_reach():
    # Walks 1.75 m east: now 1.25 m from the target (within reach), then stops without interacting.
    w = Walk().act("MoveAhead", n=7).act("Stop")
    fe = fatal(w)
    assert fe.failure == "interaction"
    assert fe.t_fail == 5  # 3.0 - 6 * 0.25 = 1.5 m: the first step within reach
    assert fe.next == "other"


def test_only_the_final_subtask_segment_counts_for_reach():
    # Within reach of subtask 0's target, which completed; subtask 1's target (far) never reached.
    w = Walk().act("MoveAhead", n=7)
    w.target = (0.0, 10.0)
    w.act("RotateLeft", subtask=1).act("MoveAhead", ok=False, n=4)
    fe = fatal(w)
    assert fe.failure == "navigation" and fe.subtask == 1 and fe.t_fail == 7
    assert fe.next == "collision"


def test_wander_is_a_repeated_block_from_the_same_poses():
    # Pacing back and forth: 2 moves, turn around, 2 moves, turn around ... far from the target.
    w = Walk(target=(0.0, 8.0), next_target=None, rotation=90)
    for _ in range(8):
        w.act("MoveAhead", n=2).act("RotateRight", n=2)
    fe = fatal(w)
    assert (fe.failure, fe.next) == ("navigation", "wander")
    assert fe.t_next == 0


def test_rotating_in_place_is_wandering_but_one_turn_is_not():
    once = Walk(target=(0.0, 8.0), next_target=None).act("RotateLeft", n=4).act("Stop")
    assert fatal(once).next == "other"
    spin = Walk(target=(0.0, 8.0), next_target=None).act("RotateLeft", n=12)
    assert fatal(spin).next == "wander"


def test_walking_straight_is_not_a_loop():
    w = Walk(target=(0.0, 50.0), next_target=None, rotation=90).act("MoveAhead", n=30)
    assert fatal(w).next == "other"


def test_a_loop_that_only_bumps_is_a_collision():
    # Bump, turn, bump, turn back ...: stuck, never moving.
    w = Walk(target=(0.0, 8.0), next_target=None)
    for _ in range(4):
        w.act("MoveAhead", ok=False).act("RotateLeft").act("MoveAhead", ok=False).act("RotateRight")
    assert fatal(w).next == "collision"


def test_heading_for_the_next_subtask():
    # Reaches the current target (3 m east), then turns around and walks to the next one (3 m west).
    w = Walk().act("MoveAhead", n=8).act("RotateRight", n=2).act("MoveAhead", n=12)
    fe = fatal(w)
    assert (fe.failure, fe.next) == ("interaction", "next_subtask")


def test_walking_towards_both_targets_is_not_moving_on():
    # The next target lies beyond the current one: approaching both is not moving on early.
    w = Walk(target=(5.0, 0.0), next_target=(6.0, 0.0)).act("MoveAhead", n=12).act("Stop")
    assert fatal(w).next == "other"


def test_interaction_with_another_object_without_plan():
    # Out of reach of the target, it picks something up: that cannot have been the target.
    w = Walk(rotation=0).act("MoveAhead", n=2).act("PickupObject", object_id="Pencil|1|2|3")
    fe = fatal(w)
    assert (fe.failure, fe.next) == ("navigation", "other_object")


def test_interaction_within_reach_needs_the_plan_to_be_called_wrong():
    w = Walk().act("MoveAhead", n=7).act("PickupObject", object_id="Pencil|1|2|3").act("Stop")
    assert fatal(w).next == "other"  # within reach, no plan: could have been the target
    plan = {"t/1": {0: frozenset({("PickupObject", "Pen")}), 1: frozenset(), 2: frozenset({("PutObject", "Desk")})}}
    assert fatal(w, plan).next == "other_object"
    right = Walk().act("MoveAhead", n=7).act("PickupObject", object_id="Pen|0|0|0").act("Stop")
    assert fatal(right, plan).next == "other"


def test_interacting_with_a_later_subtasks_object_is_moving_on():
    plan = {"t/1": {0: frozenset({("PickupObject", "Pen")}), 1: frozenset(), 2: frozenset({("PutObject", "Desk")})}}
    w = Walk(next_target=(3.5, 0.0)).act("MoveAhead", n=7).act("PutObject", object_id="Desk|0|0|0").act("Stop")
    assert fatal(w, plan).next == "next_subtask"


def test_plan_without_the_task_falls_back_to_reachability():
    plan = {"other/task": {0: frozenset({("PickupObject", "Pen")})}}
    w = Walk().act("MoveAhead", n=7).act("PickupObject", object_id="Pencil|1|2|3").act("Stop")
    assert fatal(w, plan).next == "other"


def test_interaction_in_a_navigation_subtask_is_unneeded():
    plan = {"t/1": {0: frozenset(), 1: frozenset({("ToggleObjectOn", "Pen")})}}
    w = Walk(rotation=0).act("MoveAhead").act("ToggleObjectOn", object_id="Pen|0|0|0")
    # Pen is subtask 1's object: touching it during subtask 0 is moving on, not another object.
    assert fatal(w, plan).next == "next_subtask"
    w2 = Walk(rotation=0).act("MoveAhead").act("ToggleObjectOn", object_id="Lamp|0|0|0")
    assert fatal(w2, plan).next == "other_object"


def test_first_pattern_wins():
    # Collides first, then wanders: collision.
    w = Walk(target=(0.0, 8.0), next_target=None, rotation=270).act("MoveAhead", ok=False, n=3)
    for _ in range(4):
        w.act("MoveAhead", n=2).act("RotateRight", n=2)
    assert fatal(w).next == "collision"
    # Touches another object first, then collides: other object.
    w = Walk(target=(0.0, 8.0), next_target=None).act("OpenObject", object_id="Drawer|1|1|1")
    w.act("MoveAhead", ok=False, n=4)
    assert fatal(w).next == "other_object"


def test_window_starts_at_the_failure_point():
    # A loop while still far away from the target, then it walks up to it and stops: for the
    # interaction failure only what happened after getting within reach counts.
    w = Walk(target=(3.0, 0.0), next_target=None, rotation=90)
    w.act("RotateLeft", n=12).act("MoveAhead", n=7).act("Stop")
    fe = fatal(w)
    assert (fe.failure, fe.next) == ("interaction", "other")


@pytest.mark.parametrize("missing", [True, False])
def test_classify_run_lines_up_episodes_and_steps(missing):
    walks = {"a/1": Walk(rotation=0).act("MoveAhead", ok=False, n=4), "b/1": Walk().act("MoveAhead", n=3)}
    steps = pd.concat([w.frame(t) for t, w in walks.items()], ignore_index=True)
    episodes = pd.DataFrame([episode_row("a/1"), episode_row("b/1", success=True), episode_row("c/1")])
    if not missing:
        episodes = episodes.iloc[:2]
    out = classify_run(episodes, steps, P)
    assert list(out["failure"][:2]) == ["navigation", "none"]
    assert list(out["next"][:2]) == ["collision", ""]
    if missing:  # a failed episode with no steps at all
        assert (out["failure"][2], out["next"][2]) == ("navigation", "other")


def test_approach_onset_is_when_the_agent_starts_closing_on_the_next_target():
    # Walks up to the current target (the next lies beyond it), stands, touches a wrong object,
    # then walks on to the next target: the wrong object came first.
    plan = {"t/1": {0: frozenset({("PickupObject", "Pen")}), 1: frozenset(), 2: frozenset({("PutObject", "Desk")})}}
    w = Walk(target=(2.0, 0.0), next_target=(5.0, 0.0)).act("MoveAhead", n=8).act("LookDown")
    w.act("OpenObject", object_id="Drawer|0|0|0").act("MoveAhead", n=8)
    fe = fatal(w, plan)
    assert (fe.failure, fe.next, fe.t_next) == ("interaction", "other_object", 9)
    # Without the wrong object the walk on is moving on, from its first step.
    w = Walk(target=(2.0, 0.0), next_target=(5.0, 0.0)).act("MoveAhead", n=8).act("LookDown").act("MoveAhead", n=8)
    fe = fatal(w, plan)
    assert (fe.next, fe.t_next) == ("next_subtask", 9)


def test_a_slice_counts_as_its_whole_object():
    plan = {"t/1": {0: frozenset({("PickupObject", "Knife")}), 1: frozenset(),
                   2: frozenset({("PickupObject", "LettuceSliced")})}}
    w = Walk().act("MoveAhead", n=7).act("PickupObject", object_id="Lettuce|1|1|1").act("Stop")
    assert fatal(w, plan).next == "next_subtask"


def test_doing_only_a_later_subtasks_action_is_moving_on():
    # Subtask 0 puts a knife into the cup; subtask 1 picks the cup up. Picking the cup up now
    # skips the put; opening a drawer is neither.
    plan = {"t/1": {0: frozenset({("PutObject", "Cup"), ("PutObject", "Knife")}),
                    1: frozenset({("PickupObject", "Cup")})}}
    w = Walk().act("MoveAhead", n=7).act("PickupObject", object_id="Cup|1|1|1").act("Stop")
    assert fatal(w, plan).next == "next_subtask"
    w = Walk().act("MoveAhead", n=7).act("PutObject", object_id="Cup|1|1|1").act("Stop")
    assert fatal(w, plan).next == "other"  # k's own interaction (that did not finish it)
    w = Walk().act("MoveAhead", n=7).act("OpenObject", object_id="Drawer|1|1|1").act("Stop")
    assert fatal(w, plan).next == "other_object"


def test_the_action_that_finished_the_previous_subtask_is_not_ks():
    # Rows hold the state after their action: the pickup that finished subtask 0 is subtask 1's
    # first row, and must not count as touching a later subtask's object.
    plan = {"t/1": {0: frozenset({("PickupObject", "Bread")}), 1: frozenset(),
                    2: frozenset({("PutObject", "Fridge"), ("PutObject", "Bread")})}}
    w = Walk(target=(0.0, 9.0), rotation=0).act("LookDown").act("PickupObject", object_id="Bread|1|1|1", subtask=1)
    w.act("MoveAhead", ok=False, n=4)
    assert fatal(w, plan).next == "collision"


@pytest.mark.parametrize(("verdict", "moved", "expected"), [
    ("reached", True, "later_checked"),  # a check passed while the world's subtask was not done
    ("skipped", True, "later_skipped"),
    ("pending 0/1", False, "failing"),  # the tracker still fed the failing step: the agent went on alone
])
def test_a_next_subtask_error_says_what_the_tracker_fed_when_it_began(verdict, moved, expected):
    # As test_heading_for_the_next_subtask; the tracker's verdict on step 5 decides what it feeds after.
    w = Walk().act("MoveAhead", n=8).act("RotateRight", n=2).act("MoveAhead", n=12)
    steps = w.frame("a/1")
    steps["fed"] = [[0] if t <= 5 or not moved else [1] for t in steps["t"]]
    steps["verdict"] = [verdict if t == 5 else "pending 0/1" for t in steps["t"]]
    out = classify_run(pd.DataFrame([episode_row("a/1")]), steps, P)
    assert (out["next"][0], out["fed"][0]) == ("next_subtask", expected)
    assert out["t_next"][0] > 5
    # A run that recorded no fed sentences (steps v1) leaves it blank.
    assert classify_run(pd.DataFrame([episode_row("a/1")]), steps.drop(columns=["fed", "verdict"]), P)["fed"][0] == ""
