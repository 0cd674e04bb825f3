"""Tracked evaluation: `mtrack evaluate` runs an agent under a tracker mode over a split.

The runner (and with it torch) loads on first use, so that readers of the artifacts, such as
the report stage, can import :mod:`stages.evaluate.schemas` cheaply.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "EvaluateParams": "stages.evaluate.params",
    "PERCEPTIONS": "stages.evaluate.runner",
    "RunResult": "stages.evaluate.runner",
    "RunSpec": "stages.evaluate.runner",
    "run": "stages.evaluate.runner",
    "run_name": "stages.evaluate.runner",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'stages.evaluate' has no attribute {name!r}")
