"""Property: random bytes in place of any input file a command reads (params, JSON, Parquet,
checkpoints, arrays) give exit 2 and one stderr line naming that file: no traceback, nothing written.

Every command runs in-process on one small set of valid inputs (a generated world, an evaluation
run, rendered frames, a tiny detector); each example replaces one file and puts it back after.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.params import SECTIONS
from tests.commands import argv

runner = CliRunner()


def _invoke(*args) -> None:
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output


def _milestones(world: Path, path: Path) -> None:
    """Builder milestones for every valid_unseen annotation: one navigation target per step."""
    from stages.artifacts import write_table
    from stages.track.milestones import MILESTONES_SCHEMA

    rows = []
    for e in json.loads((world / "splits" / "oct21.json").read_text())["valid_unseen"]:
        rows += [{"task": e["task"], "split": "valid_unseen", "repeat_idx": e["repeat_idx"], "step": s,
                  "high_idxs": [s], "targets": ["table"], "types": ["nav"]} for s in range(3)]
    write_table(pd.DataFrame(rows), path, MILESTONES_SCHEMA, params={"split": "valid_unseen"})


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    from stages.world.procgen import GenerateParams, generate
    from tests.detect.conftest import TINY_YAML, write_split

    d = tmp_path_factory.mktemp("hostile")
    world = d / "world"
    generate(GenerateParams(seed=3, validate="geometry", workers=1, n_train=2, n_valid=2, train_floor_plans=1,
                            unseen_floor_plans=1, objects_per_task=6), world)
    params = d / "params.yaml"
    params.write_text(yaml.safe_dump({**yaml.safe_load(TINY_YAML), "evaluate": {"bootstrap": 20}}))
    p = ["--params", params]
    _invoke("prepare", "--alfred", world, "--out", d / "prepare", *p)
    _invoke("evaluate", "--split", "valid_unseen", "--alfred", world, "--out", d / "runs", "--workers", "1",
            "--limit", "1", "--run", "r", *p)
    write_split(d / "frames", "train", 2, seed=0, per_shard=2)
    write_split(d / "frames", "valid_unseen", 2, seed=1, per_shard=2)
    _invoke("detect", "train", "--frames", d / "frames", "--out", d / "detector", *p)
    _milestones(world, d / "milestones.parquet")
    for folder in ("model", "agent"):  # a milestone builder's and a learned agent's: only ever read as the file under attack
        (d / folder).mkdir()
        (d / folder / "model.pt").write_bytes(b"")
    (d / "score_valid_seen.json").write_text(json.dumps({"all": {"per_type": {"nav": {"f1": 90.0},
                                                                              "inter": {"f1": 95.0}}}}))
    first = json.loads((world / "splits" / "oct21.json").read_text())["valid_unseen"][0]["task"]
    traj = world / "json_2.1.0" / "valid_unseen" / first / "traj_data.json"
    floor_plan = json.loads(traj.read_text())["scene"]["floor_plan"]
    train = sorted((world / "json_2.1.0" / "train").glob("*/*/traj_data.json"))[0]
    return {
        "dir": d, "params": params, "world": world, "runs": d / "runs", "frames": d / "frames",
        "checkpoint": d / "detector" / "checkpoint.pt", "detector": d / "detector", "milestones": d / "milestones.parquet", "model": d / "model", "agent": d / "agent",
        "score": d / "score_valid_seen.json", "plan": d / "prepare" / "actions.parquet", "task": first,
        "splits": world / "splits" / "oct21.json", "traj": traj, "train_traj": train,
        "layout": world / "layouts" / f"{floor_plan}-layout.npy",
        "openable": world / "layouts" / f"{floor_plan}-openable.json",
        "episodes": d / "runs" / "r" / "episodes.parquet", "steps": d / "runs" / "r" / "steps.parquet",
        "metrics": d / "runs" / "r" / "metrics.json", "run_json": d / "runs" / "r" / "run.json",
        "shard": d / "frames" / "valid_unseen" / "shard_00000.npz",
        "train_shard": d / "frames" / "train" / "shard_00000.npz", "model_pt": d / "model" / "model.pt",
        "agent_pt": d / "agent" / "model.pt",
    }


# (command, the input replaced by random bytes); "out" is where the command writes ("in place": an
# input folder it resumes from, which must come out unchanged).
CASES = [
    ("prepare", "params"), ("prepare", "splits"), ("prepare", "traj"),
    ("prepare --generate", "params"),
    ("evaluate", "params"), ("evaluate", "splits"), ("evaluate", "traj"), ("evaluate", "layout"),
    ("evaluate", "openable"), ("evaluate", "milestones"), ("evaluate --perception detector", "checkpoint"),
    ("evaluate --agent lstm", "agent_pt"), ("train-agent", "params"),
    ("evaluate resume", "run_json"),
    ("world replay", "params"), ("world replay", "splits"), ("world replay", "traj"), ("world replay", "layout"),
    ("world render", "traj"), ("world render", "layout"), ("world show", "traj"), ("world show", "openable"),
    ("world calibrate", "params"), ("world calibrate", "train_traj"),
    ("tag", "params"), ("tag", "model_pt"), ("tag train", "params"), ("tag score", "model_pt"),
    ("detect", "params"), ("detect", "checkpoint"), ("detect", "shard"),
    ("detect train", "params"), ("detect train", "train_shard"), ("detect train resume", "checkpoint"),
    ("detect score", "checkpoint"), ("detect score", "shard"),
    ("report results", "params"), ("report results", "episodes"), ("report results", "metrics"),
    ("report errors", "steps"), ("report errors", "plan"), ("report ablation", "episodes"),
    ("report tasks", "metrics"), ("report builder", "score"), ("report all", "params"),
    ("report results", "run_json"), ("report 2x2", "episodes"), ("train-agent --binary", "agent_pt"),
]
# Commands that resume from a folder they write into: it must come out as it was.
IN_PLACE = {
    "evaluate resume": (["evaluate", "--split", "valid_unseen", "--alfred", "{world}", "--out", "{runs}",
                         "--workers", "1", "--limit", "1", "--run", "r"], "runs"),
    "detect train resume": (["detect", "train", "--frames", "{frames}", "--out", "{detector}"], "detector"),
}


def _command(name: str, paths: dict[str, Path], out: Path) -> tuple[list[str], Path]:
    """argv, and the folder that must be left as it was (``out``: it must not appear)."""
    if name in IN_PLACE:
        args, kept = IN_PLACE[name]
        return [*argv(args, **paths), "--params", str(paths["params"])], paths[kept]
    return [*argv(name, **{**paths, "out": out}), "--params", str(paths["params"])], out


def _digest(folder: Path) -> dict[str, str]:
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _valid(key: str, data: bytes, original: bytes) -> bool:
    """Bytes that happen to be a valid input of their kind (an empty YAML file, a truncated one that
    still parses): not what this test is about (and the command would run in earnest)."""
    if data.strip() == original.strip():  # only trailing whitespace cut off
        return True
    if key == "params":
        try:
            doc = yaml.safe_load(data.decode("utf-8"))
        except (UnicodeDecodeError, yaml.YAMLError):
            return False
        # sections the command does not read are not checked key by key
        return doc is None or (isinstance(doc, dict) and all(k in SECTIONS and isinstance(v, dict | None)
                                                              for k, v in doc.items()))
    if key in ("layout", "shard", "train_shard"):
        try:
            np.load(io.BytesIO(data))
        except Exception:
            return False
        return True
    return False


@pytest.mark.parametrize(("command", "key"), CASES, ids=[f"{c}:{k}" for c, k in CASES])
@settings(max_examples=4, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_random_bytes_in_an_input_are_one_error_line(inputs, command, key, data):
    from stages.world import reconstruct

    victim = inputs[key]
    original = victim.read_bytes()
    junk = data.draw(st.one_of(st.binary(max_size=400), st.integers(0, max(0, len(original) - 1)).map(
        lambda n: original[:n])), label="bytes")
    assume(not _valid(key, junk, original))
    out = inputs["dir"] / "out"
    shutil.rmtree(out, ignore_errors=True)
    args, kept = _command(command, inputs, out)
    before = _digest(kept) if kept != out else None
    victim.write_bytes(junk)
    try:
        res = runner.invoke(app, args)
    finally:
        victim.write_bytes(original)
        reconstruct.floor_plan_index.cache_clear()  # an in-process cache would hide the bytes from the next
        reconstruct._static_objects.cache_clear()
    assert res.exception is None or isinstance(res.exception, SystemExit), \
        f"{type(res.exception).__name__}: {res.exception}"
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and lines[0].startswith("error: "), res.output
    assert victim.name in lines[0], lines[0]
    if before is None:
        assert not out.exists(), sorted(p.name for p in out.rglob("*"))
    else:
        assert _digest(kept) == before
