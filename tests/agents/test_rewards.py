"""A2C's rewards (the paper's supplement): navigation by the sign of the distance change, turns by
``rewards.turn``, a Stop by the task's success (a failed one at ``rewards.failed_stop`` where set). On the tests' generated world."""

from __future__ import annotations

import math

import pytest

from stages.agents.learned.params import RewardParams
from stages.agents.learned.rollout import Roller, make_episode
from stages.alfred.reader import locate
from stages.evaluate.runner import episode_list
from stages.track.params import TrackParams
from stages.world.params import WorldParams


def _reward(roller: Roller, ep, action: str) -> float:
    target = ep.monitor.target()
    d_before = ep.monitor.distance(ep.sim, target)
    res = ep.sim.step(action)
    return roller.reward(ep, action, target, d_before, False, ep.expected(), res, None)


@pytest.mark.parametrize(("turn", "failed_stop"), [(-1.0, 0.0), (0.0, 0.0), (0.25, 10.0)])
def test_turns_earn_rewards_turn_moves_the_sign_of_progress_and_a_wrong_stop_costs_its_penalty(generated_root, turn,
                                                                                             failed_stop):
    rewards = RewardParams(turn=turn, failed_stop=failed_stop)
    roller = Roller(None, None, rewards, None)
    root = locate(generated_root)
    task, rep = episode_list(root, "train")[0]
    ep = make_episode(root, "train", task, rep, WorldParams(), TrackParams(), False)
    for action in ("RotateLeft", "LookDown", "RotateRight", "LookUp"):
        assert _reward(roller, ep, action) == turn
    seen = set()
    for _ in range(12):  # walk ahead, turning where blocked: both signs of progress occur
        target = ep.monitor.target()
        d0 = ep.monitor.distance(ep.sim, target)
        assert not math.isnan(d0)
        r = _reward(roller, ep, "MoveAhead")
        d1 = ep.monitor.distance(ep.sim, target)
        assert r == (rewards.progress if d1 < d0 - 1e-6 else -rewards.progress)
        seen.add(r)
        if r < 0:
            ep.sim.step("RotateRight")
    assert seen == {rewards.progress, -rewards.progress}
    # the task is not done: the paper's -success, or the raised cost
    assert _reward(roller, ep, "Stop") == -(failed_stop or rewards.success)
