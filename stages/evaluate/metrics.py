"""SR, GC, PLWSR and PLWGC with seeded percentile-bootstrap intervals over episodes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from stages.evaluate.params import EvaluateParams


def _ratios(success, gc_met, gc_total, plw_sr, plw_gc, length) -> dict[str, np.ndarray]:
    """The four metrics along the last axis (ALFRED's definitions: GC and PLW* are ratios of sums)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        total_l = length.sum(-1)
        return {
            "SR": success.mean(-1),
            "GC": np.where(gc_total.sum(-1) > 0, gc_met.sum(-1) / np.maximum(gc_total.sum(-1), 1), 0.0),
            "PLWSR": np.where(total_l > 0, (plw_sr * length).sum(-1) / np.maximum(total_l, 1), 0.0),
            "PLWGC": np.where(total_l > 0, (plw_gc * length).sum(-1) / np.maximum(total_l, 1), 0.0),
        }


def summarise(episodes: pd.DataFrame, params: EvaluateParams) -> dict[str, Any]:
    """Point values and (1 - confidence) two-sided percentile intervals from ``params.bootstrap`` resamples."""
    n = len(episodes)
    cols = [np.asarray(episodes[c], dtype=np.float64) for c in
            ("success", "gc_met", "gc_total", "plw_sr", "plw_gc", "expert_length")]
    out: dict[str, Any] = {"n": n, "crashed": int(np.asarray(episodes["crashed"], dtype=bool).sum()) if n else 0,
                           "confidence": params.confidence, "bootstrap": params.bootstrap, "seed": params.seed}
    if n == 0:
        for k in ("SR", "GC", "PLWSR", "PLWGC"):
            out[k] = {"value": 0.0, "lo": 0.0, "hi": 0.0}
        return out
    point = _ratios(*cols)
    if params.bootstrap > 0:
        rng = np.random.default_rng(params.seed)
        idx = rng.integers(0, n, size=(params.bootstrap, n))
        boot = _ratios(*(c[idx] for c in cols))
    alpha = (1.0 - params.confidence) / 2
    for k, v in point.items():
        if params.bootstrap > 0:
            lo, hi = np.quantile(boot[k], [alpha, 1 - alpha])
        else:
            lo = hi = float(v)
        out[k] = {"value": float(v), "lo": float(lo), "hi": float(hi)}
    return out
