"""The world's renderer: egocentric RGB, instance segmentation and depth of a box Scene.

    from stages.world.render import Renderer, Frame, overlay
    r = Renderer(width=300, height=300, fov=60.0)
    frame = r.render(scene, pose)          # Frame: rgb, instance, depth (z-depth), object_ids, ...
    r.visible_objects(frame, scene, pose)  # [VisibleObject(object_id, object_type, pixels, bbox, distance)]
    overlay(frame)                         # RGB with the segmentation tinted on, for people
"""

from stages.world.render.overlay import instance_colours, overlay
from stages.world.render.renderer import BASINS, Frame, Renderer, VisibleObject, box_distance

__all__ = ["BASINS", "Frame", "Renderer", "VisibleObject", "box_distance", "instance_colours", "overlay"]
