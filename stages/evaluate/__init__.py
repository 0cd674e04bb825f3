"""Tracked evaluation: `mtrack evaluate` runs an agent under a tracker mode over a split."""

from __future__ import annotations

from stages.evaluate.params import EvaluateParams
from stages.evaluate.runner import PERCEPTIONS, RunResult, RunSpec, run, run_name

__all__ = ["PERCEPTIONS", "EvaluateParams", "RunResult", "RunSpec", "run", "run_name"]
