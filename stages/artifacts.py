"""Versioned artifacts shared by every stage: Parquet tables and JSON metrics.

Every file is written atomically (a temporary file in the same directory, then ``os.replace``),
so an interrupted or failed stage never leaves a half-written artifact behind. Each Parquet
file carries ``mtrack.schema`` (name and version), ``mtrack.params`` (the resolved parameters
that produced it) and ``mtrack.inputs`` (the input paths) in its key-value metadata; readers
check the schema and name the file, column and expected type on any mismatch.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from stages.errors import ArtifactError, MtrackError

# mkstemp and mkdtemp create files 0600 and folders 0700; an artifact gets the modes the user's umask
# gives anything else (read once, at import, while nothing runs beside it).
_UMASK = os.umask(0o022)
os.umask(_UMASK)

SCHEMA_KEY = b"mtrack.schema"
PARAMS_KEY = b"mtrack.params"
INPUTS_KEY = b"mtrack.inputs"


@dataclass(frozen=True)
class Schema:
    """A named, versioned table layout: column name -> Arrow type, in order."""

    name: str
    version: int
    columns: Mapping[str, pa.DataType]
    # Columns that may be absent in files written by older minor revisions of this version.
    optional: frozenset[str] = field(default_factory=frozenset)
    # Older versions whose files serve a reader that asks only for columns they hold (a column
    # added since is then an error naming the file's version, not a silent gap).
    readable: frozenset[int] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        object.__setattr__(self, "readable", frozenset(self.readable))

    @property
    def arrow(self) -> pa.Schema:
        return pa.schema([pa.field(k, t) for k, t in self.columns.items()])

    @property
    def tag(self) -> str:
        return f"{self.name}/v{self.version}"


# A file name may hold up to 255 bytes on the file systems mtrack targets.
_NAME_MAX = 255


def plain_name(name: str, option: str) -> str:
    """``name`` if it is a plain folder or file name (one path component), else an error naming ``option``.

    Names a user types become path components under an output folder; a separator, ``.``, ``..``
    or an absolute path would put the artifact (or a ``--fresh`` deletion) outside that folder.
    """
    reason = None
    if not name.strip():
        reason = "it is empty"
    elif name in (".", ".."):
        reason = f"'{name}' names a folder above or at the output folder"
    elif "/" in name or "\\" in name:
        reason = "it holds a path separator"
    elif any(ord(c) < 32 or ord(c) == 127 for c in name):
        reason = "it holds a control character"
    else:
        try:
            if len(os.fsencode(name)) > _NAME_MAX:
                reason = f"it is longer than {_NAME_MAX} bytes"
        except UnicodeError:
            reason = "it cannot be encoded as a file name"
    if reason:
        raise MtrackError(f"{option}: {name!r} is not a plain name ({reason}): give one folder name")
    return name


def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return the ones created, deepest first."""
    made = []
    p = folder
    while not p.exists() and p != p.parent:
        made.append(p)
        p = p.parent
    folder.mkdir(parents=True, exist_ok=True)
    return made


def _remove_empty(folders: list[Path]) -> None:
    """Undo :func:`_make_parents` after a failed write: a failed stage leaves no empty folders behind."""
    for f in folders:
        try:
            f.rmdir()
        except OSError:
            return


@contextlib.contextmanager
def _naming(path: Path) -> Iterator[None]:
    """Give an OSError that names no file (a full disk while writing) the artifact's path."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            raise OSError(exc.errno, exc.strerror or str(exc), os.fspath(path)) from exc
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    On any exception the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    made = _make_parents(path.parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or ".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        with _naming(path):
            yield tmp_path
            os.chmod(tmp_path, 0o666 & ~_UMASK)
            os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        _remove_empty(made)
        raise


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str | os.PathLike]) -> Iterator[list[Path]]:
    """Temporary paths beside ``paths`` that are renamed into place together, all or none.

    The last path is the set's completion mark: it is removed before the others are replaced and
    renamed into place last, so a reader that finds it finds the rest of the same set. On any
    exception every temporary file is removed and the old files are left as they were.
    """
    paths = [Path(p) for p in paths]
    tmps: list[Path] = []
    made: list[Path] = []
    try:
        with _naming(paths[-1].parent):
            for p in paths:
                made += _make_parents(p.parent)
                fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
                os.close(fd)
                tmps.append(Path(tmp))
            yield list(tmps)
            with contextlib.suppress(FileNotFoundError):
                paths[-1].unlink()
            for tmp, p in zip(tmps, paths, strict=True):
                os.chmod(tmp, 0o666 & ~_UMASK)
                os.replace(tmp, p)
    except BaseException:
        for tmp in tmps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        _remove_empty(made)
        raise


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty staging folder beside ``path``; on success it replaces ``path`` whole.

    The old folder is renamed aside, the staging folder renamed in, the old one deleted; on any
    exception the staging folder is deleted and ``path`` is left as it was.
    """
    path = Path(path)
    made = _make_parents(path.parent)
    staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".staging", dir=path.parent))
    try:
        with _naming(path):
            yield staging
            os.chmod(staging, 0o777 & ~_UMASK)
            old = None
            if path.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
                os.replace(path, old / path.name)
            os.replace(staging, path)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_empty(made)
        raise


def _jsonable(obj: Any) -> Any:
    """Turn dataclasses, paths and numpy scalars into plain JSON values."""
    from dataclasses import asdict, is_dataclass

    if is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalar
        return obj.item()
    return obj


def write_table(
    data: pd.DataFrame | pa.Table,
    path: str | os.PathLike,
    schema: Schema,
    params: Any = None,
    inputs: Sequence[str | os.PathLike] = (),
) -> Path:
    """Write ``data`` as Parquet at ``path`` under ``schema``, atomically, with provenance metadata."""
    path = Path(path)
    if isinstance(data, pd.DataFrame):
        missing = [c for c in schema.columns if c not in data.columns and c not in schema.optional]
        if missing:
            raise ArtifactError(f"{path}: cannot write {schema.tag}: missing column(s) {', '.join(missing)}")
        cols = [c for c in schema.columns if c in data.columns]
        arrow_schema = pa.schema([pa.field(c, schema.columns[c]) for c in cols])
        try:
            table = pa.Table.from_pandas(data[cols], schema=arrow_schema, preserve_index=False)
        except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError) as exc:
            raise ArtifactError(f"{path}: cannot write {schema.tag}: {exc}") from exc
    else:
        table = data
        _check_arrow_schema(table.schema, schema, path)
    meta = dict(table.schema.metadata or {})
    meta.pop(b"pandas", None)
    meta[SCHEMA_KEY] = json.dumps({"name": schema.name, "version": schema.version}).encode()
    meta[PARAMS_KEY] = json.dumps(_jsonable(params) if params is not None else {}).encode()
    meta[INPUTS_KEY] = json.dumps([os.fspath(p) for p in inputs]).encode()
    table = table.replace_schema_metadata(meta)
    with atomic_path(path, ".parquet") as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return path


def _check_arrow_schema(actual: pa.Schema, schema: Schema, path: Path) -> None:
    names = set(actual.names)
    for col, typ in schema.columns.items():
        if col not in names:
            if col in schema.optional:
                continue
            raise ArtifactError(f"{path}: column '{col}' is missing (expected {typ} for {schema.tag})")
        got = actual.field(col).type
        if not _types_compatible(got, typ):
            raise ArtifactError(f"{path}: column '{col}' has type {got}, expected {typ} for {schema.tag}")


def _types_compatible(got: pa.DataType, want: pa.DataType) -> bool:
    if got.equals(want):
        return True
    # Parquet round-trips large/small string and dictionary-encoded variants; accept those.
    if pa.types.is_dictionary(got):
        return _types_compatible(got.value_type, want)
    if (pa.types.is_string(got) or pa.types.is_large_string(got)) and (
        pa.types.is_string(want) or pa.types.is_large_string(want)
    ):
        return True
    if pa.types.is_null(got):
        return True
    return False


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """Return ``{'schema': {...}, 'params': {...}, 'inputs': [...]}`` from a Parquet artifact."""
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"{path}: no such artifact")
    try:
        meta = pq.read_schema(path).metadata or {}
    except (pa.ArrowInvalid, OSError) as exc:
        raise ArtifactError(f"{path}: not a readable Parquet file ({exc})") from exc
    out: dict[str, Any] = {}
    for key, name in ((SCHEMA_KEY, "schema"), (PARAMS_KEY, "params"), (INPUTS_KEY, "inputs")):
        if key in meta:
            out[name] = json.loads(meta[key])
    return out


def read_table(path: str | os.PathLike, schema: Schema, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """Read a Parquet artifact, checking that it was written under ``schema`` (same name and version)."""
    arrow = read_arrow(path, schema, columns)
    return arrow.to_pandas()


def read_arrow(path: str | os.PathLike, schema: Schema, columns: Sequence[str] | None = None) -> pa.Table:
    path = Path(path)
    meta = read_metadata(path)
    tag = meta.get("schema")
    if tag is None:
        raise ArtifactError(f"{path}: metadata field 'mtrack.schema' is missing (expected {schema.tag})")
    version = tag.get("version")
    older = tag.get("name") == schema.name and version in schema.readable
    if tag.get("name") != schema.name or (version != schema.version and not older):
        raise ArtifactError(
            f"{path}: metadata field 'mtrack.schema' is {tag.get('name')}/v{version}, expected {schema.tag}"
        )
    actual = pq.read_schema(path)
    if older:
        wanted = list(columns) if columns else list(schema.columns)
        lacking = [c for c in wanted if c in schema.columns and c not in actual.names]
        if lacking:
            raise ArtifactError(
                f"{path}: column '{lacking[0]}' is missing: the file is {schema.name}/v{version}, which predates it "
                f"({schema.tag} has it; rewrite the file with the current mtrack)"
            )
        schema = Schema(schema.name, schema.version, {c: t for c, t in schema.columns.items() if c in actual.names})
    _check_arrow_schema(actual, schema, path)
    try:
        return pq.read_table(path, columns=list(columns) if columns else None)
    except (pa.ArrowInvalid, OSError) as exc:
        raise ArtifactError(f"{path}: cannot read ({exc})") from exc


def read_torch(path: str | os.PathLike, what: str, map_location: Any = "cpu") -> Any:
    """Load a torch file holding tensors and plain data only (``weights_only=True``: loading it can
    run no code); any failure is one error line naming the file and ``what`` it should be."""
    import torch  # heavy: only the commands that read models pay for it

    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: {'is a folder, not a' if path.is_dir() else 'no such'} {what}")
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises many types for truncated, foreign or code-carrying files
        msg = str(exc)
        if msg.startswith("Weights only load failed"):  # the cause sits between torch's advice paragraphs
            middle = [p.strip() for p in msg.split("\n\n")[1:] if p.strip() and not p.strip().startswith("Check the")]
            msg = "a weights-only load refuses it: " + " ".join(middle).split("WeightsUnpickler error:")[-1].strip()
        else:
            msg = f"{type(exc).__name__}: {msg}"
        text = " ".join(msg.split())
        raise ArtifactError(f"{path}: not a readable {what} ({text[:200]}{'...' if len(text) > 200 else ''})") from exc


def write_json(obj: Any, path: str | os.PathLike, schema_name: str, version: int = 1) -> Path:
    """Write a JSON document with an ``mtrack.schema`` header, atomically."""
    path = Path(path)
    doc = {"mtrack.schema": {"name": schema_name, "version": version}, **_jsonable(obj)}
    with atomic_path(path, ".json") as tmp:
        tmp.write_text(json.dumps(doc, indent=2, sort_keys=False) + "\n")
    return path


def read_json_file(path: str | os.PathLike) -> Any:
    """Any JSON file's document; a file that is not UTF-8 or not JSON (truncated, say) is one error naming it."""
    path = Path(path)
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ArtifactError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from exc
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{path}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from exc
    except RecursionError as exc:
        raise ArtifactError(f"{path}: JSON nested too deeply to read") from exc


def read_json(path: str | os.PathLike, schema_name: str, version: int = 1) -> dict[str, Any]:
    """Read a JSON artifact written by :func:`write_json`, checking its schema header."""
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"{path}: no such artifact")
    doc = read_json_file(path)
    tag = doc.pop("mtrack.schema", None) if isinstance(doc, dict) else None
    if tag != {"name": schema_name, "version": version}:
        raise ArtifactError(f"{path}: field 'mtrack.schema' is {tag}, expected {schema_name}/v{version}")
    return doc
