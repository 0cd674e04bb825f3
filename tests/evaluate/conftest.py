"""A small generated world shared by the evaluation tests (no ALFRED needed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from stages.world.procgen import GenerateParams, generate

# 4 tasks per validation split, 3 annotations each: 12 episodes of valid_unseen.
SMALL_WORLD = dict(n_train=4, n_valid=4, train_floor_plans=1, unseen_floor_plans=1, objects_per_task=6)


@pytest.fixture(scope="session")
def small_world(tmp_path_factory) -> Path:
    """A generated ALFRED root whose every task replays to success (seconds to build)."""
    root = tmp_path_factory.mktemp("small_world")
    generate(GenerateParams(seed=3, validate="world", workers=1, **SMALL_WORLD), root)
    return root
