"""`mtrack world replay | render | show` on the generated world, and their errors."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.artifacts import read_json, read_table
from stages.world.stage import FRAMES_SCHEMA, REPLAY_SCHEMA
from tests.conftest import split_tasks_by_type

runner = CliRunner()


def test_replay_writes_table_and_summary(generated_root, tmp_path):
    r = runner.invoke(app, ["world", "replay", "--alfred", str(generated_root), "--split", "valid_seen",
                            "--out", str(tmp_path), "--limit", "2"])
    assert r.exit_code == 0, r.output
    df = read_table(tmp_path / "replay_valid_seen.parquet", REPLAY_SCHEMA)
    assert len(df) == 2 and df["success"].dtype == bool
    s = read_json(tmp_path / "replay_valid_seen.json", "world.replay_summary")
    assert s["n"] == 2 and s["successes"] == int(df["success"].sum())
    assert "expert replays succeed" in r.output


def test_render_writes_shards_the_detector_reads(generated_root, tmp_path):
    r = runner.invoke(app, ["world", "render", "--alfred", str(generated_root), "--split", "valid_seen",
                            "--out", str(tmp_path), "--max-trajectories", "1", "--every", "10"])
    assert r.exit_code == 0, r.output
    idx = read_table(tmp_path / "valid_seen" / "index.parquet", FRAMES_SCHEMA)
    assert len(idx) > 0 and idx["reachable"].any()
    shard = tmp_path / "valid_seen" / idx["shard"].iloc[0]
    with np.load(shard) as z:
        meta = json.loads(str(z["meta"]))
        rgb, inst = z["rgb"], z["instance"]
    assert rgb.shape[1:] == (300, 300, 3) and inst.shape == rgb.shape[:3] and len(meta) == len(rgb)
    row = idx.iloc[0]
    m = inst[row["frame"]] == row["object_index"]
    assert int(m.sum()) == row["pixels"]
    ys, xs = np.nonzero(m)
    assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == (row["x0"], row["y0"], row["x1"], row["y1"])
    assert meta[row["frame"]]["object_ids"][row["object_index"]] == row["object_id"]
    from stages.detect.shards import ShardFrames

    assert len(ShardFrames(tmp_path / "valid_seen")) == len(meta)


def test_show_writes_a_png(generated_root, tmp_path):
    out = tmp_path / "strip.png"
    task = split_tasks_by_type(generated_root, "valid_seen")["pick_and_place_simple"][0].split("/")[0]
    r = runner.invoke(app, ["world", "show", task, "--alfred", str(generated_root), "--out", str(out), "--frames", "4"])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_errors_are_one_line(generated_root, tmp_path):
    r = runner.invoke(app, ["world", "replay", "--alfred", str(tmp_path / "nope"), "--split", "valid_seen"])
    assert r.exit_code == 2 and "not a directory" in r.output
    r = runner.invoke(app, ["world", "show", "no-such-task", "--alfred", str(generated_root), "--out", str(tmp_path / "x.png")])
    assert r.exit_code == 2 and "no trajectory 'no-such-task'" in r.output
    r = runner.invoke(app, ["world", "replay", "--alfred", str(generated_root), "--split", "bogus", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "bogus" in r.output


def test_a_leave_one_out_replay_has_files_of_its_own(generated_root, tmp_path):
    r = runner.invoke(app, ["world", "replay", "--alfred", str(generated_root), "--split", "valid_seen",
                            "--out", str(tmp_path), "--limit", "2", "--leave-one-out"])
    assert r.exit_code == 0, r.output
    assert not (tmp_path / "replay_valid_seen.parquet").exists()
    df = read_table(tmp_path / "replay_valid_seen_leave_one_out.parquet", REPLAY_SCHEMA)
    s = read_json(tmp_path / "replay_valid_seen_leave_one_out.json", "world.replay_summary")
    assert len(df) == 2 and s["n"] == 2 and s["own_sight_lines"] is False
