"""Reading what the report tables are made of: evaluation runs, plan targets, the tagger's scores.

A run directory holds episodes.parquet, steps.parquet and metrics.json (docs/architecture.md,
"Evaluation artifacts"). Readers name the file and the field on any mismatch.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from stages.alfred.prepare import ACTIONS
from stages.artifacts import read_json, read_json_file, read_metadata, read_table
from stages.errors import ArtifactError, MtrackError
from stages.evaluate.schemas import EPISODES, METRICS, RUN_INFO, STEPS  # cheap: the runner loads lazily
from stages.world.goals import episode_success

METRICS_SCHEMA = METRICS
METRIC_NAMES = ("SR", "GC", "PLWSR", "PLWGC")

# The step columns the error classifier reads (the rest stay on disk).
STEP_COLUMNS = (
    "task", "repeat_idx", "t", "subtask", "action", "object_id", "success", "agent_x", "agent_z",
    "rotation", "horizon", "target_distance", "target_reachable", "next_target_distance",
)
# Read too where a run recorded them (steps v2): the sentences the tracker fed at each step and its
# verdict, which say whether a 'next subtask' error followed the tracker's moving on.
TRACKER_COLUMNS = ("fed", "verdict")

@dataclass
class Run:
    """One evaluation run as read from data/evaluate/<run>/."""

    name: str
    path: Path
    episodes: pd.DataFrame
    metrics: dict[str, Any] | None  # None only for runs built in memory (load_run requires metrics.json)
    info: dict[str, Any] | None = None  # its run.json (fingerprint and spec), where the folder has one

    @property
    def fingerprint(self) -> str:
        return str(self.info.get("fingerprint", "")) if self.info else ""

    @property
    def spec(self) -> dict[str, Any]:
        return self.info["spec"] if self.info else {}

    @property
    def split(self) -> str:
        splits = sorted(set(self.episodes["split"]))
        return splits[0] if len(splits) == 1 else "+".join(splits)

    def field(self, column: str) -> str:
        """The single value of a per-run column (agent, tracker, perception), or 'mixed'."""
        values = sorted(set(self.episodes[column].astype(str)))
        return values[0] if len(values) == 1 else "mixed"


def discover_runs(root: str | Path) -> list[Path]:
    """Every run directory under ``root`` (one holding episodes.parquet), sorted by name."""
    root = Path(root)
    if not root.is_dir():
        raise MtrackError(f"{root}: no evaluation runs directory (run `mtrack evaluate` first)")
    runs = sorted(p.parent for p in root.glob("*/episodes.parquet"))
    if not runs:
        raise MtrackError(f"{root}: no run holds episodes.parquet (run `mtrack evaluate` first)")
    return runs


def resolve_runs(names: list[str] | None, root: str | Path) -> list[Path]:
    """Run names or paths -> run directories; all runs under ``root`` when ``names`` is empty.
    Every name that is no run is named in one error."""
    if not names:
        return discover_runs(root)
    out, missing = [], []
    for name in names:
        p = Path(name)
        if not (p / "episodes.parquet").exists():
            p = Path(root) / name
        if not (p / "episodes.parquet").exists():
            missing.append(name)
        out.append(p)
    if len(missing) == 1:
        p = Path(root) / missing[0] if not Path(missing[0]).is_absolute() else Path(missing[0])
        raise MtrackError(f"{p / 'episodes.parquet'}: no such run (looked for '{missing[0]}' under {root})")
    if missing:
        raise MtrackError(f"{root}: no such run(s) {', '.join(missing)} ({len(missing)} of the {len(names)} asked for; "
                          "give run names under --evaluate-dir or run folders)")
    return out


def load_run(path: str | Path) -> Run:
    """Read a finished run's episodes (checked against the contract) and its metrics.json."""
    path = Path(path)
    if not (path / "metrics.json").exists():
        # The evaluation writes metrics.json last: without it the folder's tables are not a finished run's.
        raise MtrackError(f"{path}: incomplete run (no metrics.json: its evaluation stopped before the end; rerun the "
                          "same `mtrack evaluate` to finish it, or leave the run out)")
    episodes = read_table(path / "episodes.parquet", EPISODES)
    _check_success_rule(path / "episodes.parquet", episodes)
    metrics = read_json(path / "metrics.json", METRICS_SCHEMA)
    for key in METRIC_NAMES:
        entry = metrics.get(key)
        if not isinstance(entry, dict) or not isinstance(entry.get("value"), int | float):
            raise ArtifactError(f"{path / 'metrics.json'}: field '{key}.value' is missing or not a number")
    names = sorted(set(episodes["run"].astype(str)))
    name = names[0] if len(names) == 1 else path.name
    return Run(name=name, path=path, episodes=episodes, metrics=metrics, info=read_run_json(path))


def read_run_json(path: Path) -> dict[str, Any] | None:
    """A run folder's run.json (fingerprint and spec), None where it has none."""
    f = Path(path) / RUN_INFO
    if not f.exists():
        return None
    doc = read_json_file(f)
    if not isinstance(doc, dict) or not isinstance(doc.get("spec"), dict) or not isinstance(doc.get("fingerprint"), str):
        raise ArtifactError(f"{f}: fields 'fingerprint' and 'spec' are missing: not a run.json written by mtrack evaluate")
    return doc


def _check_success_rule(path: Path, episodes: pd.DataFrame) -> None:
    """The report counts success as the runner does (stages.world.goals.episode_success): a run
    scored by another rule would make its SR incomparable with the others'."""
    cols = zip(episodes["success"], episodes["gc_met"], episodes["gc_total"], strict=True)
    bad = [i for i, (s, met, total) in enumerate(cols) if bool(s) != episode_success(int(met), int(total))]
    if bad:
        row = episodes.iloc[bad[0]]
        raise ArtifactError(
            f"{path}: field 'success' disagrees with its goal conditions in {len(bad)} episode(s) (first: "
            f"{row['task']} repeat {row['repeat_idx']}, {row['gc_met']}/{row['gc_total']}): success is every goal "
            f"condition met when the episode ends (re-run `mtrack evaluate --fresh`)"
        )


def load_steps(path: str | Path) -> pd.DataFrame:
    """The classifier's columns of a run's steps.parquet (and the tracker's, where the file has
    them), checked against the contract."""
    file = Path(path) / "steps.parquet"
    current = read_metadata(file).get("schema", {}).get("version") == STEPS.version  # v1 predates them
    return read_table(file, STEPS, columns=STEP_COLUMNS + (TRACKER_COLUMNS if current else ()))


def object_type(object_id: str | None) -> str | None:
    """ALFRED object ids are ``Type|x|y|z``; a slice's, ``Type|x|y|z|TypeSliced_N``, is a TypeSliced."""
    if not object_id:
        return None
    parts = object_id.split("|")
    return parts[-1].rsplit("_", 1)[0] if len(parts) > 4 else parts[0]


# task -> subtask (high_idx) -> (action, object type) pairs the expert plan does in it.
Plan = dict[str, dict[int, frozenset[tuple[str, str]]]]


def load_plan_targets(path: str | Path, tasks: Iterable[str] | None = None) -> Plan:
    """task -> subtask (high_idx) -> the (action, object type) pairs the expert plan does in it.

    ``path`` is prepare's actions.parquet (or a directory holding it). Navigation-only subtasks map
    to an empty set: any interaction there is one the subtask does not need. ``tasks`` keeps
    only those tasks (the runs' own), which keeps the full ALFRED table quick to read.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "actions.parquet"
    df = read_table(path, ACTIONS, columns=["task", "high_idx", "action", "object_id", "receptacle_object_id"])
    if tasks is not None:
        df = df[df["task"].isin(set(tasks))]
    out: dict[str, dict[int, set[tuple[str, str]]]] = {}
    for task, high, action, obj, recep in df.itertuples(index=False):
        pairs = out.setdefault(str(task), {}).setdefault(int(high), set())
        for oid in (obj, recep):  # PutObject acts on the receptacle; keep the held object too
            if isinstance(oid, str) and oid:
                pairs.add((str(action), object_type(oid)))
    return {task: {k: frozenset(v) for k, v in subs.items()} for task, subs in out.items()}


def parse_injected(entry: str) -> tuple[str, int, int]:
    """The perturbed agent's ``"<kind>@<t>:<subtask>"`` -> (kind, t, subtask); -1 where absent."""
    kind, _, where = str(entry).partition("@")
    t, _, k = where.partition(":")
    try:
        return kind, int(t) if t else -1, int(k) if k else -1
    except ValueError:
        return kind, -1, -1


def injected_category(kind: str, aliases: dict[str, list[str]]) -> str | None:
    """The error category an injected-failure label names (longest matching alias wins), or None."""
    norm = re.sub(r"[^a-z0-9]", "_", kind.lower())
    best: tuple[int, str] | None = None
    for category, words in aliases.items():
        for w in words:
            if w in norm and (best is None or len(w) > best[0]):
                best = (len(w), category)
    return best[1] if best else None


def find_plan(candidates: Iterable[str | Path], run_dirs: Iterable[str | Path]) -> tuple[Path | None, int, int]:
    """The prepare actions table among ``candidates`` that holds most of the runs' tasks.

    Returns (path or None, tasks it covers, tasks in the runs).
    """
    tasks: set[str] = set()
    for d in run_dirs:
        tasks |= set(read_table(Path(d) / "episodes.parquet", EPISODES, columns=["task"])["task"])
    best, cover = None, 0
    for cand in map(Path, candidates):
        if cand.exists():
            n = len(tasks & set(read_table(cand, ACTIONS, columns=["task"])["task"]))
            if n > cover:
                best, cover = cand, n
    return best, cover, len(tasks)


# --- the tagger's score JSON -------------------------------------------------------------------

ENTITY_KEYS = {
    "navigation": ("navigation", "nav"),
    "interaction": ("interaction", "inter", "int"),
}
_F1_KEYS = ("f1", "f1_score", "f", "f-score", "fscore")


def _norm(key: str) -> str:
    return re.sub(r"[^a-z0-9]", "", str(key).lower())


def _find_f1(node: Any) -> float | None:
    if isinstance(node, int | float) and not isinstance(node, bool):
        return float(node)
    if isinstance(node, dict):
        for k, v in node.items():
            if _norm(k) in {_norm(x) for x in _F1_KEYS} and isinstance(v, int | float):
                return float(v)
    return None


def _search_entities(node: Any, where: str) -> dict[str, tuple[float, str]]:
    """Depth-first: the first mapping whose keys name entity types, with an F1 under each."""
    found: dict[str, tuple[float, str]] = {}
    if not isinstance(node, dict):
        return found
    for kind, aliases in ENTITY_KEYS.items():
        for k, v in node.items():
            if _norm(k) in aliases:
                f1 = _find_f1(v)
                if f1 is not None:
                    found[kind] = (f1, f"{where}.{k}" if where else str(k))
                    break
    if len(found) == len(ENTITY_KEYS):
        return found
    # Prefer per-type blocks of the step-level (not goal-level) score when both are present.
    keys = sorted(node, key=lambda k: (_norm(k).startswith("goal"), str(k)))
    for k in keys:
        sub = _search_entities(node[k], f"{where}.{k}" if where else str(k))
        if len(sub) == len(ENTITY_KEYS):
            return sub
    return found


def read_builder_scores(path: str | Path) -> dict[str, float]:
    """Entity F1 per type (navigation, interaction) in percent from data/tag/score_<split>.json.

    The tagger's layout is read defensively: any nesting that has per-type entries (``nav``/
    ``navigation``, ``inter``/``interaction``) each holding an ``f1`` number (or being one).
    Fractions (every F1 <= 1) are turned into percentages.
    """
    path = Path(path)
    if not path.exists():
        raise MtrackError(f"{path}: no such file (run `mtrack tag score` first)")
    doc = read_json_file(path)
    if not isinstance(doc, dict):
        raise ArtifactError(f"{path}: expected a JSON object at the top level")
    doc.pop("mtrack.schema", None)
    found = _search_entities(doc, "")
    missing = [k for k in ENTITY_KEYS if k not in found]
    if missing:
        raise ArtifactError(
            f"{path}: no F1 for entity type(s) {', '.join(missing)} "
            f"(expected a field like 'nav.f1' / 'inter.f1' or 'navigation.f1' / 'interaction.f1')"
        )
    for value, where in found.values():
        if not math.isfinite(value) or value < 0 or value > 100:
            raise ArtifactError(f"{path}: field '{where}' is {value}, expected an F1 in [0, 1] or [0, 100]")
    # One scale for the file: fractions when every F1 is at most 1.
    scale = 100.0 if all(v <= 1.0 for v, _ in found.values()) else 1.0
    return {kind: value * scale for kind, (value, _) in found.items()}


def score_root(path: str | Path) -> str | None:
    """The data the tagger scored (its ``root`` field), to say beside the paper's ALFRED figures."""
    try:
        doc = json.loads(Path(path).read_bytes())
    except (OSError, ValueError):
        return None
    root = doc.get("root") if isinstance(doc, dict) else None
    return str(root) if isinstance(root, str) and root else None
