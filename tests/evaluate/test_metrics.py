"""SR / GC / PLW metrics and their seeded bootstrap intervals."""

from __future__ import annotations

import pandas as pd
import pytest

from stages.evaluate.metrics import summarise
from stages.evaluate.params import EvaluateParams


def frame() -> pd.DataFrame:
    return pd.DataFrame({
        "success": [True, False, True, False],
        "gc_met": [2, 1, 3, 0], "gc_total": [2, 2, 3, 3],
        "plw_sr": [1.0, 0.0, 0.5, 0.0], "plw_gc": [1.0, 0.5, 0.5, 0.0],
        "expert_length": [10, 10, 20, 40], "crashed": [False, False, False, True],
    })


def test_point_values_follow_alfred():
    m = summarise(frame(), EvaluateParams(bootstrap=0))
    assert m["n"] == 4 and m["crashed"] == 1
    assert m["SR"]["value"] == pytest.approx(0.5)
    assert m["GC"]["value"] == pytest.approx(6 / 10)  # a ratio of sums, not a mean of ratios
    assert m["PLWSR"]["value"] == pytest.approx((10 + 10) / 80)
    assert m["PLWGC"]["value"] == pytest.approx((10 + 5 + 10) / 80)


def test_bootstrap_is_seeded_and_brackets_the_value():
    a = summarise(frame(), EvaluateParams(bootstrap=500, seed=3))
    b = summarise(frame(), EvaluateParams(bootstrap=500, seed=3))
    c = summarise(frame(), EvaluateParams(bootstrap=500, seed=4))
    assert a == b
    assert a["SR"] != c["SR"] or a["GC"] != c["GC"]
    for k in ("SR", "GC", "PLWSR", "PLWGC"):
        assert a[k]["lo"] <= a[k]["value"] <= a[k]["hi"]
    assert a["SR"]["lo"] < a["SR"]["hi"]


def test_empty_run():
    m = summarise(frame().iloc[:0], EvaluateParams())
    assert m["n"] == 0 and m["SR"]["value"] == 0.0


def test_select_spreads_a_sample_over_the_split():
    from stages.evaluate.runner import select

    eps = [(f"t{i}", 0) for i in range(10)]
    assert select(eps, sample=5) == [eps[0], eps[2], eps[4], eps[6], eps[8]]
    assert select(eps, limit=3) == eps[:3]
    assert select(eps, sample=20) == eps
