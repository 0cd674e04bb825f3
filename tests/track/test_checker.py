"""The milestone checker on hand-made detections: reachability, IoU matching, checklists."""

from __future__ import annotations

import numpy as np
import pytest

from stages.detect.detection import Detection
from stages.track.checker import MilestoneChecker, mask_iou
from stages.track.milestones import INTERACTION, NAVIGATION, Segment, Target
from stages.track.params import TrackParams

H = W = 20


def box_mask(x0, y0, x1, y1) -> np.ndarray:
    m = np.zeros((H, W), dtype=bool)
    m[y0:y1, x0:x1] = True
    return m


def det(label, mask, reachable=1.0, score=1.0) -> Detection:
    ys, xs = np.nonzero(mask)
    return Detection(label, score, (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1), mask, reachable)


class FakeGrounder:
    """Exact lower-case match: keeps these tests about the checker, not WordNet."""

    def ground(self, target, labels):
        from stages.track.grounding import Grounding

        hit = [lab for lab in labels if lab.lower() == target.lower()]
        return Grounding(target, hit[0] if hit else None, 1.0 if hit else 0.0)

    def ground_all(self, target, labels):
        return {lab for lab in labels if lab.lower() == target.lower()}


@pytest.fixture
def checker() -> MilestoneChecker:
    return MilestoneChecker(TrackParams(), FakeGrounder())


def test_mask_iou():
    a, b = box_mask(0, 0, 10, 10), box_mask(5, 0, 15, 10)
    assert mask_iou(a, b) == pytest.approx(50 / 150)
    assert mask_iou(a, np.zeros_like(a)) == 0.0


def test_navigation_needs_the_target_reachable(checker):
    checker.start(Segment((0,), (Target(NAVIGATION, "fridge"),)))
    fridge = box_mask(0, 0, 8, 8)
    assert not checker.update("MoveAhead", None, True, [], [det("Fridge", fridge, reachable=0.2)], False)
    assert not checker.update("MoveAhead", None, True, [], [det("Mug", fridge, reachable=1.0)], False)
    assert checker.update("MoveAhead", None, True, [], [det("Fridge", fridge, reachable=0.9)], False)


def test_low_confidence_detections_are_ignored(checker):
    checker.start(Segment((0,), (Target(NAVIGATION, "fridge"),)))
    assert not checker.update("MoveAhead", None, True, [], [det("Fridge", box_mask(0, 0, 5, 5), score=0.1)], False)


def test_interaction_needs_iou_and_success(checker):
    checker.start(Segment((0,), (Target(INTERACTION, "apple"),)))
    apple = box_mask(0, 0, 10, 10)
    dets = [det("Apple", apple), det("Mug", box_mask(10, 10, 20, 20))]
    # IoU 0.4 with the apple: not the grounded instance
    assert not checker.update("PickupObject", box_mask(0, 0, 4, 10), True, dets, [], True)
    # the mug: reachable but not the target
    assert not checker.update("PickupObject", box_mask(10, 10, 20, 20), True, dets, [], True)
    # right mask, but the action failed
    assert not checker.update("PickupObject", box_mask(0, 0, 9, 10), False, dets, [], True)
    assert checker.update("PickupObject", box_mask(0, 0, 9, 10), True, dets, [], True)


def test_checklist_needs_every_interaction_target(checker):
    checker.start(Segment((0,), (Target(INTERACTION, "fridge"), Target(INTERACTION, "potato"))))
    fridge, potato = box_mask(0, 0, 10, 20), box_mask(12, 5, 16, 9)
    dets = [det("Fridge", fridge), det("Potato", potato)]
    assert not checker.update("OpenObject", fridge, True, dets, dets, True)
    assert checker.status() == "1/2"
    assert checker.update("PickupObject", potato, True, dets, dets, True)


def test_proactive_allows_only_target_masks(checker):
    checker.start(Segment((0,), (Target(INTERACTION, "fork"),)))
    fork, sponge = box_mask(0, 0, 5, 5), box_mask(10, 10, 15, 15)
    dets = [det("Fork", fork), det("DishSponge", sponge)]
    assert checker.interaction_allowed(fork, dets)
    assert not checker.interaction_allowed(sponge, dets)
    assert not checker.interaction_allowed(None, dets)
    # a fork out of reach is not grounded: no mask can match it
    assert not checker.interaction_allowed(fork, [det("Fork", fork, reachable=0.0)])


def test_plan_targets_match_labels_exactly():
    c = MilestoneChecker(TrackParams(), None)
    c.start(Segment((0,), (Target(NAVIGATION, "countertop", "CounterTop"),)))
    assert not c.update("MoveAhead", None, True, [], [det("DiningTable", box_mask(0, 0, 5, 5))], False)
    assert c.update("MoveAhead", None, True, [], [det("CounterTop", box_mask(0, 0, 5, 5))], False)


def test_nav_require_all():
    c = MilestoneChecker(TrackParams(nav_require="all"), FakeGrounder())
    c.start(Segment((0,), (Target(NAVIGATION, "sink"), Target(NAVIGATION, "fridge"))))
    assert not c.update("MoveAhead", None, True, [], [det("Sink", box_mask(0, 0, 5, 5))], False)
    assert c.update("MoveAhead", None, True, [], [det("Fridge", box_mask(0, 0, 5, 5))], False)


def test_navigation_needs_a_move_first(checker):
    checker.start(Segment((0,), (Target(NAVIGATION, "cabinet"),)))
    cab = [det("Cabinet", box_mask(0, 0, 5, 5))]
    # already in reach after an interaction: the walk is not skipped
    assert not checker.update("ToggleObjectOn", box_mask(0, 0, 5, 5), True, cab, cab, True)
    assert checker.update("RotateLeft", None, True, cab, cab, False)
    c = MilestoneChecker(TrackParams(nav_needs_move=False), FakeGrounder())
    c.start(Segment((0,), (Target(NAVIGATION, "cabinet"),)))
    assert c.update("ToggleObjectOn", box_mask(0, 0, 5, 5), True, cab, cab, True)
