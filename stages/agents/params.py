"""Typed parameters of the scripted agents (params.yaml section ``agents``)."""

from __future__ import annotations

from dataclasses import dataclass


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
        for name in ("p_move_on", "p_wrong_object", "p_wander", "p_wander_endless", "p_collide"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v}")
        if self.n_candidates < 2:
            raise ValueError(f"n_candidates must be at least 2, got {self.n_candidates}")
