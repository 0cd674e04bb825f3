"""Every figure of the paper in stages/report/paper.py, read again from the paper's own text."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from stages.report import paper

TEXT = Path(__file__).resolve().parents[2].parent / "shared" / "seeds" / "000_2f6bf580d3184f75.txt"


@pytest.fixture(scope="module")
def text() -> str:
    if not TEXT.is_file():
        pytest.skip(f"the paper's text is not at {TEXT}")
    return TEXT.read_text()


def numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"(?<![\w.])\d+\.\d+", line)]


def test_table_1_and_3(text):
    lines = text.splitlines()
    macros = {("lstm", False): "EnhancedLSTM", ("lstm", True): "LSTMMilestone",
              ("vlnbert", False): "EnhancedVLNBERT", ("vlnbert", True): "VLNBERTMilestone"}
    for key, macro in macros.items():
        (line,) = [ln for ln in lines if re.match(rf"\s*\\{macro} &", ln)]
        v = paper.TEST_RESULTS[key]
        assert numbers(line) == [v[g][m] for g in ("unseen", "seen") for m in ("SR", "PLWSR", "GC")]
    minus, plus = ([numbers(ln) for ln in lines if re.match(rf"\s*\$\\bm\{{\{s}\}}\$ & \d", ln)][0] for s in "-+")
    for i, agent in enumerate(("lstm", "vlnbert")):
        d = paper.TRAIN_TEST_SR[agent]
        assert minus[2 * i : 2 * i + 2] == [d[(False, False)], d[(False, True)]]
        assert plus[2 * i : 2 * i + 2] == [d[(True, False)], d[(True, True)]]


def test_table_4(text):
    body = text[text.index(r"\textbf{RL} & \textbf{ALFRED-OD}"):text.index(r"\label{tab_ablation}")]
    rows = [numbers(ln) for ln in body.splitlines() if len(numbers(ln)) == 4]
    assert rows == [list(paper.ABLATION[a][r]) for a in ("lstm", "vlnbert") for r in paper.ABLATION_ROWS]


def test_the_supplement_s_error_and_task_type_tables(text):
    body = text[text.index(r"\textbf{Error Types}"):text.index(r"\label{tab:first_fatal}")]
    counts = [[int(x) for x in re.findall(r"&\s*(\d+)", ln)] for ln in body.splitlines()]
    assert [c for c in counts if len(c) == 4] == [list(c) for _, _, c in paper.ERROR_TABLE]
    body = text[text.index(r"\textbf{Task Type}"):text.index(r"\label{tab:milestone_count}")]
    names = {v: k for k, v in paper.TASK_TYPE_NAMES.items()}
    seen = 0
    for ln in body.splitlines():
        m = re.match(r"\s*(.+?)\s*&\s*(\d+)\s*&\s*(\d+)", ln)
        if m and m.group(1).replace("\\&", "&") in names:
            t = names[m.group(1).replace("\\&", "&")]
            assert (paper.TASK_COMPLETION["unseen"][t], paper.TASK_COMPLETION["seen"][t]) == (
                int(m.group(2)), int(m.group(3)))
            seen += 1
    assert seen == len(paper.TASK_TYPE_NAMES)
