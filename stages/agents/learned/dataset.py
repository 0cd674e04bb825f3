"""The imitation data in memory, and padded teacher-forcing batches of it.

An item is one (trajectory, annotation): the trajectory's expert steps with the annotation's
language. With tracking the instruction fed at each step is the goal plus the segment of the
step sentence the expert is on (the plan's subgoal, mapped onto the builder's merged steps when
milestones are given); without it, the goal plus every step sentence.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from stages.agents.learned.features import INTERACTION_INDICES, OBJECT_FEATURES
from stages.agents.learned.imitation import load
from stages.agents.learned.language import instruction_tokens, pad_instructions

IGNORE = -100
_INTER_POS = {a: i for i, a in enumerate(INTERACTION_INDICES)}

# Segments of one annotation: (n_steps) -> tuple of step-index tuples; None = one step each.
SegmentsFn = Callable[[str, int, int], Sequence[tuple[int, ...]]]


@dataclass
class DemoTrajectory:
    """One expert trajectory's steps as arrays (T steps)."""

    task: str
    subgoal: np.ndarray  # (T,) int
    action: np.ndarray  # (T,) int
    target: np.ndarray  # (T,) int, -1 = no object target
    prev_action: np.ndarray  # (T,)
    prev_success: np.ndarray  # (T,) bool
    classes: np.ndarray  # (T, K) int64
    objects: np.ndarray  # (T, K, F) float32
    frame: np.ndarray  # (T, 3, S, S) uint8
    side_classes: np.ndarray  # (T, 3, K2)
    side_objects: np.ndarray  # (T, 3, K2, F)

    def __len__(self) -> int:
        return len(self.action)


class ImitationSet:
    """A split's imitation data: trajectories, annotations and sentence features."""

    def __init__(self, folder: Path, max_objects: int, side_objects: int, frame_size: int, max_tokens: int):
        steps, anns, sents = load(folder)
        self.folder = folder
        self.max_tokens = max_tokens
        k, k2, s = max_objects, side_objects, frame_size
        self.sentences = [np.frombuffer(b, np.float16).reshape(n, -1) for b, n in zip(sents["features"], sents["tokens"],
                                                                                      strict=True)]
        self.trajectories: dict[str, DemoTrajectory] = {}
        for task, g in steps.sort_values(["task", "t"]).groupby("task", sort=False):
            t = len(g)

            def stack(col: str, dtype, shape: tuple[int, ...], g=g, t=t) -> np.ndarray:
                return np.frombuffer(b"".join(g[col]), dtype).reshape(t, *shape)

            self.trajectories[str(task)] = DemoTrajectory(
                str(task), g["subgoal"].to_numpy(np.int64), g["action"].to_numpy(np.int64),
                g["target"].to_numpy(np.int64), g["prev_action"].to_numpy(np.int64),
                g["prev_success"].to_numpy(bool), stack("classes", np.int16, (k,)).astype(np.int64),
                stack("objects", np.float16, (k, OBJECT_FEATURES)).astype(np.float32),
                stack("frame", np.uint8, (3, s, s)), stack("side_classes", np.int16, (3, k2)).astype(np.int64),
                stack("side_objects", np.float16, (3, k2, OBJECT_FEATURES)).astype(np.float32),
            )
        self.items: list[tuple[str, int, tuple[int, ...]]] = [
            (str(r.task), int(r.repeat_idx), tuple(int(i) for i in r.sentences))
            for r in anns.itertuples() if str(r.task) in self.trajectories
        ]

    def __len__(self) -> int:
        return len(self.items)

    def _instruction(self, ids: Sequence[int]) -> np.ndarray:
        return instruction_tokens([self.sentences[i] for i in ids], self.max_tokens)

    def batch(self, idx: Sequence[int], tracking: bool, segments: SegmentsFn | None = None,
              max_steps: int = 0) -> dict[str, torch.Tensor]:
        """Padded tensors (B, T, ...) of items ``idx`` plus the instructions fed at each step."""
        items = [self.items[i] for i in idx]
        trajs = [self.trajectories[task] for task, _, _ in items]
        lengths = [len(tr) if not max_steps else min(len(tr), max_steps) for tr in trajs]
        b, t = len(items), max(lengths)
        first = trajs[0]

        def pad(name: str, fill=0) -> torch.Tensor:
            arr = getattr(first, name)
            out = np.full((b, t, *arr.shape[1:]), fill, dtype=arr.dtype)
            for i, (tr, n) in enumerate(zip(trajs, lengths, strict=True)):
                out[i, :n] = getattr(tr, name)[:n]
            return torch.from_numpy(out)

        instructions: list[np.ndarray] = []
        seen: dict[tuple[int, ...], int] = {}
        lang_idx = np.zeros((b, t), np.int64)
        for i, ((task, rep, ids), tr, n) in enumerate(zip(items, trajs, lengths, strict=True)):
            goal, steps = ids[0], ids[1:]
            if tracking:
                segs = segments(task, rep, len(steps)) if segments else [(j,) for j in range(len(steps))]
                seg_of = {j: seg for seg in segs for j in seg}
                fed = [(goal, *(steps[j] for j in seg_of.get(min(int(k), len(steps) - 1), (min(int(k), len(steps) - 1),))))
                       for k in tr.subgoal[:n]]
            else:
                fed = [(goal, *steps)] * n
            for s_, key in enumerate(fed):
                if key not in seen:
                    seen[key] = len(instructions)
                    instructions.append(self._instruction(key))
                lang_idx[i, s_] = seen[key]
        lang, lang_mask = pad_instructions(instructions)
        action = pad("action", IGNORE)
        target = pad("target", -1)
        valid = torch.zeros(b, t, dtype=torch.bool)
        for i, n in enumerate(lengths):
            valid[i, :n] = True
        inter = torch.tensor([[_INTER_POS.get(int(a), -1) for a in row] for row in action.tolist()])
        obj_target = torch.where((inter >= 0) & (target >= 0), target, torch.full_like(target, IGNORE))
        return {
            "classes": pad("classes"), "objects": pad("objects"), "frame": pad("frame"),
            "prev_action": pad("prev_action"), "prev_success": pad("prev_success").float(),
            "side_classes": pad("side_classes"), "side_objects": pad("side_objects"),
            "action": action, "inter": inter.clamp(min=0), "object": obj_target, "valid": valid,
            "lang": lang, "lang_mask": lang_mask, "lang_idx": torch.from_numpy(lang_idx),
        }


VIEW_KEYS = ("classes", "objects", "frame", "prev_action", "prev_success", "side_classes", "side_objects")


def view_at(batch: dict[str, torch.Tensor], t: int) -> dict[str, torch.Tensor]:
    return {k: batch[k][:, t] for k in VIEW_KEYS}


def fed_rows(idx: torch.Tensor, *tensors: torch.Tensor) -> list[tuple[torch.Tensor, ...]]:
    """Per step s of ``idx`` (B, T), the rows ``idx[:, s]`` of each tensor, gathered once per distinct
    column of ``idx``: the fed instructions change only at segment boundaries, and the backward of
    each indexing zero-fills a copy of the whole tensor."""
    gathered: dict[tuple[int, ...], tuple[torch.Tensor, ...]] = {}
    out = []
    for s in range(idx.size(1)):
        key = tuple(idx[:, s].tolist())
        if key not in gathered:
            gathered[key] = tuple(t[idx[:, s]] for t in tensors)
        out.append(gathered[key])
    return out
