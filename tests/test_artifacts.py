"""The shared artifact module: schema metadata, validation messages, atomic writes."""

from __future__ import annotations

import json

import pandas as pd
import pyarrow as pa
import pytest

from stages.artifacts import Schema, read_json, read_metadata, read_table, write_json, write_table
from stages.errors import ArtifactError

SCHEMA = Schema("test.things", 1, {"name": pa.string(), "n": pa.int32(), "score": pa.float64()})


def test_roundtrip_with_provenance(tmp_path):
    df = pd.DataFrame({"name": ["a", "b"], "n": [1, 2], "score": [0.5, 1.5]})
    p = write_table(df, tmp_path / "t.parquet", SCHEMA, params={"lr": 0.1}, inputs=["in.json"])
    back = read_table(p, SCHEMA)
    assert back.to_dict("list") == df.to_dict("list")
    meta = read_metadata(p)
    assert meta == {"schema": {"name": "test.things", "version": 1}, "params": {"lr": 0.1}, "inputs": ["in.json"]}


def test_wrong_schema_version_and_type_are_named(tmp_path):
    df = pd.DataFrame({"name": ["a"], "n": [1], "score": [0.5]})
    p = write_table(df, tmp_path / "t.parquet", SCHEMA)
    with pytest.raises(ArtifactError, match=r"t.parquet: metadata field 'mtrack.schema' is test.things/v1, expected test.things/v2"):
        read_table(p, Schema("test.things", 2, SCHEMA.columns))
    wrong = Schema("test.things", 1, {"name": pa.string(), "n": pa.string(), "score": pa.float64()})
    with pytest.raises(ArtifactError, match=r"column 'n' has type int32, expected string"):
        read_table(p, wrong)
    missing = Schema("test.things", 1, {**SCHEMA.columns, "extra": pa.bool_()})
    with pytest.raises(ArtifactError, match=r"column 'extra' is missing"):
        read_table(p, missing)


def test_failed_write_leaves_previous_file(tmp_path):
    p = write_table(pd.DataFrame({"name": ["a"], "n": [1], "score": [0.5]}), tmp_path / "t.parquet", SCHEMA)
    before = p.read_bytes()
    with pytest.raises(ArtifactError, match="missing column"):
        write_table(pd.DataFrame({"name": ["b"]}), p, SCHEMA)
    with pytest.raises(ArtifactError):
        write_table(pd.DataFrame({"name": ["b"], "n": ["not a number"], "score": [1.0]}), p, SCHEMA)
    assert p.read_bytes() == before
    assert [x.name for x in tmp_path.iterdir()] == ["t.parquet"]


def test_json_schema_header(tmp_path):
    p = write_json({"SR": 0.5}, tmp_path / "m.json", "test.metrics")
    assert read_json(p, "test.metrics") == {"SR": 0.5}
    with pytest.raises(ArtifactError, match="expected other/v1"):
        read_json(p, "other")
    (tmp_path / "bad.json").write_text("{nope")
    with pytest.raises(ArtifactError, match="bad.json: not valid JSON"):
        read_json(tmp_path / "bad.json", "test.metrics")
    assert json.loads(p.read_text())["mtrack.schema"] == {"name": "test.metrics", "version": 1}


def test_artifacts_get_the_umasks_modes_not_mkstemps(tmp_path):
    """mkstemp's 0600 would hide every artifact from the other users of a shared machine."""
    import stat

    import stages.artifacts as art

    path = write_json({"a": 1}, tmp_path / "sub" / "m.json", "x")
    with art.atomic_dir(tmp_path / "folder") as d:
        (d / "f").write_text("x")
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~art._UMASK
    assert stat.S_IMODE((tmp_path / "folder").stat().st_mode) == 0o777 & ~art._UMASK


def test_a_set_of_files_is_renamed_in_together_or_not_at_all(tmp_path):
    from stages.artifacts import atomic_paths

    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    with atomic_paths([a, b]) as (ta, tb):
        ta.write_text("1")
        tb.write_text("1")
    with pytest.raises(RuntimeError), atomic_paths([a, b]) as (ta, tb):
        ta.write_text("2")
        raise RuntimeError("full disk")
    assert a.read_text() == b.read_text() == "1" and sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
    with pytest.raises(RuntimeError), atomic_paths([tmp_path / "new" / "c", tmp_path / "new" / "d"]):
        raise RuntimeError("interrupted")
    assert not (tmp_path / "new").exists()  # the folder it made for them is gone too
