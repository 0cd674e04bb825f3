"""The box table's calibration against ALFRED's bboxes: the fit recovers a known box, the table
applies it, and the camera sits where AI2-THOR's does."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from stages.world import calibrate
from stages.world.fitted_extents import FITTED
from stages.world.objects import BOTTOM, CENTER, HAND_TYPES, TYPES
from stages.world.render import Renderer
from stages.world.render.camera import CAMERA_HEIGHT
from stages.world.scene import AgentPose


def _views(n: int, seed: int = 0) -> pd.DataFrame:
    """Cameras around a pivot at the origin's table height, looking at it from 0.5-1.2 m."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        rot = int(rng.choice([0, 90, 180, 270]))
        d = rng.uniform(0.5, 1.2)
        s, c = np.sin(np.radians(rot)), np.cos(np.radians(rot))
        rows.append(dict(x=-d * s + rng.uniform(-0.2, 0.2) * c, z=-d * c + rng.uniform(-0.2, 0.2) * s, y=0.9,
                         rot=rot, hor=int(rng.choice([30, 45, 60])), px=0.0, py=0.9, pz=0.0,
                         yaw=float(rng.choice([0.0, 90.0, 30.0])), bx0=0, by0=0, bx1=0, by1=0))
    return pd.DataFrame(rows)


def _observe(d: pd.DataFrame, extent, offset) -> pd.DataFrame:
    x0, y0, x1, y1, _ = calibrate.predict_boxes(d, np.array(extent), offset)
    d = d.copy()
    d["bx0"], d["by0"] = np.clip(np.floor(x0), 0, 299), np.clip(np.floor(y0), 0, 299)
    d["bx1"], d["by1"] = np.clip(np.ceil(x1) - 1, 0, 299), np.clip(np.ceil(y1) - 1, 0, 299)
    return d


def test_fit_recovers_a_known_box_and_its_anchor():
    true = (0.27, 0.02, 0.05)  # a knife-like box lying with its pivot at its centre
    d = _observe(_views(120), true, 0.0)
    fit = calibrate.fit_type(d, "Knife", (0.20, 0.04, 0.08), BOTTOM)
    assert fit.anchor == CENTER
    assert np.allclose(fit.extent, true, atol=0.012)
    assert fit.err_fit < 1.0 < fit.err_table


def test_calibration_refuses_validation_splits(tmp_path):
    with pytest.raises(ValueError, match="train only"):
        calibrate.collect_samples(tmp_path, "valid_unseen")


def test_the_table_applies_the_fit_and_keeps_the_hand_table_as_prior():
    assert FITTED, "stages/world/fitted_extents.py holds no fit (run mtrack world calibrate)"
    for name, (extent, anchor) in FITTED.items():
        assert TYPES[name].extent == tuple(extent) and TYPES[name].anchor == anchor
        assert HAND_TYPES[name].pickupable == TYPES[name].pickupable  # only the geometry changes
        assert all(0.2 * h - 1e-6 <= e <= 2.5 * h + 1e-6 for e, h in zip(extent, HAND_TYPES[name].extent, strict=True))
    assert TYPES["CounterTop"] is HAND_TYPES["CounterTop"]  # reconstructed furniture is not fitted


def test_camera_sits_at_ai2thor_height():
    pose = AgentPose(1.0, 2.0, 90, 30, y=0.9009992)
    assert Renderer(width=30, height=30).camera(pose)[1] == pytest.approx(0.9009992 + CAMERA_HEIGHT)
    assert CAMERA_HEIGHT == pytest.approx(0.675)
