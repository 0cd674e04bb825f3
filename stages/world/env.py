"""Gymnasium API of the world: env id ``mtrack/Alfred-v0``, wrappers and a vectorised constructor.

    env = gymnasium.make("mtrack/Alfred-v0", alfred_root="../shared/alfred", split="valid_seen")
    obs, info = env.reset(seed=0, options={"trajectory": traj, "repeat_idx": 0})   # or {"task": "<dir>/<trial>"}
    obs, reward, terminated, truncated, info = env.step({"action": 5, "mask": mask})

See AlfredEnv for the observation, action, reward and termination. ``info["objects"]`` has every
drawn object's visibility and distance (AI2-THOR's capsule distance), ``info["visible"]`` the
visible ones.
"""

from __future__ import annotations

import os
import string
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from stages.actions import ACTIONS, is_interaction
from stages.alfred.records import Trajectory
from stages.world.goals import episode_success, goal_conditions
from stages.world.reconstruct import load_alfred_scene
from stages.world.sim import MAX_FAILS, MAX_STEPS, Simulator, capsule_distance

ENV_ID = "mtrack/Alfred-v0"
CHARSET = frozenset(string.printable)
MAX_TEXT = 4000


def _ascii(text: str, limit: int = MAX_TEXT) -> str:
    """Text the observation space accepts: printable ASCII, at most ``limit`` characters."""
    return "".join(c if c in CHARSET else "?" for c in text)[:limit]


class AlfredEnv(gym.Env):
    """One ALFRED task at a time in the world: an RGB frame and the instructions in, ALFRED's actions out.

    ## Observation
    A dict: ``rgb``, the agent's (height, width, 3) uint8 view; ``goal``, the annotation's goal
    sentence, and ``instructions``, its step sentences joined by newlines (printable ASCII, at most
    4000 characters; other characters become "?"). Segmentation, depth, detections and one step
    sentence at a time come through the wrappers below.

    ## Action
    A dict: ``action``, an index into ``stages.actions.ACTIONS`` (0-4 MoveAhead, RotateLeft,
    RotateRight, LookUp, LookDown; 5-11 PickupObject, PutObject, OpenObject, CloseObject,
    ToggleObjectOn, ToggleObjectOff, SliceObject; 12 Stop), and ``mask``, a (height, width) binary
    mask naming an interaction's object (for PutObject the receptacle), resolved as ALFRED does to
    the frame's instance of highest IoU; navigation and Stop ignore it.

    ## Reward
    1 on the step that ends a successful episode, else 0. Success is ALFRED's rule
    (``stages.world.goals.episode_success``, shared with the runner and the report): every goal
    condition of the task holds when the episode ends, however it ends.

    ## Termination
    ``terminated`` at Stop or at the ``max_fails``-th failed action (ALFRED: 10); ``truncated`` at
    the ``max_steps``-th action (ALFRED: 1000) otherwise. Each step's ``info`` has
    ``goal_conditions`` (met, total) and ``success`` (True only on the last step of a successful
    episode), besides the last action's outcome, the pose and every drawn object's visibility.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, trajectories: Sequence[Trajectory] | None = None, alfred_root: str | os.PathLike | None = None,
                 split: str | None = None, width: int = 300, height: int = 300, fov: float = 60.0,
                 max_steps: int = MAX_STEPS, max_fails: int = MAX_FAILS, render_mode: str | None = "rgb_array") -> None:
        if trajectories is None and alfred_root is not None and split is not None:
            from stages.alfred.reader import iter_split, locate

            trajectories = list(iter_split(locate(alfred_root), split))
        self.trajectories = list(trajectories or [])
        self.alfred_root = alfred_root
        self.width, self.height, self.fov = width, height, fov
        self.max_steps, self.max_fails = max_steps, max_fails
        self.render_mode = render_mode
        self.action_space = spaces.Dict({
            "action": spaces.Discrete(len(ACTIONS)),
            "mask": spaces.MultiBinary([height, width]),
        })
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
            "goal": spaces.Text(MAX_TEXT, charset=string.printable, min_length=0),
            "instructions": spaces.Text(MAX_TEXT, charset=string.printable, min_length=0),
        })
        self.sim: Simulator | None = None
        self.traj: Trajectory | None = None
        self.repeat_idx = 0
        self._renderer = None

    # --- gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        traj = options.get("trajectory")
        task = options.get("task")
        if traj is None and task is not None:
            # The spelling: a Trajectory, or a task key "<task dir>/<trial>" of this env's list.
            if isinstance(task, Trajectory):
                traj = task
            else:
                traj = next((t for t in self.trajectories if t.task == task), None)
                if traj is None:
                    raise ValueError(f"AlfredEnv.reset: no trajectory '{task}' among the env's {len(self.trajectories)}")
            options = {**options, "trajectory": traj}
        if traj is None:
            if not self.trajectories:
                raise ValueError("AlfredEnv.reset: no trajectory given (options['trajectory']) and none to choose from")
            traj = self.trajectories[int(self.np_random.integers(len(self.trajectories)))]
        self.traj = traj
        n_ann = max(len(traj.annotations), 1)
        self.repeat_idx = int(options.get("repeat_idx", self.np_random.integers(n_ann) if "trajectory" not in options else 0))
        scene = load_alfred_scene(traj, options.get("alfred_root", self.alfred_root))
        if self._renderer is None:
            from stages.world.render import Renderer

            self._renderer = Renderer(width=self.width, height=self.height, fov=self.fov)
        self.sim = Simulator(scene, renderer=self._renderer, max_steps=self.max_steps, max_fails=self.max_fails)
        return self._obs(), self._info(None)

    def step(self, action: dict[str, Any]):
        if self.sim is None:
            raise RuntimeError("AlfredEnv.step called before reset")
        a = int(action["action"])
        if not 0 <= a < len(ACTIONS):
            raise ValueError(f"action {a} is outside 0..{len(ACTIONS) - 1}")
        name = ACTIONS[a]
        mask = action.get("mask") if is_interaction(name) else None
        res = self.sim.step(name, mask=None if mask is None else np.asarray(mask).astype(bool))
        met, total = goal_conditions(self.sim, self.traj.task_type, self.traj.pddl)
        terminated = self.sim.state.stopped or self.sim.state.failures >= self.sim.max_fails
        truncated = not terminated and self.sim.state.steps >= self.sim.max_steps
        success = (terminated or truncated) and episode_success(met, total)
        info = self._info(res)
        info.update(goal_conditions=(met, total), success=success)
        return self._obs(), float(success), bool(terminated), bool(truncated), info

    def render(self):
        return None if self.sim is None else self.sim.render().rgb

    # --- helpers -------------------------------------------------------------------------
    def _obs(self) -> dict[str, Any]:
        ann = self.traj.annotation(self.repeat_idx) if self.traj.annotations else None
        return {
            "rgb": self.sim.render().rgb.copy(),  # the frame is cached; callers keep what they get
            "goal": _ascii(ann.task_desc if ann else ""),
            "instructions": _ascii("\n".join(ann.high_descs) if ann else ""),
        }

    def _info(self, res) -> dict[str, Any]:
        sim = self.sim
        vis = {v.object_id: v for v in sim.visible_objects()}
        drawn = [o for o in sim.scene.objects.values() if not (o.held or o.removed)]
        dist = capsule_distance(sim.pose, np.array([o.lo for o in drawn]).reshape(-1, 3),
                                np.array([o.hi for o in drawn]).reshape(-1, 3))
        objects = {
            o.object_id: {"visible": o.object_id in vis and vis[o.object_id].reachable,
                          "in_view": o.object_id in vis, "distance": float(d)}
            for o, d in zip(drawn, dist, strict=True)
        }
        return {
            "task": self.traj.task, "repeat_idx": self.repeat_idx,
            "last_action": res.action if res else None, "last_action_success": res.success if res else True,
            "error": res.error if res else "", "object_id": res.object_id if res else None,
            "held": sim.held, "steps": sim.state.steps, "failures": sim.state.failures,
            "pose": (sim.pose.x, sim.pose.z, sim.pose.rotation, sim.pose.horizon),
            "visible": list(vis.values()), "objects": objects,
        }


class SegmentationWrapper(gym.ObservationWrapper):
    """Adds ``obs["instance"]`` (H,W int32, index into ``info["object_ids"]``, -1 = none)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        h, w = env.unwrapped.height, env.unwrapped.width
        self.observation_space = spaces.Dict({**env.observation_space.spaces,
                                              "instance": spaces.Box(-1, 1 << 20, (h, w), np.int32)})

    def observation(self, obs):
        return {**obs, "instance": self.env.unwrapped.sim.render().instance.copy()}

    def reset(self, **kw):
        obs, info = super().reset(**kw)
        info["object_ids"] = list(self.env.unwrapped.sim.render().object_ids)
        return obs, info

    def step(self, action):
        obs, r, te, tr, info = super().step(action)
        info["object_ids"] = list(self.env.unwrapped.sim.render().object_ids)
        return obs, r, te, tr, info


class DepthWrapper(gym.ObservationWrapper):
    """Adds ``obs["depth"]`` (H,W float32 z-depth in metres)."""

    def __init__(self, env: gym.Env, far: float = 10.0) -> None:
        super().__init__(env)
        h, w = env.unwrapped.height, env.unwrapped.width
        self.observation_space = spaces.Dict({**env.observation_space.spaces,
                                              "depth": spaces.Box(0.0, np.float32(far), (h, w), np.float32)})
        self.far = np.float32(far)

    def observation(self, obs):
        return {**obs, "depth": np.minimum(self.env.unwrapped.sim.render().depth, self.far).astype(np.float32)}


class DetectionsWrapper(gym.Wrapper):
    """Puts a predictor's detections of the current frame in ``info["detections"]``
    (a list of stages.detect Detection; the oracle reads the simulator's ground truth)."""

    def __init__(self, env: gym.Env, predictor) -> None:
        super().__init__(env)
        self.predictor = predictor

    def _detect(self, obs, info):
        info["detections"] = self.predictor.predict([obs["rgb"]], sims=[self.env.unwrapped.sim])[0]
        return info

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        return obs, self._detect(obs, info)

    def step(self, action):
        obs, r, te, tr, info = self.env.step(action)
        return obs, r, te, tr, self._detect(obs, info)


class InstructionWrapper(gym.ObservationWrapper):
    """Feeds one step instruction at a time: ``obs["instruction"]`` is the sentence of the current
    subgoal index, which the caller (a milestone tracker) moves with :meth:`advance` / :meth:`set_index`."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Dict({**env.observation_space.spaces,
                                              "instruction": spaces.Text(MAX_TEXT, charset=string.printable, min_length=0),
                                              "instruction_index": spaces.Discrete(64)})
        self.index = 0

    def set_index(self, k: int) -> None:
        self.index = max(0, int(k))

    def advance(self) -> None:
        self.index += 1

    def reset(self, **kw):
        self.index = 0
        return super().reset(**kw)

    def observation(self, obs):
        u = self.env.unwrapped
        ann = u.traj.annotation(u.repeat_idx)
        k = min(self.index, max(len(ann.high_descs) - 1, 0))
        text = ann.high_descs[k] if ann.high_descs else ""
        return {**obs, "instruction": _ascii(text), "instruction_index": min(k, 63)}


def make_vec(n: int, trajectories: Sequence[Trajectory] | None = None, wrappers: Sequence = (), **kwargs):
    """``n`` envs in one process (gymnasium SyncVectorEnv), each wrapped by ``wrappers`` in order."""

    def factory():
        env: gym.Env = AlfredEnv(trajectories=trajectories, **kwargs)
        for w in wrappers:
            env = w(env)
        return env

    return gym.vector.SyncVectorEnv([factory for _ in range(n)])


def register() -> None:
    """Register ``mtrack/Alfred-v0`` with gymnasium (idempotent; done on importing stages.world)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="stages.world.env:AlfredEnv")
