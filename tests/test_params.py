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


def test_precedence_defaults_file_flags(tmp_path):
    p = tmp_path / "params.yaml"
    assert load_section(Section, "s", p) == Section()  # no file: defaults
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
    with pytest.raises(ParamsError, match="not valid YAML"):
        load_section(Section, "s", p)
