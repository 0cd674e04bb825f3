"""precision "auto": bfloat16 only where the hardware computes it, resolved once in the params."""

import pytest

from stages import precision
from stages.detect.params import DetectParams, TrainParams
from stages.tag.params import TagParams


@pytest.mark.parametrize("native, expected", [(True, "bfloat16"), (False, "float32")])
def test_auto_follows_the_cpu_and_explicit_values_stay(monkeypatch, native, expected):
    monkeypatch.setattr(precision, "native_bfloat16", lambda device="cpu": native)
    assert precision.resolve("auto") == expected
    assert precision.resolve("float32") == "float32" and precision.resolve("bfloat16") == "bfloat16"
    assert DetectParams(train=TrainParams(precision="auto")).train.precision == expected
    assert DetectParams(train=TrainParams(precision="bfloat16")).train.precision == "bfloat16"
    assert TagParams(precision="auto").precision == expected


def test_bad_precision_names_the_field():
    with pytest.raises(ValueError, match="train.precision is 'float16'"):
        TrainParams(precision="float16")
    with pytest.raises(ValueError, match="precision is 'half'"):
        TagParams(precision="half")

