"""What the learned agents' tables need beyond a run's episodes: how its agent was trained, which
of the paper's rows and columns it stands beside, and the runs a table is made of.

A learned run's run.json names its checkpoint and that model's digest; the checkpoint itself says
whether the agent was trained with tracking and whether the selected model came out of A2C
(``phase``). A checkpoint that is gone, or whose digest is no longer the run's, leaves the run's
training unknown: such a run fills no cell that depends on it, and the table says why.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from stages.agents import LEARNED
from stages.report.inputs import Run
from stages.track.modes import MODES, uses_builder

KEPT_NOTE = "*: A2C ran, valid_seen selection kept an imitation model"  # what "+ RL*" means


def any_kept(trains: dict[str, Training] | None) -> bool:
    """Whether a table of these trainings shows a "+ RL*" and so needs :data:`KEPT_NOTE`."""
    return any(t.kept_imitation for t in (trains or {}).values())


@dataclass(frozen=True)
class Training:
    """How a learned run's agent was trained (None: unknown, ``why`` says so)."""

    tracking: bool | None
    rl: bool | None  # the recipe went on to A2C (and this is its selected model, not model_imitation.pt)
    why: str = ""
    kept_imitation: bool = False  # A2C ran, but valid_seen selection kept an imitation epoch's model

    def describe(self) -> str:
        if self.tracking is None:
            return "training unknown"
        rl = "+ RL*" if self.kept_imitation else "+ RL" if self.rl else "imitation only"
        return f"trained {'with' if self.tracking else 'without'} tracking, {rl}"


def is_learned(run: Run) -> bool:
    return run.field("agent") in LEARNED


def training_of(run: Run) -> Training:
    """Read the run's agent checkpoint (weights-only) for its training; unknown where it cannot be."""
    from stages.agents.learned.checkpoint import digest, model_path
    from stages.artifacts import read_torch
    from stages.errors import MtrackError

    ck = run.spec.get("checkpoint")
    if not ck:
        return Training(None, None, f"{run.path}: no run.json naming its checkpoint")
    try:
        path = model_path(ck)
        d = read_torch(path, "agent checkpoint")
    except MtrackError as exc:
        return Training(None, None, str(exc))
    want = run.spec.get("checkpoint_digest", "")
    if want and digest(path) != want:
        return Training(None, None, f"{path}: its digest is no longer the run's {want} (retrained since?)")
    if not isinstance(d, dict):
        return Training(None, None, f"{path}: not an agent checkpoint")
    if d.get("phase") == "a2c":
        return Training(bool(d.get("tracking")), True)
    # An imitation-phase model is the A2C recipe's own selection when it is the folder's model.pt
    # and that folder's training ran A2C updates (train-agent's metrics.json says how many).
    updates = 0
    if path.name == "model.pt" and (path.parent / "metrics.json").is_file():
        from stages.artifacts import read_json_file

        try:
            updates = int(read_json_file(path.parent / "metrics.json").get("updates", 0))
        except (MtrackError, AttributeError, TypeError, ValueError):
            updates = 0
    return Training(bool(d.get("tracking")), updates > 0, kept_imitation=updates > 0)


def trainings(runs: list[Run]) -> dict[str, Training]:
    return {r.name: training_of(r) for r in runs if is_learned(r)}


def label(run: Run, training: Training | None) -> str:
    """'LSTM-L (trained with tracking, + RL) + proactive (oracle)'; scripted runs as before."""
    from stages.report import paper

    agent = run.field("agent")
    if training is None:
        return f"{agent} + {run.field('tracker')} ({run.field('perception')})"
    return f"{paper.AGENT_NAMES.get(agent, agent)} ({training.describe()}) + {run.field('tracker')} ({run.field('perception')})"


def with_mtrack(run: Run, training: Training | None) -> bool | None:
    """The paper's two settings of a learned agent: M-Track (trained with tracking, proactive at
    test) True, neither False, any other combination None (no paper figure)."""
    if training is None or training.tracking is None or not training.rl:
        return None
    tracker = run.field("tracker")
    if training.tracking and tracker == "proactive":
        return True
    if not training.tracking and tracker == "none":
        return False
    return None


def runs_markdown(runs: list[Run], trains: dict[str, Training] | None = None) -> str:
    """The runs a table is made of, each with its episode count, folder, fingerprint and (learned)
    checkpoint; a note where runs of one split hold different numbers of episodes (a sample beside
    a whole split: their figures are over different episodes)."""
    trains = trains or {}
    lines = ["## Runs", "", "| run | split | episodes | agent | tracker | perception | training | fingerprint |"
             " checkpoint digest | folder |", "| --- | --- | ---: | --- | --- | --- | --- | --- | --- | --- |"]
    for r in runs:
        t = trains.get(r.name)
        lines.append(f"| {r.name} | {r.split} | {len(r.episodes)} | {r.field('agent')} | {r.field('tracker')} | "
                     f"{r.field('perception')} | {t.describe() if t else ''} | {r.fingerprint or 'no run.json'} | "
                     f"{r.spec.get('checkpoint_digest', '') or ''} | {r.path} |")
    notes = [f"- {r.name}: {t.why}" for r in runs if (t := trains.get(r.name)) and t.why]
    counts: dict[str, set[int]] = {}
    for r in runs:
        counts.setdefault(r.split, set()).add(len(r.episodes))
    notes += [f"- {split}: runs of {', '.join(str(n) for n in sorted(ns))} episodes: their figures are over different "
              "episodes (a sample beside the whole split), so rows compare only where the counts match"
              for split, ns in counts.items() if len(ns) > 1]
    return "\n".join(lines + ([""] + notes if notes else [])) + "\n"


def check_together(runs: list[Run]) -> None:
    """Runs compared in one table come from one world, one split per split group, and the runs that
    read builder milestones read one file per split: else one error naming them."""
    from stages.errors import MtrackError
    from stages.report.tables import split_group

    mixed = [r.name for r in runs if "+" in r.split]
    if mixed:
        raise MtrackError(f"run(s) {', '.join(mixed)} hold episodes of several splits: a table compares runs of one split")
    roots: dict[str, list[str]] = {}
    for r in runs:
        if r.spec.get("alfred"):
            roots.setdefault(str(Path(r.spec["alfred"]).resolve()), []).append(r.name)
    if len(roots) > 1:
        parts = "; ".join(f"{root}: {', '.join(names)}" for root, names in sorted(roots.items()))
        raise MtrackError(f"runs come from different worlds ({parts}): a table compares runs of one ALFRED root")
    by_group: dict[str, dict[str, list[str]]] = {}
    for r in runs:
        by_group.setdefault(split_group(r.split), {}).setdefault(r.split, []).append(r.name)
    for where in by_group.values():
        if len(where) > 1:
            parts = "; ".join(f"{split}: {', '.join(names)}" for split, names in sorted(where.items()))
            raise MtrackError(f"runs come from different splits ({parts}): a table compares runs of one split per "
                              "split group")
    files: dict[str, dict[str, list[str]]] = {}
    for r in runs:
        m = r.spec.get("milestones")
        if m and uses_builder(r.field("tracker")):
            files.setdefault(r.split, {}).setdefault(str(Path(m).resolve()), []).append(r.name)
    for split, where in files.items():
        if len(where) > 1:
            parts = "; ".join(f"{f}: {', '.join(names)}" for f, names in sorted(where.items()))
            raise MtrackError(f"runs of {split} read different builder milestones ({parts}): a table compares runs of "
                              "one milestone builder")


def check_one_rule(runs: list[Run]) -> None:
    """A table's runs all ran with track.settle_interactions or all without (its runs are not the
    paper's tracker and would fill the paper's rows); `report compare` sets the two against each other."""
    from stages.errors import MtrackError

    settled = sorted(r.name for r in runs if (r.spec.get("track") or {}).get("settle_interactions"))
    if settled and len(settled) < len(runs):
        raise MtrackError(f"run(s) {', '.join(settled)} ran with track.settle_interactions and the others without: a "
                          "table compares runs of one tracker rule (report them apart, or pair them with "
                          "`mtrack report compare`)")


def tracker_rank(tracker: str) -> int:
    return MODES.index(tracker) if tracker in MODES else len(MODES)
