"""The generator writes ALFRED roots that the reader parses and the world replays to success."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from stages.alfred.reader import iter_split, locate, read_splits
from stages.alfred.records import TASK_TYPES
from stages.world.procgen import GenerateParams, generate
from stages.world.procgen.language import NAMES

SMALL = dict(n_train=10, n_valid=4, train_floor_plans=2, unseen_floor_plans=1, objects_per_task=10)


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen")
    generate(GenerateParams(seed=3, validate="world", workers=1, **SMALL), out)
    return out


def test_same_seed_same_bytes(tmp_path, generated):
    again = tmp_path / "again"  # the replay check in 2 processes must not change a byte
    generate(GenerateParams(seed=3, validate="world", workers=2, **SMALL), again)
    assert _digest(again) == _digest(generated)
    other = tmp_path / "other"
    generate(GenerateParams(seed=4, validate="geometry", **SMALL), other)
    assert _digest(other) != _digest(generated)


def test_reader_parses_every_file_and_splits_match(generated):
    root = locate(generated)
    splits = read_splits(root.splits_file)
    assert {k: len({t for t, _ in v}) for k, v in splits.items()} == {"train": 10, "valid_seen": 4, "valid_unseen": 4}
    files = sorted((generated / "json_2.1.0").glob("*/*/*/traj_data.json"))
    assert len(files) == 18
    for split in ("train", "valid_seen", "valid_unseen"):
        for tr in iter_split(root, split):
            assert tr.unknown_fields == ()
            assert tr.task_type in TASK_TYPES
            assert tr.subgoals[-1].action == "NoOp"
            assert len(tr.annotations) == 3
            for a in tr.annotations:
                assert len(a.high_descs) == len(tr.real_subgoals)
            # the task dir names the task the way ALFRED does
            tdir = tr.task.split("/")[0]
            parts = tdir.split("-")
            assert parts[0] == tr.task_type and int(parts[-1]) == tr.scene.scene_num
            assert parts[1].startswith(tr.pddl.object_target)
            assert tr.scene.floor_plan == f"FloorPlan{tr.scene.scene_num}"
            assert tr.scene.scene_num > 1000  # never clashes with ALFRED's numbers
            assert tr.scene.init_action["action"] == "TeleportFull"
            for la in tr.low_actions:
                if la.object_id:
                    assert la.bbox is not None and la.point is not None


def test_layout_files_per_floor_plan(generated):
    plans = {json.loads(p.read_bytes())["scene"]["floor_plan"]
             for p in (generated / "json_2.1.0").glob("*/*/*/traj_data.json")}
    for fp in plans:
        lay = np.load(generated / "layouts" / f"{fp}-layout.npy")
        assert lay.ndim == 2 and lay.shape[1] == 2 and lay.dtype == np.float64
        assert np.allclose(lay / 0.25, np.round(lay / 0.25))
        objs = json.loads((generated / "layouts" / f"{fp}-objects.json").read_text())
        opn = json.loads((generated / "layouts" / f"{fp}-openable.json").read_text())
        assert objs and opn
        for oid, pose in opn.items():
            assert oid.split("|")[0] in objs and len(pose) == 4


def test_unseen_floor_plans_disjoint_from_train(generated):
    root = locate(generated)
    plans = {s: {t.scene.floor_plan for t in iter_split(root, s)} for s in ("train", "valid_seen", "valid_unseen")}
    assert not plans["valid_unseen"] & plans["train"]
    assert plans["valid_seen"] <= {f"FloorPlan{n}" for n in (1001, 1002, 1201, 1202, 1301, 1302, 1401, 1402)}
    train_dirs = {t.task.split("/")[0] for t in iter_split(root, "train")}
    assert not {t.task.split("/")[0] for t in iter_split(root, "valid_seen")} & train_dirs


def test_every_generated_task_replays_to_success(generated):
    from stages.world import replay_trajectory

    root = locate(generated)
    for split in ("train", "valid_seen", "valid_unseen"):
        for tr in iter_split(root, split):
            r = replay_trajectory(tr, generated)
            assert r.success, (tr.task, r.reason, r.first_fail_action)


def test_language_uses_words_that_are_not_class_names(generated):
    root = locate(generated)
    words = " ".join(a.task_desc + " " + " ".join(a.high_descs) for tr in iter_split(root, "train")
                     for a in tr.annotations).lower()
    synonyms = {w for names in NAMES.values() for w in names[1:]} - {n[0] for n in NAMES.values()}
    used = [w for w in synonyms if f" {w} " in f" {words} "]
    assert len(used) >= 5, used
    assert "turn" in words and ("walk" in words or "go" in words)


def test_summary_reports_full_replay_success(generated):
    from stages.artifacts import read_json

    s = read_json(generated / "procgen.json", "generate.summary")
    assert s["counts"] == {"train": 10, "valid_seen": 4, "valid_unseen": 4}
    assert s["replay_success"] == s["replayed"] == s["counts"]
    assert not set(s["floor_plans"]["valid_unseen"]) & set(s["floor_plans"]["train"])


def test_parallel_drawing_gives_the_same_bytes(tmp_path):
    kw = dict(n_train=44, n_valid=2, train_floor_plans=1, unseen_floor_plans=1, objects_per_task=6,
              seed=11, validate="geometry")
    generate(GenerateParams(workers=1, **kw), tmp_path / "one")
    generate(GenerateParams(workers=2, **kw), tmp_path / "two")
    assert _digest(tmp_path / "one") == _digest(tmp_path / "two")


def test_refuses_to_overwrite_a_root_it_did_not_write(tmp_path):
    from stages.errors import MtrackError

    (tmp_path / "json_2.1.0" / "train").mkdir(parents=True)
    with pytest.raises(MtrackError, match="procgen.json"):
        generate(GenerateParams(n_train=1, n_valid=1, validate="geometry"), tmp_path)
    assert (tmp_path / "json_2.1.0" / "train").is_dir()


def test_cli_prepare_generate_writes_root_and_tables(tmp_path):
    from typer.testing import CliRunner

    from mtrack_cli.main import app

    params = tmp_path / "params.yaml"
    params.write_text("generate:\n  train_floor_plans: 1\n  unseen_floor_plans: 1\n  objects_per_task: 6\n"
                      "  validate: geometry\n  workers: 1\n")
    out = tmp_path / "gen"
    res = CliRunner().invoke(app, ["prepare", "--generate", "--n-train", "6", "--n-valid", "2", "--seed", "5",
                                   "--out", str(out), "--params", str(params)])
    assert res.exit_code == 0, res.output
    assert len(list((out / "json_2.1.0" / "train").glob("*/*/traj_data.json"))) == 6
    assert (out / "procgen.json").is_file() and (out / "tasks.parquet").is_file()
