"""Scripted agents: the expert reproduces the replay; the perturbed agent's failures and their limits.

On the generated world (every test runs without ALFRED), and the expert once more on real ALFRED
trajectories where the copy is present."""

from __future__ import annotations

import pytest

from stages.agents import AgentParams, make_agent
from stages.agents.scripted import shortest_path
from stages.errors import MtrackError
from stages.evaluate.params import EvaluateParams
from stages.evaluate.runner import RunSpec, Worker
from stages.track.params import TrackParams
from tests.conftest import split_tasks_by_type

# A heat trajectory of ALFRED's valid_unseen and a clean one (several interaction subtasks each).
ALFRED_TASKS = ["pick_heat_then_place_in_recep-Apple-None-SinkBasin-10/trial_T20190907_020258_749030",
                "pick_clean_then_place_in_recep-Bowl-None-Cabinet-10/trial_T20190909_061130_844814"]


@pytest.fixture(scope="module")
def tasks(generated_root) -> list[str]:
    """The generated valid_unseen's cool and clean tasks: several interaction subtasks each."""
    by_type = split_tasks_by_type(generated_root, "valid_unseen")
    return [by_type["pick_cool_then_place_in_recep"][0], by_type["pick_clean_then_place_in_recep"][0]]


def worker(root, agent="expert", tracker="none", **agent_kw) -> Worker:
    spec = RunSpec(run="t", split="valid_unseen", agent=agent, tracker=tracker, perception="oracle",
                   alfred=str(root), milestones=None, evaluate=EvaluateParams(workers=1),
                   track=TrackParams(), agents=AgentParams(**agent_kw))
    return Worker(spec)


def test_shortest_path():
    cells = {(0, 0), (0, 1), (1, 1)}
    path = shortest_path((0, 0, 0, 0), (1, 1, 90, 15), cells)
    assert path.count("MoveAhead") == 2 and path.count("LookDown") == 1 and len(path) == 4
    assert shortest_path((0, 0, 0, 0), (0, 0, 0, 0), cells) == []
    assert shortest_path((0, 0, 0, 0), (5, 5, 0, 0), cells) == []  # unreachable


def test_unknown_agent():
    with pytest.raises(MtrackError, match="unknown agent 'oracle'"):
        make_agent("oracle", AgentParams())


def expert_matches_the_replay(root, tasks, tracker):
    from stages.alfred.reader import load_trajectory, locate
    from stages.world import replay_trajectory

    w = worker(root, tracker=tracker)
    alfred = locate(root)
    for task in tasks:
        ep, rows = w.episode(task, 0)
        replay = replay_trajectory(load_trajectory(alfred.traj_path("valid_unseen", task), "valid_unseen", task), root)
        assert not ep["crashed"], ep["error"]
        assert ep["success"] == replay.success
        assert ep["injected"] == []
        if tracker == "none":
            assert ep["steps"] == replay.n_actions
        assert rows[-1]["action"] == "Stop"
        assert ep["subtasks_completed"] == ep["subtasks_total"]


@pytest.mark.parametrize("tracker", ["none", "gt"])
def test_expert_succeeds_like_the_replay(generated_root, tasks, tracker):
    expert_matches_the_replay(generated_root, tasks, tracker)


@pytest.mark.parametrize("tracker", ["none", "gt"])
def test_expert_succeeds_like_the_replay_on_alfred(alfred_root, tracker):
    expert_matches_the_replay(alfred_root, ALFRED_TASKS, tracker)


def test_moving_on_early_only_without_tracking(generated_root, tasks):
    # Always moves on early: fed the whole instruction it skips subtasks and fails ...
    none = worker(generated_root, agent="perturbed", tracker="none", p_move_on=1.0, p_wrong_object=0.0,
                  p_wander=0.0, p_collide=0.0)
    ep, _ = none.episode(tasks[0], 0)
    assert any(i.startswith("moved_on_early@") for i in ep["injected"])
    assert not ep["success"]
    # ... fed one step at a time it cannot move past the step it is given.
    gt = worker(generated_root, agent="perturbed", tracker="gt", p_move_on=1.0, p_wrong_object=0.0,
                p_wander=0.0, p_collide=0.0)
    ep, rows = gt.episode(tasks[0], 0)
    assert not any(i.startswith("moved_on_early") for i in ep["injected"])
    assert ep["success"]


def test_wrong_objects_are_stopped_by_proactive_checking(generated_root, tasks, monkeypatch):
    # Which wrong object tempts the agent: any will do here (WordNet's choice is tested in track).
    monkeypatch.setattr(Worker, "_similarity", lambda self, a, b: 0.5)
    kw = dict(p_move_on=0.0, p_wrong_object=1.0, p_wander=0.0, p_collide=0.0)
    ep, rows = worker(generated_root, agent="perturbed", tracker="gt", **kw).episode(tasks[1], 0)
    rejected = [r for r in rows if r["rejected"]]
    assert rejected, "a wrong object in view should have been offered and rejected"
    assert all(r["rank"] >= 1 for r in rejected)
    assert not any(i.startswith("wrong_object") for i in ep["injected"])
    ep_none, _ = worker(generated_root, agent="perturbed", tracker="none", **kw).episode(tasks[1], 0)
    assert any(i.startswith("wrong_object") for i in ep_none["injected"])


def test_seeded(generated_root, tasks):
    a = worker(generated_root, agent="perturbed", tracker="none", p_wander=0.05, p_collide=0.05).episode(tasks[0], 1)
    b = worker(generated_root, agent="perturbed", tracker="none", p_wander=0.05, p_collide=0.05).episode(tasks[0], 1)
    assert a[0]["injected"] == b[0]["injected"] and [r["action"] for r in a[1]] == [r["action"] for r in b[1]]
    c = worker(generated_root, agent="perturbed", tracker="none", seed=7, p_wander=0.05, p_collide=0.05).episode(tasks[0], 1)
    assert [r["action"] for r in c[1]] != [r["action"] for r in a[1]]
