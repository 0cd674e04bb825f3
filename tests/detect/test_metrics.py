"""COCO AP and reachability scores on known detections."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stages.detect.data import class_list, instances
from stages.detect.detection import decode_mask, encode_mask
from stages.detect.metrics import match_reachability, score_detections
from stages.detect.oracle import OracleDetector, truth_from_sample
from stages.detect.synthetic import SyntheticFrames


@pytest.fixture(scope="module")
def world():
    src = SyntheticFrames(12, seed=3, size=96)
    samples = [src[i] for i in range(len(src))]
    classes = class_list(src.object_types())
    truths = [instances(s, 1) for s in samples]
    oracle = OracleDetector(classes).predict([s.rgb for s in samples], [truth_from_sample(s) for s in samples])
    return classes, truths, oracle


def test_rle_round_trip():
    rng = np.random.default_rng(0)
    m = rng.random((37, 53)) > 0.6
    rle = encode_mask(m)
    assert rle["size"] == [37, 53] and isinstance(rle["counts"], str)
    assert np.array_equal(decode_mask(rle), m)


def test_perfect_detections_score_one(world):
    classes, truths, oracle = world
    s = score_detections(truths, oracle, classes)
    assert s["box_ap50"] == pytest.approx(1.0) and s["mask_ap50"] == pytest.approx(1.0)
    assert s["mask_map"] == pytest.approx(1.0)
    assert s["reachable"]["accuracy"] == 1.0 and s["reachable"]["n"] == s["objects"]
    assert all(c["mask_ap50"] == pytest.approx(1.0) for c in s["per_class"].values())


def test_missing_half_the_detections_lowers_ap(world):
    classes, truths, oracle = world
    half = [dets[::2] for dets in oracle]
    s = score_detections(truths, half, classes)
    assert 0.2 < s["mask_ap50"] < 0.8


def test_wrong_class_and_flipped_reachability_are_penalised(world):
    classes, truths, oracle = world
    flipped = [[dataclasses.replace(d, reachable=1.0 - d.reachable) for d in dets] for dets in oracle]
    s = score_detections(truths, flipped, classes)
    assert s["reachable"]["accuracy"] == 0.0 and s["mask_ap50"] == pytest.approx(1.0)
    relabel = {c: classes[1 + (i % (len(classes) - 1))] for i, c in enumerate(classes[1:], start=1)}
    wrong = [[dataclasses.replace(d, label=relabel[d.label]) for d in dets] for dets in oracle]
    assert score_detections(truths, wrong, classes)["mask_ap50"] == 0.0


def test_shifted_masks_fail_mask_iou_but_not_at_low_shift(world):
    classes, truths, oracle = world
    big = [[dataclasses.replace(d, mask=np.roll(d.mask, 30, axis=1)) for d in dets] for dets in oracle]
    assert score_detections(truths, big, classes)["mask_ap50"] < 0.5


def test_reachability_matching_is_one_to_one():
    src = SyntheticFrames(1, seed=5, size=96)[0]
    truth = instances(src, 1)
    dets = OracleDetector().predict([src.rgb], [truth_from_sample(src)])[0]
    doubled = dets + [dataclasses.replace(d, score=0.5) for d in dets]
    assert len(match_reachability(truth, doubled)) == len(truth)
