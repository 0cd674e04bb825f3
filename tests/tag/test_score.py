"""Entity extraction and P/R/F1 follow seqeval's (conlleval's) default conventions."""

from __future__ import annotations

import pytest

from stages.tag.score import EntityScore, entities


def test_entities_bioes():
    tags = ["O", "B-nav", "I-nav", "E-nav", "O", "S-inter", "S-inter"]
    assert entities(tags) == [("nav", 1, 4), ("inter", 5, 6), ("inter", 6, 7)]


def test_entities_lenient_like_conlleval():
    # I- after O starts a chunk; a type change splits; B- without E- still closes at O.
    assert entities(["I-nav", "E-nav"]) == [("nav", 0, 2)]
    assert entities(["B-nav", "I-inter", "O"]) == [("nav", 0, 1), ("inter", 1, 2)]
    assert entities(["B-inter", "I-inter"]) == [("inter", 0, 2)]
    assert entities(["B-nav", "B-nav"]) == [("nav", 0, 1), ("nav", 1, 2)]
    assert entities(["O", "O"]) == []


def test_precision_recall_f1_per_type():
    sc = EntityScore()
    sc.add(["S-nav", "O", "S-inter"], ["S-nav", "O", "O"], ["sink", "and", "knife"])
    sc.add(["B-inter", "E-inter", "O"], ["S-inter", "O", "S-nav"], ["butter", "knife", "x"])
    d = sc.as_dict()
    assert d["per_type"]["nav"]["precision"] == pytest.approx(50.0)
    assert d["per_type"]["nav"]["recall"] == pytest.approx(100.0)
    assert d["per_type"]["inter"]["f1"] == 0.0
    assert d["micro"]["precision"] == pytest.approx(100 / 3)
    assert d["micro"]["recall"] == pytest.approx(100 / 3)
    kinds = {c["kind"] for c in d["confusions"]}
    assert {"missed inter", "inter span", "spurious nav"} <= kinds
