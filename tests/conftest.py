"""Shared fixtures: a small generated world every test can use, and the real ALFRED copy (tests
that truly need it skip where it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ALFRED = Path(os.environ.get("MTRACK_ALFRED", REPO.parent / "shared" / "alfred"))

os.environ.setdefault("MTRACK_PROGRESS", "0")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("NLTK_DATA", str(REPO / ".nltk_data"))


@pytest.fixture(scope="session")
def alfred_root() -> Path:
    """The real ALFRED json_2.1.0 copy (../shared/alfred), or skip with the reason."""
    if not (ALFRED / "json_2.1.0").is_dir():
        pytest.skip(f"real ALFRED data not found at {ALFRED} (set MTRACK_ALFRED to point at a copy)")
    return ALFRED


# A world small enough to build in seconds (stages/world/procgen), big enough for the core loop's
# tests: every task replays to success, each validation split has six, train enough for the tag recipe.
GENERATED = dict(seed=3, n_train=24, n_valid=6, train_floor_plans=2, unseen_floor_plans=1, objects_per_task=10,
                 validate="world", workers=1)


@pytest.fixture(scope="session")
def generated_root(tmp_path_factory) -> Path:
    """A generated ALFRED root with its prepare tables, as `mtrack prepare --generate` writes it."""
    from stages.alfred.params import PrepareParams
    from stages.alfred.prepare import run
    from stages.world.procgen import GenerateParams, generate

    out = tmp_path_factory.mktemp("generated")
    generate(GenerateParams(**GENERATED), out)
    run(PrepareParams(), out, out)
    return out


def split_tasks_by_type(root: Path, split: str) -> dict[str, list[str]]:
    """task type -> the split's tasks (``<task dir>/<trial>``) of that type, sorted."""
    out: dict[str, list[str]] = {}
    for d in sorted((root / "json_2.1.0" / split).glob("*/*/traj_data.json")):
        task = f"{d.parent.parent.name}/{d.parent.name}"
        out.setdefault(d.parent.parent.name.split("-", 1)[0], []).append(task)
    return out
