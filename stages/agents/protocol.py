"""The agent protocol M-Track talks to: instructions in, ranked (action, mask, score) candidates out.

The paper's agent is a_t = f(v_t, I_t, h_t): an action with an object mask (None for navigation
and Stop) from the current view, the instruction fed at t and the agent's memory. Agents rank
several candidates so that proactive checking can walk them; an agent may expose a state vector.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Instruction:
    """What the agent is told at a step: the goal and the step sentences fed to it."""

    goal: str
    steps: tuple[str, ...]

    def text(self) -> str:
        return " ".join((self.goal, *self.steps))


@dataclass
class Candidate:
    """One ranked option: an action, its interaction mask (None otherwise) and the agent's score."""

    action: str
    mask: np.ndarray | None = None
    score: float = 0.0
    # What the candidate means to the agent that proposed it (the tracker never reads this).
    note: Any = field(default=None, repr=False, compare=False)


@dataclass
class Observation:
    """What the agent perceives before choosing: the frame, and how its last action went."""

    rgb: np.ndarray  # (H, W, 3) uint8
    t: int
    last_action: str | None = None
    last_success: bool = True
    last_error: str = ""
    # Rank (0-based) of the agent's own candidate that was executed, None if the tracker fell back.
    last_rank: int | None = None
    # The perception module's detections of this frame where the runner tracks: a sequence the
    # detector fills on first read, so read it within act() (the next step replaces the frame).
    detections: Sequence | None = None
    # What the other three headings show at this horizon (right, behind, left), rendered in place,
    # for panoramic agents: three sequences of stages.agents.learned.features.Seen.
    panorama: Sequence | None = None


@dataclass(frozen=True)
class Task:
    """An episode as an agent is handed it."""

    task: str
    repeat_idx: int
    goal: str
    trajectory: Any  # stages.alfred.records.Trajectory: scripted agents follow its plan
    world: Any = None  # a read-only view for scripted agents (masks of objects); learned agents ignore it


@runtime_checkable
class Agent(Protocol):
    """What the evaluation runner drives."""

    name: str

    def reset(self, task: Task) -> None: ...

    def act(self, obs: Observation, instruction: Instruction) -> list[Candidate]: ...

    def state(self) -> np.ndarray | None: ...
