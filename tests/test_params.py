"""params.yaml -> typed dataclasses, with the documented precedence and clear errors."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from stages.errors import ParamsError
from stages.params import load_section


@dataclass
class Inner:
    lr: float = 0.1
    epochs: int = 2


@dataclass
class Section:
    name: str = "default"
    flag: bool = False
    sizes: list[int] = field(default_factory=lambda: [1, 2])
    train: Inner = field(default_factory=Inner)
    maybe: str | None = None


def test_precedence_defaults_file_flags(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_section(Section, "s") == Section()  # no ./params.yaml: defaults
    p = tmp_path / "params.yaml"
    p.write_text("s:\n  name: file\n  train:\n    lr: 0.5\n")
    got = load_section(Section, "s", p)
    assert got.name == "file" and got.train.lr == 0.5 and got.train.epochs == 2
    got = load_section(Section, "s", p, {"name": "flag", "train.epochs": 7, "flag": None})
    assert got.name == "flag" and got.train.lr == 0.5 and got.train.epochs == 7 and got.flag is False


def test_errors_name_the_file_and_key(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("s:\n  nme: typo\n")
    with pytest.raises(ParamsError, match=r"params.yaml:s: unknown key\(s\) nme"):
        load_section(Section, "s", p)
    p.write_text("s:\n  train:\n    epochs: many\n")
    with pytest.raises(ParamsError, match=r"params.yaml:s.train.epochs: expected an integer, got 'many'"):
        load_section(Section, "s", p)
    p.write_text("s: [1, 2\n")
    with pytest.raises(ParamsError, match=r"params.yaml: not valid YAML at line 2, column 1: expected ',' or ']'"):
        load_section(Section, "s", p)


def test_a_params_file_asked_for_by_name_must_exist(tmp_path):
    with pytest.raises(ParamsError, match=r"missing.yaml: no such params file"):
        load_section(Section, "s", tmp_path / "missing.yaml")
    with pytest.raises(ParamsError, match=r"is a folder, not a params file"):
        load_section(Section, "s", tmp_path)


@pytest.mark.parametrize(("text", "match"), [
    ("evalute:\n  workers: 1\n", r"params.yaml: unknown section\(s\) 'evalute' \(known: prepare,"),
    (b"s:\n  name: caf\xe9\n", r"params.yaml: not UTF-8 text"),
    ("s: &x\n  name: a\n  train: *x\n", r"params.yaml: section 's' holds itself"),
    ("s:\n\tname: a\n", r"params.yaml: not valid YAML at line 2, column 1: found character '\\t'"),
])
def test_unknown_sections_encodings_and_loops_name_the_file(tmp_path, text, match):
    p = tmp_path / "params.yaml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ParamsError, match=match):
        load_section(Section, "s", p)
