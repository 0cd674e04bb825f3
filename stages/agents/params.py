"""Typed parameters of the scripted agents (params.yaml section ``agents``)."""

from __future__ import annotations

from dataclasses import dataclass

from stages.params import AT_LEAST_1, PROBABILITY, Range, check_ranges


@dataclass
class AgentParams:
    """The perturbed agent's seeded failure rates, and what both scripted agents share."""

    seed: int = 0
    # Moving on to the next subtask before finishing this one: chance per interaction subtask.
    p_move_on: float = 0.12
    # Picking a similar wrong object: chance per interaction action (when one is in view).
    p_wrong_object: float = 0.08
    # Wandering in a loop: chance per navigation action; a loop repeats 3..wander_max times,
    # and with p_wander_endless it never ends (until patience runs out).
    p_wander: float = 0.004
    wander_max: int = 6
    p_wander_endless: float = 0.3
    # Walking into an obstacle: chance per navigation action; 1..collide_max blocked moves.
    p_collide: float = 0.004
    collide_max: int = 12
    # Steps without progress on its own plan after which a scripted agent gives up (Stop).
    patience: int = 40
    # How many ranked candidates an agent proposes (proactive checking walks the top N of them).
    n_candidates: int = 6

    def __post_init__(self) -> None:
        check_ranges(self, RANGES)


RANGES = {
    "p_move_on": PROBABILITY, "p_wrong_object": PROBABILITY, "p_wander": PROBABILITY, "p_wander_endless": PROBABILITY,
    "p_collide": PROBABILITY, "wander_max": Range(3), "collide_max": AT_LEAST_1, "patience": AT_LEAST_1,
    "n_candidates": Range(2),
}
