"""Agents M-Track can drive: the protocol, and the scripted ``expert`` and ``perturbed`` agents."""

from __future__ import annotations

from collections.abc import Callable

from stages.agents.params import AgentParams
from stages.agents.protocol import Agent, Candidate, Instruction, Observation, Task
from stages.errors import MtrackError

AGENTS = ("expert", "perturbed")

__all__ = ["AGENTS", "Agent", "AgentParams", "Candidate", "Instruction", "Observation", "Task", "make_agent"]


def make_agent(name: str, params: AgentParams, similarity: Callable[[str, str], float] | None = None) -> Agent:
    """An agent by name; unknown names are a user error naming the known ones."""
    from stages.agents.scripted import ScriptedAgent

    if name == "expert":
        return ScriptedAgent(params, perturbed=False)
    if name == "perturbed":
        return ScriptedAgent(params, perturbed=True, similarity=similarity)
    raise MtrackError(f"--agent: unknown agent '{name}' (known: {', '.join(AGENTS)})")
