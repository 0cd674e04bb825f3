"""Typed hyperparameters from ``params.yaml``.

``params.yaml`` holds one top-level section per stage (``prepare``, ``world``, ``tag``, ...). Each
stage declares a ``@dataclass`` of its parameters with defaults; :func:`load_section` fills it.

Precedence, lowest to highest:
  1. the dataclass defaults (so a missing params.yaml still runs),
  2. the stage's section in ``params.yaml``,
  3. CLI flags (``overrides``), for ad-hoc runs.
Unknown keys and values of the wrong type are errors that name the file and the key.
"""

from __future__ import annotations

import dataclasses
import os
import re
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import yaml

from stages.errors import ParamsError

T = TypeVar("T")

DEFAULT_PARAMS = Path("params.yaml")
# Every stage's section (stages/<stage>/params.py); any other top-level key is a typo.
SECTIONS = ("prepare", "generate", "tag", "report", "detect", "world", "track", "agents", "evaluate", "train_agent")


def read_params_file(path: str | os.PathLike = DEFAULT_PARAMS, missing_ok: bool | None = None) -> dict[str, Any]:
    """Read params.yaml as a mapping of sections.

    A missing file is an empty mapping only where ``missing_ok`` (by default: only for the
    default ./params.yaml, so that a checkout without one runs on the defaults); a file that was
    asked for by name must exist. Syntax errors are one line with the file, line and column.
    """
    path = Path(path)
    if missing_ok is None:
        missing_ok = path == DEFAULT_PARAMS
    if not path.exists() and not path.is_symlink():
        if missing_ok:
            return {}
        raise ParamsError(f"{path}: no such params file")
    if path.is_dir():
        raise ParamsError(f"{path}: is a folder, not a params file")
    if not path.is_file():
        raise ParamsError(f"{path}: is not a regular file (a device, a pipe or a link loop), not a params file")
    try:
        doc = yaml.safe_load(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ParamsError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from exc
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        what = " ".join(str(exc.problem or exc.context or "syntax error").split())
        raise ParamsError(f"{path}: not valid YAML at {where}: {what}") from exc
    except yaml.YAMLError as exc:
        raise ParamsError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from exc
    if doc is None:  # an empty file (a falsy scalar such as 0 or [] is no mapping either)
        return {}
    if not isinstance(doc, dict):
        raise ParamsError(f"{path}: expected a mapping of sections at the top level")
    for name, section in doc.items():
        if section is not None and not isinstance(section, Mapping):
            raise ParamsError(f"{path}: section '{name}' must be a mapping of keys, got {section!r:.40}")
    return doc


def _coerce(value: Any, typ: Any, where: str) -> Any:
    origin = typing.get_origin(typ)
    args = typing.get_args(typ)
    if typ is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except ParamsError as exc:
                errors.append(str(exc))
        raise ParamsError(errors[0] if errors else f"{where}: cannot be {value!r}")
    if dataclasses.is_dataclass(typ):
        if not isinstance(value, Mapping):
            raise ParamsError(f"{where}: expected a mapping, got {value!r}")
        return build(typ, value, where)
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            raise ParamsError(f"{where}: expected a list, got {value!r}")
        inner = args[0] if args else Any
        items = [_coerce(v, inner, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ParamsError(f"{where}: expected a mapping, got {value!r}")
        return dict(value)
    if typ is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0", "yes", "no"):
            return value.lower() in ("true", "1", "yes")
        raise ParamsError(f"{where}: expected true/false, got {value!r}")
    if typ is int:
        if isinstance(value, bool):
            raise ParamsError(f"{where}: expected an integer, got {value!r}")
        if isinstance(value, int):
            return value
        if isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                pass
        raise ParamsError(f"{where}: expected an integer, got {value!r}")
    if typ is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
        raise ParamsError(f"{where}: expected a number, got {value!r}")
    if typ is str:
        if isinstance(value, str):
            return value
        if isinstance(value, int | float) and not isinstance(value, bool):
            return str(value)
        raise ParamsError(f"{where}: expected a string, got {value!r}")
    if typ is Path:
        return Path(value)
    return value


@dataclass(frozen=True)
class Range:
    """The values a numeric parameter may take: ``lo``/``hi`` bounds, each closed unless marked open."""

    lo: float | None = None
    hi: float | None = None
    open_lo: bool = False
    open_hi: bool = False

    def __str__(self) -> str:
        if self.hi is None:
            return f"{'greater than' if self.open_lo else 'at least'} {self.lo:g}"
        if self.lo is None:
            return f"{'less than' if self.open_hi else 'at most'} {self.hi:g}"
        return f"in {'(' if self.open_lo else '['}{self.lo:g}, {self.hi:g}{')' if self.open_hi else ']'}"

    def holds(self, v: float) -> bool:
        if v != v:  # NaN is in no range
            return False
        lo_ok = self.lo is None or (v > self.lo if self.open_lo else v >= self.lo)
        hi_ok = self.hi is None or (v < self.hi if self.open_hi else v <= self.hi)
        return lo_ok and hi_ok


AT_LEAST_1 = Range(1)
NON_NEGATIVE = Range(0)
POSITIVE = Range(0, open_lo=True)
PROBABILITY = Range(0, 1)


def check_ranges(params: Any, ranges: Mapping[str, Range]) -> None:
    """Raise ValueError naming the first field of ``params`` outside its range (``build`` adds the file)."""
    for name, rng in ranges.items():
        value = getattr(params, name)
        if value is not None and not rng.holds(value):
            raise ValueError(f"{name} must be {rng}, got {value!r}")


def build(cls: type[T], values: Mapping[str, Any], where: str) -> T:
    """Build dataclass ``cls`` from ``values``, rejecting unknown keys and wrong types."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ParamsError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(fields)})")
    kwargs = {k: _coerce(v, hints[k], f"{where}.{k}") for k, v in values.items()}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ParamsError(f"{where}: {exc}") from exc


def load_section(
    cls: type[T],
    section: str,
    path: str | os.PathLike | None = DEFAULT_PARAMS,
    overrides: Mapping[str, Any] | None = None,
) -> T:
    """Load section ``section`` of params.yaml into ``cls``, then apply non-None ``overrides``.

    Override keys may be dotted (``"train.lr"``) to reach nested dataclasses.
    """
    doc = read_params_file(path) if path is not None else {}
    unknown = sorted(str(k) for k in doc if k not in SECTIONS and k != section)
    if unknown:
        raise ParamsError(f"{path}: unknown section(s) {', '.join(repr(k) for k in unknown)} "
                          f"(known: {', '.join(SECTIONS)})")
    raw = doc.get(section, {}) or {}
    if not isinstance(raw, Mapping):
        raise ParamsError(f"{path}: section '{section}' must be a mapping")
    try:
        merged: dict[str, Any] = _deep_copy(raw)
    except RecursionError as exc:
        raise ParamsError(f"{path}: section '{section}' holds itself (a YAML alias inside its own anchor)") from exc
    for key, value in (overrides or {}).items():
        if value is None:
            continue
        node = merged
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    try:
        return build(cls, merged, f"{path}:{section}" if path is not None else section)
    except ParamsError as exc:
        # An override that is out of range came from a flag, not from the file the message names.
        flagged = [k for k, v in (overrides or {}).items() if v is not None and re.search(
            rf"(^|[\s.:]){re.escape(k.split('.')[-1])}( |:)", str(exc))]
        if flagged:
            raise ParamsError(f"{exc} (set by a command-line flag)") from exc
        raise


def _deep_copy(m: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _deep_copy(v) if isinstance(v, Mapping) else v for k, v in m.items()}


def as_dict(params: Any) -> dict[str, Any]:
    """The resolved parameters as a plain dict, for artifact metadata and checkpoints."""
    from stages.artifacts import _jsonable

    return _jsonable(params)
