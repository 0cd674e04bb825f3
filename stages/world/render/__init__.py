"""The world's renderer: egocentric RGB, instance segmentation and depth of a box Scene.

    from stages.world.render import Renderer, Frame, overlay
    r = Renderer(width=300, height=300, fov=60.0)   # horizontal FOV, degrees
    frame = r.render(scene, pose)          # Frame: rgb, instance, depth, object_ids, pixels, boxes, distances
    r.visible_objects(frame, scene, pose)  # [VisibleObject(object_id, object_type, pixels, bbox, distance)]
    r.distances(scene, pose)               # {objectId: camera-to-box distance} for every drawn object
    overlay(frame)                         # RGB with the segmentation tinted on, for people

Conventions (AI2-THOR's): camera at (pose.x, pose.y + 0.675, pose.z); rotation 0 looks along +z,
90 along +x (RotateRight turns clockwise seen from above); a positive horizon looks down.
Depth is z-depth in metres. instance indexes frame.object_ids (objects with at least one pixel,
in scene order), -1 for floor, walls, ceiling. Held and removed objects are not drawn. Open
openables and basin-like receptacles (BASINS) are drawn by their far faces, so what is inside
shows; closed ones hide it. Output is byte-identical for identical input. The kernels are
numba-compiled on first use (seconds) and cached on disk beside the sources.
"""

from stages.world.render.overlay import instance_colours, overlay
from stages.world.render.renderer import BASINS, Frame, Renderer, VisibleObject, box_distance

__all__ = ["BASINS", "Frame", "Renderer", "VisibleObject", "box_distance", "instance_colours", "overlay"]
