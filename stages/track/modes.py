"""The tracker modes, defined once with what each implies (everything else asks these predicates).

- ``none``: the whole instruction, the agent's top candidate (the baseline);
- ``passive``: goal + the current segment's sentences, the milestone checked after each action;
- ``proactive``: as passive, and interactions whose mask misses the segment's targets are
  rejected before they run;
- ``gt``: proactive with milestones from the plan (the paper's upper bound).
"""

from __future__ import annotations

MODES = ("none", "passive", "proactive", "gt")


def tracks(mode: str) -> bool:
    """Feeds one segment at a time and checks its milestone (every mode but ``none``)."""
    return mode != "none"


def uses_builder(mode: str) -> bool:
    """Reads the milestone builder's milestones (and grounds their words with WordNet)."""
    return mode in ("passive", "proactive")


def proactive(mode: str) -> bool:
    """Checks interaction candidates before they run."""
    return mode in ("proactive", "gt")
