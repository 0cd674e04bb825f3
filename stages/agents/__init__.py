"""Agents M-Track can drive: the protocol, the scripted ``expert`` and ``perturbed`` agents, and
the learned ``lstm`` (LSTM-L) and ``vlnbert`` (VLN-BERT-L) agents, which load a checkpoint."""

from __future__ import annotations

from collections.abc import Callable

from stages.agents.params import AgentParams
from stages.agents.protocol import Agent, Candidate, Instruction, Observation, Task
from stages.errors import MtrackError

SCRIPTED = ("expert", "perturbed")
LEARNED = ("lstm", "vlnbert")
AGENTS = SCRIPTED + LEARNED

__all__ = ["AGENTS", "LEARNED", "SCRIPTED", "Agent", "AgentParams", "Candidate", "Instruction", "Observation", "Task", "make_agent"]


def make_agent(name: str, params: AgentParams, similarity: Callable[[str, str], float] | None = None,
               checkpoint: str | None = None) -> Agent:
    """An agent by name (a learned one from ``checkpoint``); unknown names are a user error naming the known ones."""
    from stages.agents.scripted import ScriptedAgent

    if name in LEARNED:
        if not checkpoint:
            raise MtrackError(f"--checkpoint: agent '{name}' is learned and needs its checkpoint folder (mtrack train-agent)")
        from stages.agents.learned.policy import LearnedAgent

        return LearnedAgent.load(checkpoint, name, n_candidates=params.n_candidates)

    if name == "expert":
        return ScriptedAgent(params, perturbed=False)
    if name == "perturbed":
        return ScriptedAgent(params, perturbed=True, similarity=similarity)
    raise MtrackError(f"--agent: unknown agent '{name}' (known: {', '.join(AGENTS)})")
