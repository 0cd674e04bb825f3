"""The oracle predictor from ground truth: a FrameTruth, a fake simulator, and the real renderer."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from stages.detect import Detection, FrameTruth, OracleDetector, Predictor
from stages.detect.data import instances
from stages.detect.oracle import truth_from_sample
from stages.detect.synthetic import SyntheticFrames


def test_oracle_reads_masks_boxes_and_reachability_from_truth():
    s = SyntheticFrames(1, seed=2, size=64)[0]
    dets = OracleDetector().predict([s.rgb], [truth_from_sample(s)])[0]
    truth = {i.index: i for i in instances(s, 1)}
    assert len(dets) == len(truth) > 0
    for d, t in zip(dets, truth.values(), strict=True):
        assert isinstance(d, Detection) and d.score == 1.0
        assert d.label == t.label and d.box == t.box and np.array_equal(d.mask, t.mask)
        assert d.reachable == float(t.reachable)


def test_oracle_filters_classes_and_small_objects():
    inst = np.full((10, 10), -1, np.int32)
    inst[0:5, 0:5] = 0  # 25 px Mug
    inst[8, 8] = 1  # 1 px Apple
    inst[6:9, 0:3] = 2  # 9 px Fridge
    truth = FrameTruth(inst, ["m", "a", "f"], ["Mug", "Apple", "Fridge"], [True, False, False])
    frame = np.zeros((10, 10, 3), np.uint8)
    assert [d.label for d in OracleDetector().predict([frame], [truth])[0]] == ["Mug", "Apple", "Fridge"]
    only = OracleDetector(["__background__", "Mug", "Apple"], min_pixels=2).predict([frame], [truth])[0]
    assert [d.label for d in only] == ["Mug"]


@dataclass
class _Vis:
    object_id: str
    object_type: str
    reachable: bool


class _FakeSim:
    def __init__(self) -> None:
        self.masks = {"Mug|1": np.zeros((8, 8), bool), "Bowl|2": np.zeros((8, 8), bool)}
        self.masks["Mug|1"][1:3, 1:4] = True
        self.masks["Bowl|2"][5:8, 5:8] = True

    def visible_objects(self):
        return [_Vis("Mug|1", "Mug", True), _Vis("Bowl|2", "Bowl", False)]

    def object_mask(self, oid):
        return self.masks[oid]


def test_oracle_from_a_simulator_like_object():
    dets = OracleDetector().predict([np.zeros((8, 8, 3), np.uint8)], [_FakeSim()])[0]
    assert [(d.label, d.box, d.reachable) for d in dets] == [("Mug", (1.0, 1.0, 4.0, 3.0), 1.0),
                                                             ("Bowl", (5.0, 5.0, 8.0, 8.0), 0.0)]


def test_oracle_needs_one_truth_per_frame_and_matching_shapes():
    o = OracleDetector()
    with pytest.raises(ValueError, match="one ground-truth handle per frame"):
        o.predict([np.zeros((8, 8, 3), np.uint8)])
    with pytest.raises(ValueError, match="does not match frame"):
        o.predict([np.zeros((4, 4, 3), np.uint8)], [_FakeSim()])
    assert isinstance(o, Predictor)


def test_oracle_on_the_real_simulator():
    world = pytest.importorskip("stages.world")
    from stages.world.scene import AgentPose, Scene, WorldObject

    objs = {
        "Mug|+00.00|+00.90|+01.00": WorldObject("Mug|+00.00|+00.90|+01.00", "Mug", np.array([0.0, 0.9, 1.0]),
                                                 np.array([0.2, 0.2, 0.2]), pickupable=True),
        "Fridge|+00.80|+00.90|+03.50": WorldObject("Fridge|+00.80|+00.90|+03.50", "Fridge",
                                                    np.array([0.8, 0.9, 3.5]), np.array([0.8, 1.8, 0.8]),
                                                    static=True),
    }
    cells = {(x, z) for x in range(-8, 9) for z in range(-8, 9)}
    scene = Scene("FloorPlanTest", cells, objs, (-2.5, 2.5, -2.5, 4.5), start=AgentPose(0.0, 0.0, 0, 30))
    sim = world.Simulator(scene, width=120, height=120)
    frame = sim.render()
    dets = OracleDetector().predict([frame.rgb], [sim])[0]
    vis = {v.object_id: v for v in sim.visible_objects()}
    assert {d.label for d in dets} == {v.object_type for v in vis.values()}
    assert "Mug" in {d.label for d in dets}
    for d in dets:
        v = next(v for v in vis.values() if v.object_type == d.label)
        assert d.reachable == float(v.reachable)
        assert tuple(int(c) for c in d.box) == tuple(v.bbox)
