"""Milestones the tracker checks: one (type, targets) checklist per step sentence.

Two sources: the milestone builder's tags (``data/tag/milestones.parquet``, targets are words
to ground) and the plan itself (``gt``: targets are the class labels of the objects each subgoal
navigates to or interacts with, the paper's upper bound). Steps whose builder output has no
target are merged into the next step, as the paper does, so a *segment* is a run of sentences
checked by one milestone.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd
import pyarrow as pa

from stages.alfred.records import Trajectory
from stages.artifacts import Schema, read_metadata, read_table
from stages.errors import MtrackError

NAVIGATION = "navigation"
INTERACTION = "interaction"

# The columns of the tag stage's tag.milestones/v1 that the tracker reads.
MILESTONES_SCHEMA = Schema(
    "tag.milestones",
    1,
    {
        "task": pa.string(),
        "split": pa.string(),
        "repeat_idx": pa.int32(),
        "step": pa.int32(),
        "high_idxs": pa.list_(pa.int32()),
        "targets": pa.list_(pa.string()),
        "types": pa.list_(pa.string()),
    },
)


@dataclass(frozen=True)
class Target:
    """One checklist item: a phrase to ground (builder) or an exact class label (plan)."""

    type: str  # NAVIGATION or INTERACTION
    phrase: str
    label: str | None = None  # set for plan milestones: grounding is an exact label match


@dataclass(frozen=True)
class Segment:
    """Consecutive step sentences sharing one milestone (empty-target steps merged forward)."""

    steps: tuple[int, ...]
    targets: tuple[Target, ...]

    @property
    def kind(self) -> str:
        return INTERACTION if any(t.type == INTERACTION for t in self.targets) else NAVIGATION

    def describe(self) -> str:
        return f"{self.kind}:" + ",".join(t.label or t.phrase for t in self.targets)


def normalise_type(value: str) -> str:
    """The builder's type names ("navigation", "nav", "NAV", ...) as NAVIGATION / INTERACTION."""
    v = value.strip().lower()
    if v.startswith("nav"):
        return NAVIGATION
    if v.startswith("int"):
        return INTERACTION
    raise ValueError(f"unknown milestone type {value!r}")


def segments(step_targets: Sequence[Sequence[Target]]) -> list[Segment]:
    """Group steps: a step without targets joins the next; trailing empty steps join the last segment."""
    out: list[Segment] = []
    pending: list[int] = []
    for i, targets in enumerate(step_targets):
        pending.append(i)
        if targets:
            out.append(Segment(tuple(pending), tuple(targets)))
            pending = []
    if pending:
        if out:
            last = out.pop()
            out.append(Segment(last.steps + tuple(pending), last.targets))
        else:
            out.append(Segment(tuple(pending), ()))
    return out


def _type_of(object_id: str | None) -> str | None:
    """The class of an ALFRED objectId: the last id part's type for slices (``...|AppleSliced_1``)."""
    if not object_id:
        return None
    parts = object_id.split("|")
    if len(parts) > 4:
        return parts[-1].rsplit("_", 1)[0]
    return parts[0]


def plan_targets(traj: Trajectory, scene_types: Sequence[str] = ()) -> list[list[Target]]:
    """Ground-truth milestones: per real subgoal, the classes it navigates to or interacts with.

    Navigation: the GotoLocation argument matched to a scene class (case-insensitively).
    Interaction: the class of each interaction's object, the receptacle for PutObject.
    """
    by_lower = {t.lower(): t for t in scene_types}
    out: list[list[Target]] = []
    for sg in traj.real_subgoals:
        if sg.action == "GotoLocation":
            arg = sg.args[0] if sg.args else ""
            label = by_lower.get(arg.lower(), arg)
            out.append([Target(NAVIGATION, arg, label)])
            continue
        labels: dict[str, None] = {}
        for a in traj.low_actions:
            if a.high_idx != sg.high_idx or a.object_id is None:
                continue
            oid = a.receptacle_object_id if a.action == "PutObject" and a.receptacle_object_id else a.object_id
            t = _type_of(oid)
            if t:
                labels.setdefault(t, None)
        out.append([Target(INTERACTION, lab, lab) for lab in labels])
    return out


class BuilderMilestones:
    """The builder's milestones for one split, indexed by (task, repeat_idx)."""

    def __init__(self, path: str | os.PathLike, split: str):
        self.path = os.fspath(path)
        df = read_table(path, MILESTONES_SCHEMA)
        splits = sorted(set(df["split"].astype(str)))
        if splits and split not in splits:
            raise MtrackError(
                f"{self.path}: field 'split' holds {', '.join(splits)}, not '{split}' "
                f"(run `mtrack tag --split {split}`)"
            )
        meta_split = (read_metadata(path).get("params") or {}).get("split")
        if df.empty and meta_split not in (None, split):
            raise MtrackError(f"{self.path}: written for split '{meta_split}', the evaluation is on '{split}'")
        # One table may hold several splits (the tag stage writes both validation splits).
        df = df[df["split"].astype(str) == split]
        self._rows: dict[tuple[str, int], list[list[Target]]] = {}
        for (task, r), g in df.groupby(["task", "repeat_idx"], sort=False):
            # A row is a merged step: its sentences are high_idxs, and its milestone is checked at the
            # last of them; the earlier ones stay empty, so segments() merges them forward again.
            rows = []
            for step, high, targets, types in zip(g["step"], g["high_idxs"], g["targets"], g["types"], strict=True):
                high = [int(h) for h in high] if high is not None and len(high) else [int(step)]
                targets = list(targets) if targets is not None else []
                types = list(types) if types is not None else []
                if len(types) != len(targets):
                    raise MtrackError(
                        f"{self.path}: task {task} repeat {r} step {step}: fields 'targets' and 'types' "
                        f"differ in length ({len(targets)} vs {len(types)})"
                    )
                try:
                    rows.append((max(high), [Target(normalise_type(ty), str(ta))
                                             for ta, ty in zip(targets, types, strict=True)]))
                except ValueError as exc:
                    raise MtrackError(f"{self.path}: task {task} step {step}: field 'types': {exc}") from exc
            steps: list[list[Target]] = [[] for _ in range(max(i for i, _ in rows) + 1)]
            for i, targets in rows:
                steps[i] = targets
            self._rows[(str(task), int(r))] = steps

    def __len__(self) -> int:
        return len(self._rows)

    def check_covers(self, episodes: Sequence[tuple[str, int]], split: str) -> None:
        """Every (task, repeat_idx) of ``episodes`` has milestones, or one error naming the file: a
        table tagged on another world or split would otherwise crash episode after episode."""
        missing = [(t, r) for t, r in episodes if (t, int(r)) not in self._rows]
        if missing:
            t, r = missing[0]
            raise MtrackError(
                f"{self.path}: no milestones for {len(missing)} of the {len(episodes)} episodes of split '{split}' "
                f"(first: task {t} repeat {r}): tagged on another world? (run `mtrack tag --split {split} "
                "--root` on the evaluated root)"
            )

    def get(self, task: str, repeat_idx: int, n_steps: int) -> list[list[Target]]:
        """The per-step targets of an annotation, padded to ``n_steps`` (missing steps: no target)."""
        steps = self._rows.get((task, repeat_idx))
        if steps is None:
            raise MtrackError(f"{self.path}: no milestones for task {task} repeat {repeat_idx}")
        return [steps[i] if i < len(steps) else [] for i in range(n_steps)]


def read_builder_frame(path: str | os.PathLike) -> pd.DataFrame:
    """The milestones table itself, for measuring grounding."""
    return read_table(path, MILESTONES_SCHEMA)
