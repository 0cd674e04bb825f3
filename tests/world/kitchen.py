"""A tiny hand-built kitchen (no ALFRED files needed) for dynamics tests."""

from __future__ import annotations

import numpy as np

from stages.world.objects import TYPES
from stages.world.scene import AgentPose, Scene, WorldObject


def obj(oid: str, t: str, center, size=None, **state) -> WorldObject:
    info = TYPES[t]
    return WorldObject(object_id=oid, object_type=t, center=np.array(center, float),
                       size=np.array(size if size is not None else info.extent, float), pickupable=info.pickupable,
                       receptacle=info.receptacle, openable=info.openable, toggleable=info.toggleable,
                       sliceable=info.sliceable, static=info.static, **state)


def kitchen() -> Scene:
    """Agent at (0, 0) facing +z (rotation 0), looking 30 degrees down, with a counter 0.9 m ahead
    holding an apple, a knife and a mug; a microwave on it, a fridge to the right, a sink to the left."""
    objs = [
        obj("CounterTop|+00.00|+00.90|+01.00", "CounterTop", (0.0, 0.875, 1.0), (1.6, 0.05, 0.6)),
        obj("Apple|+00.00|+00.95|+00.90", "Apple", (0.0, 0.95, 0.9), parent="CounterTop|+00.00|+00.90|+01.00"),
        obj("Knife|+00.30|+00.91|+00.85", "Knife", (0.3, 0.91, 0.85), parent="CounterTop|+00.00|+00.90|+01.00"),
        obj("Mug|-00.30|+00.90|+00.90", "Mug", (-0.3, 0.955, 0.9), parent="CounterTop|+00.00|+00.90|+01.00"),
        obj("Microwave|+00.55|+00.90|+01.10", "Microwave", (0.55, 1.06, 1.1)),
        obj("Fridge|+01.20|+00.00|+00.00", "Fridge", (1.2, 0.9, 0.0), (0.75, 1.8, 0.8)),
        obj("Sink|-01.20|+00.90|+00.00", "Sink", (-1.2, 0.775, 0.0), (0.55, 0.25, 0.7)),
        obj("Sink|-01.20|+00.90|+00.00|SinkBasin", "SinkBasin", (-1.2, 0.8, 0.0), (0.45, 0.18, 0.55)),
        obj("Faucet|-01.45|+00.90|+00.00", "Faucet", (-1.45, 1.02, 0.0), (0.1, 0.25, 0.12)),
    ]
    reachable = {(x, z) for x in range(-2, 3) for z in range(-2, 2)}
    reachable -= {(0, 1), (1, 1), (-1, 1)}  # the counter row
    return Scene(floor_plan="FloorPlanTest", reachable=reachable, objects={o.object_id: o for o in objs},
                 bounds=(-1.8, 1.8, -1.0, 1.5), start=AgentPose(0.0, 0.0, 0, 30, 0.9))
