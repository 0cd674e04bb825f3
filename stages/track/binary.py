"""Tracker mode ``binary``: the paper's binary-classifier baseline (section 4.3, Table 4 "Binary").

The agent is fed the goal and one step sentence at a time, as under passive tracking, but no
milestone is checked: a head on the agent's own state (``Agent.state()``; the head is
stages.agents.learned.binary) gives the probability that the current sentence is done, and the
tracker moves on to the next sentence after an action taken when it reached the threshold. The
head sees nothing but the state: no detections, no milestones.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from stages.agents.protocol import Candidate
from stages.detect.detection import Detection
from stages.track.milestones import Segment
from stages.track.tracker import Tracker

# state vector -> probability that the current step sentence is finished
Head = Callable[[np.ndarray], float]


def sentence_segments(n: int) -> list[Segment]:
    """One segment per step sentence (the head's label is "the sentence's last expert action")."""
    return [Segment((i,), ()) for i in range(n)]


class BinaryTracker(Tracker):
    """Feeds one sentence at a time; moves on when the head on the agent's state says it is done."""

    def __init__(self, head: Head, goal: str, sentences: Sequence[str], threshold: float = 0.5):
        if not 0.0 <= threshold <= 1.0:
            raise ValueError(f"binary threshold must be in [0, 1], got {threshold}")
        super().__init__("binary", None, sentence_segments(len(sentences)), goal, sentences)
        self.head = head
        self.threshold = threshold
        self.p_done: float | None = None  # the head's verdict on the state the running action was chosen in

    def milestone(self) -> str:
        seg = self.segment
        return "" if seg is None else f"{self.index}:sentence {seg.steps[0]}"

    def see(self, state: np.ndarray | None) -> None:
        """The agent's state after it chose this step's candidates (call once per step, before ``after``)."""
        if state is None:
            raise ValueError("tracker 'binary' needs the agent's state: the agent's state() returned None")
        self.p_done = float(self.head(np.asarray(state, dtype=np.float32)))

    def after(self, candidate: Candidate, success: bool, before: Sequence[Detection],
              after: Sequence[Detection]) -> str:
        """"reached" / "reached last" when the head said this step's action ends the sentence,
        "pending p=<probability>" otherwise, "done" once the last sentence is over."""
        if self.segment is None:
            return ""
        if self.finished:
            return "done"
        if self.p_done is None:
            raise RuntimeError("BinaryTracker.after without see(): the runner must hand it the agent's state")
        p, self.p_done = self.p_done, None
        if p >= self.threshold:
            self.reached.append(self.index)
            return self._next("reached")
        return f"pending p={p:.2f}"
