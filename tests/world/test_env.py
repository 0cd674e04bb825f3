"""The Gymnasium API on the generated world: registered id, check_env, success rule, wrappers, vectorised constructor."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import stages.world  # noqa: F401  (registers mtrack/Alfred-v0)
from stages.actions import ACTIONS
from stages.alfred import iter_split, locate
from stages.world.env import (
    ENV_ID,
    AlfredEnv,
    DepthWrapper,
    DetectionsWrapper,
    InstructionWrapper,
    SegmentationWrapper,
    make_vec,
)


@pytest.fixture(scope="module")
def trajs(generated_root):
    return [t for _, t in zip(range(2), iter_split(locate(generated_root), "valid_seen"), strict=False)]


def test_registered_env_passes_check_env(trajs, generated_root):
    env = gym.make(ENV_ID, trajectories=trajs, alfred_root=generated_root, width=64, height=64)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0, options={"trajectory": trajs[1], "repeat_idx": 1})
    assert obs["rgb"].shape == (64, 64, 3) and obs["goal"] == trajs[1].annotation(1).task_desc[:4000]
    assert info["task"] == trajs[1].task
    _, info = env.reset(seed=0, options={"task": trajs[0].task})
    assert info["task"] == trajs[0].task and info["repeat_idx"] == 0
    # Every drawn object's visibility and distance is in info.
    assert info["objects"] and all({"visible", "distance"} <= set(v) for v in info["objects"].values())


def test_step_returns_the_five_tuple_and_counts_failures(trajs, generated_root):
    env = AlfredEnv(trajectories=trajs, alfred_root=generated_root, width=64, height=64)
    env.reset(seed=0, options={"trajectory": trajs[0]})
    empty = np.zeros((64, 64), np.uint8)
    out = env.step({"action": ACTIONS.index("PickupObject"), "mask": empty})
    obs, reward, terminated, truncated, info = out
    assert reward == 0.0 and not terminated and not truncated
    assert not info["last_action_success"] and info["failures"] == 1
    obs, reward, terminated, truncated, info = env.step({"action": ACTIONS.index("Stop"), "mask": empty})
    assert terminated and reward == 0.0 and not info["success"]


def expert_step(env, a):
    """One expert action through the env, its mask the target's pixels (the receptacle for PutObject)."""
    mask = np.zeros((env.height, env.width), np.uint8)
    if a.object_id:
        target = a.receptacle_object_id if a.action == "PutObject" else a.object_id
        mask = env.sim.object_mask(target).astype(np.uint8)
    return env.step({"action": ACTIONS.index(a.action), "mask": mask})


def test_expert_actions_through_the_env_succeed(trajs, generated_root):
    env = AlfredEnv(trajectories=trajs, alfred_root=generated_root, width=150, height=150)
    traj = trajs[0]
    env.reset(options={"trajectory": traj})
    for a in traj.low_actions:
        *_, info = expert_step(env, a)
        assert info["last_action_success"], (a, info["error"])
    _, reward, terminated, _, info = env.step({"action": ACTIONS.index("Stop"), "mask": np.zeros((150, 150), np.uint8)})
    assert terminated and reward == 1.0 and info["success"]


def test_success_counts_however_the_episode_ends_and_pays_only_at_its_end(trajs, generated_root):
    traj = trajs[0]
    n = len(traj.low_actions)
    # The step limit falls on the expert's last action: no Stop, the episode still succeeds.
    env = AlfredEnv(trajectories=trajs, alfred_root=generated_root, width=150, height=150, max_steps=n)
    env.reset(options={"trajectory": traj})
    steps = [expert_step(env, a) for a in traj.low_actions]
    _, _, terminated, truncated, info = steps[-1]
    assert truncated and not terminated and info["success"] and info["goal_conditions"][0] == info["goal_conditions"][1]
    assert [r for _, r, *_ in steps] == [0.0] * (n - 1) + [1.0]


def test_wrappers_add_segmentation_depth_detections_and_instructions(trajs, generated_root):
    class Fake:
        def predict(self, frames, sims=None):
            return [[("n_visible", len(s.visible_objects()))] for s in sims]

    env = InstructionWrapper(DetectionsWrapper(DepthWrapper(SegmentationWrapper(
        AlfredEnv(trajectories=trajs, alfred_root=generated_root, width=64, height=64))), Fake()))
    obs, info = env.reset(seed=0, options={"trajectory": trajs[0]})
    assert obs["instance"].shape == (64, 64) and obs["depth"].dtype == np.float32
    assert obs["instance"].max() < len(info["object_ids"])
    assert info["detections"][0][1] == len(info["object_ids"])
    ann = trajs[0].annotation(0)
    assert obs["instruction"] == ann.high_descs[0]
    env.advance()
    obs, *_ = env.step({"action": ACTIONS.index("RotateLeft"), "mask": np.zeros((64, 64), np.uint8)})
    assert obs["instruction"] == ann.high_descs[1] and obs["instruction_index"] == 1
    assert env.observation_space.contains({k: v for k, v in obs.items()})


def test_vector_env(trajs, generated_root):
    v = make_vec(2, trajectories=trajs, alfred_root=generated_root, width=32, height=32)
    obs, info = v.reset(seed=[0, 1])
    assert obs["rgb"].shape == (2, 32, 32, 3)
    acts = {"action": np.array([1, 2]), "mask": np.zeros((2, 32, 32), np.uint8)}
    obs, rew, term, trunc, info = v.step(acts)
    assert rew.shape == (2,) and not term.any()
    v.close()


def test_same_seed_same_episode_and_frames(trajs, generated_root):
    import hashlib

    def run(seed):
        env = AlfredEnv(trajectories=trajs, alfred_root=generated_root, width=48, height=48)
        obs, info = env.reset(seed=seed)
        h = hashlib.sha256(obs["rgb"].tobytes())
        for a in (1, 4, 0, 2, 3):
            obs, *_ = env.step({"action": a, "mask": np.zeros((48, 48), np.uint8)})
            h.update(obs["rgb"].tobytes())
        return info["task"], info["repeat_idx"], h.hexdigest()

    assert run(7) == run(7)
