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


IMPUTED = "trajectory unread: expert_length and gc_total are the run's means"
UNREAD_NOTE = ("expert_length and gc_total of an episode whose trajectory could not be read are the mean of "
               "the other episodes' (1 where none was read), so that it counts as a failure in every metric")


def impute_unread(episodes: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """Give episodes whose trajectory was never read (gc_total 0: every task has a goal condition)
    the mean expert length and goal-condition total of the others, as failures; returns how many.

    Left at 0 they would drop out of GC, PLWSR and PLWGC while SR counts them as failures.
    """
    unread = np.asarray(episodes["gc_total"], dtype=np.int64) <= 0 if len(episodes) else np.zeros(0, bool)
    k = int(unread.sum())
    if k == 0:
        return episodes, 0
    out = episodes.copy()
    read = out[~unread]
    for col in ("expert_length", "gc_total"):
        fill = max(1, int(round(float(read[col].mean())))) if len(read) else 1
        out.loc[unread, col] = fill
    out.loc[unread, ["success", "crashed"]] = [False, True]
    out.loc[unread, ["gc_met", "plw_sr", "plw_gc"]] = [0, 0.0, 0.0]
    if "error" in out:
        out.loc[unread, "error"] = [f"{e} [{IMPUTED}]" for e in out.loc[unread, "error"].astype(str)]
    return out, k


def summarise(episodes: pd.DataFrame, params: EvaluateParams) -> dict[str, Any]:
    """Point values and (1 - confidence) two-sided percentile intervals from ``params.bootstrap`` resamples.

    Crashed episodes count as failures of their task's length and goal conditions; episodes whose
    trajectory was never read are first given the others' mean figures (:func:`impute_unread`).
    """
    episodes, unread = impute_unread(episodes)
    n = len(episodes)
    cols = [np.asarray(episodes[c], dtype=np.float64) for c in
            ("success", "gc_met", "gc_total", "plw_sr", "plw_gc", "expert_length")]
    out: dict[str, Any] = {"n": n, "crashed": int(np.asarray(episodes["crashed"], dtype=bool).sum()) if n else 0,
                           "trajectory_unread": unread,
                           "confidence": params.confidence, "bootstrap": params.bootstrap, "seed": params.seed}
    if unread:
        out["note"] = UNREAD_NOTE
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


def paired_differences(a: pd.DataFrame, b: pd.DataFrame, bootstrap: int, confidence: float,
                       seed: int) -> dict[str, dict[str, float]]:
    """Each metric of run ``b`` minus run ``a`` over the same episodes (row i of both is one episode),
    with a paired percentile-bootstrap interval: every resample draws episodes once and scores both
    runs on that draw, so the interval reflects the per-episode difference, not two independent spreads.
    """
    if len(a) != len(b):
        raise ValueError(f"paired runs need the same episodes: {len(a)} vs {len(b)} rows")
    if len(a) == 0:
        raise ValueError("paired runs share no episode")
    cols = []
    for ep in (a, b):
        ep, _ = impute_unread(ep.reset_index(drop=True))
        cols.append([np.asarray(ep[c], dtype=np.float64) for c in
                     ("success", "gc_met", "gc_total", "plw_sr", "plw_gc", "expert_length")])
    pa, pb = _ratios(*cols[0]), _ratios(*cols[1])
    idx = np.random.default_rng(seed).integers(0, len(a), size=(bootstrap, len(a)))
    ba, bb = _ratios(*(c[idx] for c in cols[0])), _ratios(*(c[idx] for c in cols[1]))
    alpha = (1.0 - confidence) / 2
    out = {}
    for k in pa:
        lo, hi = np.quantile(bb[k] - ba[k], [alpha, 1 - alpha])
        out[k] = {"a": float(pa[k]), "b": float(pb[k]), "diff": float(pb[k] - pa[k]), "lo": float(lo), "hi": float(hi)}
    return out
