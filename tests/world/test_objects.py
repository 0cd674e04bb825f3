"""The type table covers ALFRED's vocabulary and the id helpers reproduce AI2-THOR's ids."""

from __future__ import annotations

import json
import warnings

import pytest

from stages.world.objects import TYPES, UnknownTypeWarning, id_position, object_id, type_info, type_of_id


def test_every_layout_and_sliced_type_is_in_the_table(alfred_root):
    seen: set[str] = set()
    for f in (alfred_root / "layouts").glob("*-objects.json"):
        seen.update(json.loads(f.read_text()))
    for f in (alfred_root / "layouts").glob("*-openable.json"):
        seen.update(type_of_id(k) for k in json.loads(f.read_text()))
    missing = sorted(t for t in seen if t not in TYPES)
    assert not missing
    for t in ("Apple", "Bread", "Lettuce", "Potato", "Tomato"):
        assert TYPES[t].sliceable and TYPES[t].slices >= 7  # ALFRED uses up to Lettuce _7, Potato _8
        assert TYPES[t + "Sliced"].pickupable


def test_properties_follow_alfred_rules():
    assert TYPES["Microwave"].heat_source and TYPES["Microwave"].openable and TYPES["Microwave"].toggleable
    assert TYPES["Fridge"].cool_source and TYPES["Fridge"].openable
    assert TYPES["SinkBasin"].clean_source and TYPES["BathtubBasin"].clean_source
    assert TYPES["Faucet"].toggleable and TYPES["Faucet"].static
    assert TYPES["Mug"].pickupable and TYPES["Mug"].receptacle and not TYPES["Mug"].static
    assert not TYPES["CounterTop"].pickupable and TYPES["CounterTop"].static


def test_unknown_type_gets_default_extent_and_a_warning_naming_it():
    with pytest.warns(UnknownTypeWarning, match="Spaceship"):
        info = type_info("Spaceship")
    assert info.extent == (0.2, 0.2, 0.2) and not info.pickupable
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        type_info("Mug")


@pytest.mark.parametrize("oid", [
    "Mug|+00.35|+00.90|-01.20", "Knife|00.00|+00.79|+06.54", "CounterTop|-01.87|+00.95|-01.21",
])
def test_object_id_round_trips(oid):
    x, y, z = id_position(oid)
    assert object_id(type_of_id(oid), x if oid.split("|")[1] != "00.00" else -0.001, y, z) == oid


def test_type_of_child_and_sliced_ids():
    assert type_of_id("Sink|-04.19|+00.92|+03.28|SinkBasin") == "SinkBasin"
    assert type_of_id("Apple|-04.16|+00.84|+03.41|AppleSliced_1") == "AppleSliced"
    assert type_of_id("Fridge|-00.32|00.00|+03.60") == "Fridge"
