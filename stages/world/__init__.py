"""The world: a household simulator on ALFRED's rules that rebuilds ALFRED floor plans.

    from stages.world import Simulator, load_alfred_scene, replay_trajectory
    sim = Simulator(load_alfred_scene(traj, alfred_root))
    res = sim.step("PickupObject", mask=mask)   # or object_id=...
    frame = sim.render()

See docs/architecture.md for the contract other stages rely on.
"""

from stages.world.env import ENV_ID, AlfredEnv, make_vec, register
from stages.world.reconstruct import load_alfred_scene
from stages.world.render import Frame, Renderer
from stages.world.replay import ReplayResult, replay_trajectory
from stages.world.scene import AgentPose, Scene, WorldObject
from stages.world.sim import Simulator, StepResult, VisibleObject

register()

__all__ = [
    "ENV_ID", "AlfredEnv", "make_vec", "AgentPose", "Frame", "Renderer", "ReplayResult", "Scene",
    "Simulator", "StepResult", "VisibleObject", "WorldObject", "load_alfred_scene", "replay_trajectory",
]
