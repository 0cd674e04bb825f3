"""The tracker modes, defined once with what each implies (everything else asks these predicates).

- ``none``: the whole instruction, the agent's top candidate (the baseline);
- ``binary``: goal + one step sentence at a time; a learned head on the agent's state says when
  the sentence is done (the paper's binary-classifier baseline, stages.track.binary);
- ``passive``: goal + the current segment's sentences, the milestone checked after each action;
- ``proactive``: as passive, and interactions whose mask misses the segment's targets are
  rejected before they run;
- ``gt``: proactive with milestones from the plan (the paper's upper bound).
"""

from __future__ import annotations

MODES = ("none", "binary", "passive", "proactive", "gt")


def tracks(mode: str) -> bool:
    """Feeds one segment at a time (every mode but ``none``)."""
    return mode != "none"


def checks(mode: str) -> bool:
    """Checks each segment's milestone with the milestone checker (every tracking mode but ``binary``)."""
    return tracks(mode) and not reads_state(mode)


def reads_state(mode: str) -> bool:
    """Moves on when a head on the agent's state says so: needs a learned agent's ``state()``."""
    return mode == "binary"


def uses_builder(mode: str) -> bool:
    """Reads the milestone builder's milestones (and grounds their words with WordNet)."""
    return mode in ("passive", "proactive")


def proactive(mode: str) -> bool:
    """Checks interaction candidates before they run."""
    return mode in ("proactive", "gt")
