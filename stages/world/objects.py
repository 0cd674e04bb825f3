"""The per-type table of ALFRED's object vocabulary: box extent, properties and state sources.

Every object type that appears in ALFRED's layouts (``FloorPlanN-objects.json``), in the objectIds of
its trajectories and in its sliced pieces has a row. Extents are typical AI2-THOR sizes in metres
(x, y, z) for the object at rotation 0; they are the only geometry the world has, so the renderer,
the visibility test and the 1.5 m reachability label all read them from here. Pickupable types and
compact fixtures take their extent and anchor from a fit to ALFRED's own train bboxes
(stages/world/calibrate.py -> fitted_extents.py) where one exists; the hand table is its prior. A type missing from
the table gets :data:`DEFAULT_EXTENT` and a warning naming it (never a silent guess).
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

DEFAULT_EXTENT = (0.2, 0.2, 0.2)

# Where an objectId's / object pose's y sits on the box: the box bottom, its centre or its top.
BOTTOM, CENTER, TOP = "bottom", "center", "top"


@dataclass(frozen=True)
class TypeInfo:
    """Fixed facts about one object type (AI2-THOR 2.1 as ALFRED uses it)."""

    name: str
    extent: tuple[float, float, float]  # x, y, z in metres
    pickupable: bool = False
    receptacle: bool = False
    openable: bool = False
    toggleable: bool = False
    sliceable: bool = False
    heat_source: bool = False  # Microwave: toggled on, heats what is inside
    cool_source: bool = False  # Fridge: closed, cools what is inside
    clean_source: bool = False  # SinkBasin / BathtubBasin: cleaned under a running Faucet
    static: bool = False  # furniture and fixtures: never move, not pickupable
    dirtyable: bool = False
    anchor: str = BOTTOM  # where the id's / pose's y sits on the box
    contained: bool = False  # receptacle that holds things inside (a container), not on top
    slices: int = 0  # pieces a SliceObject makes (TypeSliced_0 .. TypeSliced_{n-1})
    starts_open: bool = False  # AI2-THOR's default state (laptops and boxes start open)

    @property
    def sliced_type(self) -> str:
        return f"{self.name}Sliced"


def _t(name: str, ext: tuple[float, float, float], flags: str = "", anchor: str = BOTTOM, slices: int = 0) -> TypeInfo:
    """Build a row from a flag string: P pickupable, R receptacle, O openable, T toggleable,
    S sliceable, H heat, C cool, W clean (water basin), X static, D dirtyable, I contains inside,
    B begins open."""
    return TypeInfo(
        name=name, extent=ext, pickupable="P" in flags, receptacle="R" in flags, openable="O" in flags,
        toggleable="T" in flags, sliceable="S" in flags, heat_source="H" in flags, cool_source="C" in flags,
        clean_source="W" in flags, static="X" in flags, dirtyable="D" in flags, anchor=anchor,
        contained="I" in flags, slices=slices, starts_open="B" in flags,
    )


_ROWS = [
    # --- small pickupable objects ------------------------------------------------------------
    _t("AlarmClock", (0.15, 0.12, 0.08), "P"),
    _t("Apple", (0.09, 0.10, 0.09), "PS", CENTER, slices=8),
    _t("AppleSliced", (0.08, 0.09, 0.025), "P", CENTER),
    _t("BaseballBat", (0.07, 0.85, 0.07), "P"),
    _t("BasketBall", (0.24, 0.24, 0.24), "P", CENTER),
    _t("Book", (0.20, 0.04, 0.26), "PO"),
    _t("Boots", (0.20, 0.30, 0.30), "P"),
    _t("Bowl", (0.17, 0.07, 0.17), "PRD"),
    _t("Box", (0.40, 0.30, 0.40), "PROB"),
    _t("Bread", (0.14, 0.14, 0.30), "PS", CENTER, slices=10),
    _t("BreadSliced", (0.12, 0.12, 0.03), "P", CENTER),
    _t("ButterKnife", (0.20, 0.02, 0.03), "P"),
    _t("CD", (0.12, 0.01, 0.12), "P"),
    _t("Candle", (0.07, 0.15, 0.07), "P"),
    _t("CellPhone", (0.07, 0.02, 0.14), "P"),
    _t("Cloth", (0.28, 0.02, 0.28), "PD"),
    _t("CreditCard", (0.09, 0.01, 0.055), "P"),
    _t("Cup", (0.09, 0.12, 0.09), "PRD"),
    _t("DishSponge", (0.10, 0.04, 0.07), "P"),
    _t("Egg", (0.05, 0.06, 0.05), "PS", CENTER),
    _t("Fork", (0.20, 0.02, 0.03), "P"),
    _t("Footstool", (0.40, 0.35, 0.40), "P"),
    _t("Glassbottle", (0.08, 0.28, 0.08), "P"),
    _t("HandTowel", (0.25, 0.35, 0.06), "P"),
    _t("Kettle", (0.20, 0.22, 0.20), "PO"),
    _t("KeyChain", (0.07, 0.02, 0.07), "P"),
    _t("Knife", (0.30, 0.02, 0.04), "P"),
    _t("Ladle", (0.30, 0.06, 0.08), "P"),
    _t("Laptop", (0.35, 0.25, 0.25), "POTB"),
    _t("Lettuce", (0.17, 0.16, 0.17), "PS", CENTER, slices=8),
    _t("LettuceSliced", (0.15, 0.14, 0.03), "P", CENTER),
    _t("Mug", (0.10, 0.11, 0.10), "PRD"),
    _t("Newspaper", (0.30, 0.03, 0.40), "P"),
    _t("Pan", (0.45, 0.07, 0.28), "PRD"),
    _t("PaperTowelRoll", (0.11, 0.26, 0.11), "P", CENTER),  # its pose is its middle: rolls on counters sit 0.1 m above mugs
    _t("Pen", (0.14, 0.015, 0.015), "P"),
    _t("Pencil", (0.18, 0.015, 0.015), "P"),
    _t("PepperShaker", (0.05, 0.11, 0.05), "P"),
    _t("Pillow", (0.50, 0.15, 0.35), "P"),
    _t("Plate", (0.24, 0.03, 0.24), "PRD"),
    _t("Plunger", (0.12, 0.45, 0.12), "P"),
    _t("Pot", (0.28, 0.16, 0.28), "PRD"),
    _t("Potato", (0.09, 0.07, 0.12), "PS", CENTER, slices=9),
    _t("PotatoSliced", (0.09, 0.07, 0.02), "P", CENTER),
    _t("RemoteControl", (0.05, 0.03, 0.17), "P"),
    _t("SaltShaker", (0.05, 0.11, 0.05), "P"),
    _t("ScrubBrush", (0.10, 0.22, 0.10), "P"),
    _t("SoapBar", (0.09, 0.04, 0.06), "P"),
    _t("SoapBottle", (0.08, 0.20, 0.08), "P"),
    _t("Spatula", (0.32, 0.04, 0.08), "P"),
    _t("Spoon", (0.18, 0.02, 0.04), "P"),
    _t("SprayBottle", (0.10, 0.25, 0.08), "P"),
    _t("Statue", (0.12, 0.25, 0.12), "P"),
    _t("TeddyBear", (0.30, 0.40, 0.25), "P"),
    _t("TennisRacket", (0.30, 0.70, 0.05), "P"),
    _t("TissueBox", (0.13, 0.13, 0.24), "P"),
    _t("ToiletPaper", (0.11, 0.11, 0.11), "P"),
    _t("Tomato", (0.09, 0.08, 0.09), "PS", CENTER, slices=7),
    _t("TomatoSliced", (0.09, 0.08, 0.015), "P", CENTER),
    _t("Towel", (0.40, 0.60, 0.06), "P"),
    _t("Vase", (0.14, 0.28, 0.14), "P"),
    _t("Watch", (0.05, 0.02, 0.05), "P"),
    _t("WateringCan", (0.30, 0.25, 0.15), "P"),
    _t("WineBottle", (0.08, 0.32, 0.08), "P"),
    # --- furniture and fixtures: receptacles -----------------------------------------------------
    _t("ArmChair", (0.90, 0.95, 0.90), "RX"),
    _t("Bathtub", (1.60, 0.55, 0.80), "RX"),
    _t("BathtubBasin", (1.40, 0.35, 0.65), "RXWI", CENTER),
    _t("Bed", (1.80, 0.60, 2.10), "RX"),
    _t("Cabinet", (0.45, 0.60, 0.45), "ROXI", CENTER),
    _t("Cart", (0.70, 0.90, 0.50), "RX"),
    _t("CoffeeMachine", (0.30, 0.40, 0.30), "RTX"),
    _t("CoffeeTable", (1.10, 0.45, 0.65), "RX"),
    _t("CounterTop", (1.60, 0.05, 0.70), "RX", TOP),
    _t("Desk", (1.40, 0.78, 0.70), "RX"),
    _t("DiningTable", (1.60, 0.78, 1.00), "RX"),
    _t("Drawer", (0.50, 0.18, 0.30), "ROXI", CENTER),  # depth: ALFRED's bboxes say 0.24 (calibrate.fit_type)
    _t("Dresser", (1.20, 0.90, 0.55), "RX"),
    _t("Fridge", (0.80, 1.80, 0.75), "ROXCI"),
    _t("GarbageCan", (0.35, 0.40, 0.35), "RXI"),
    _t("HandTowelHolder", (0.30, 0.15, 0.10), "RX", CENTER),
    _t("LaundryHamper", (0.50, 0.60, 0.50), "RXI"),
    _t("Microwave", (0.55, 0.32, 0.42), "ROTXHI"),
    _t("Ottoman", (0.70, 0.45, 0.70), "RX"),
    _t("Safe", (0.45, 0.45, 0.45), "ROXI"),
    _t("Shelf", (0.80, 0.04, 0.20), "RX", CENTER),  # depth: ALFRED's bboxes say 0.13
    _t("SideTable", (0.60, 0.70, 0.50), "RX"),
    _t("Sink", (0.70, 0.25, 0.55), "RX", TOP),
    _t("SinkBasin", (0.55, 0.18, 0.45), "RXWI", CENTER),
    _t("Sofa", (2.00, 0.85, 0.95), "RX"),
    _t("StoveBurner", (0.25, 0.03, 0.25), "RX", TOP),
    _t("TVStand", (1.50, 0.55, 0.50), "RX"),
    _t("Toaster", (0.25, 0.22, 0.18), "RTX"),
    _t("Toilet", (0.45, 0.75, 0.70), "RX"),  # its lid never blocks a PutObject in ALFRED
    _t("ToiletPaperHanger", (0.15, 0.12, 0.12), "RX", CENTER),
    _t("TowelHolder", (0.50, 0.10, 0.10), "RX", CENTER),
    # --- furniture and fixtures: not receptacles ---------------------------------------------
    _t("Blinds", (1.20, 1.20, 0.05), "OX", CENTER),
    _t("Chair", (0.50, 0.95, 0.50), "X"),
    _t("Curtains", (1.50, 2.00, 0.10), "X", CENTER),
    _t("DeskLamp", (0.25, 0.45, 0.25), "TX"),
    _t("Faucet", (0.12, 0.25, 0.20), "TX"),
    _t("FloorLamp", (0.40, 1.60, 0.40), "TX"),
    _t("HousePlant", (0.35, 0.60, 0.35), "X"),
    _t("Lamp", (0.30, 0.50, 0.30), "TX"),
    _t("LaundryHamperLid", (0.50, 0.05, 0.50), "X"),
    _t("LightSwitch", (0.08, 0.12, 0.03), "TX", CENTER),
    _t("Mirror", (0.80, 1.00, 0.05), "X", CENTER),
    _t("Painting", (0.80, 0.60, 0.05), "X", CENTER),
    _t("Poster", (0.50, 0.70, 0.02), "X", CENTER),
    _t("ShowerCurtain", (1.40, 1.90, 0.05), "OX", CENTER),
    _t("ShowerDoor", (1.00, 1.90, 0.05), "OX", CENTER),
    _t("ShowerGlass", (1.00, 1.90, 0.05), "X", CENTER),
    _t("ShowerHead", (0.15, 0.15, 0.20), "X", CENTER),
    _t("StoveKnob", (0.05, 0.05, 0.05), "TX", CENTER),
    _t("Television", (1.00, 0.60, 0.10), "TX"),
    _t("Window", (1.20, 1.20, 0.05), "X", CENTER),
]

# The hand-made table (typical AI2-THOR sizes), the prior of the calibration.
HAND_TYPES: dict[str, TypeInfo] = {r.name: r for r in _ROWS}


def _calibrated(rows: dict[str, TypeInfo]) -> dict[str, TypeInfo]:
    """The table with the extents and anchors fitted to ALFRED's train bboxes where a fit exists
    (stages/world/fitted_extents.py, written by ``mtrack world calibrate``)."""
    from stages.world.fitted_extents import FITTED

    out = dict(rows)
    for name, (extent, anchor) in FITTED.items():
        if name in out:
            out[name] = dataclasses.replace(out[name], extent=tuple(extent), anchor=anchor)
    return out


TYPES: dict[str, TypeInfo] = _calibrated(HAND_TYPES)

# Tools that slice (ALFRED: SliceObject needs a knife in hand).
SLICING_TOOLS = frozenset({"Knife", "ButterKnife"})

_warned: set[str] = set()


def type_info(object_type: str, warn: bool = True) -> TypeInfo:
    """The row for ``object_type``; an unknown type gets the default extent and a warning naming it."""
    info = TYPES.get(object_type)
    if info is not None:
        return info
    if warn and object_type not in _warned:
        _warned.add(object_type)
        warnings.warn(
            f"unknown object type '{object_type}': using the default extent {DEFAULT_EXTENT} m "
            "and no properties (add it to stages/world/objects.py)",
            UnknownTypeWarning,
            stacklevel=2,
        )
    return TypeInfo(name=object_type, extent=DEFAULT_EXTENT)


def unknown_type_message(where, object_type: str, what: str) -> str:
    """The warning for a type the table lacks (it gets the default box): ``where`` and ``what`` name it."""
    return f"{where}: unknown object type '{object_type}' ({what}): default extent {DEFAULT_EXTENT} m"


class UnknownTypeWarning(UserWarning):
    """An object type that the table does not know (the message names it)."""


def type_of_id(object_id: str) -> str:
    """The object type an ALFRED objectId names.

    ``Type|x|y|z`` -> Type; a child part such as ``Sink|...|SinkBasin`` or a sliced piece
    ``Apple|...|AppleSliced_3`` -> that part's type (SinkBasin, AppleSliced).
    """
    parts = object_id.split("|")
    if len(parts) > 4:
        tail = parts[4]
        if "Sliced_" in tail:
            return tail.rsplit("_", 1)[0]
        return tail
    return parts[0]


def object_id(object_type: str, x: float, y: float, z: float) -> str:
    """AI2-THOR's id for an object at (x, y, z): ``Type|+01.23|-00.45|+02.00`` (2 decimals, signed)."""
    return f"{object_type}|{_fmt(x)}|{_fmt(y)}|{_fmt(z)}"


def _fmt(v: float) -> str:
    r = round(v, 2)
    if r == 0:
        # AI2-THOR writes a negative value that rounds to zero as "00.00" (no sign), others "+00.00"
        return "00.00" if v < 0 else "+00.00"
    return f"{r:+06.2f}"


def id_position(object_id_: str) -> tuple[float, float, float]:
    """The (x, y, z) encoded in an objectId (of its root object for child parts)."""
    parts = object_id_.split("|")
    try:
        return float(parts[1]), float(parts[2]), float(parts[3])
    except (IndexError, ValueError) as exc:
        raise ValueError(f"objectId '{object_id_}' does not encode a position (Type|x|y|z)") from exc
