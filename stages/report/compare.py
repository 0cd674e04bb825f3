"""Paired comparison of evaluation runs: each run minus a base run, episode by episode.

Two runs of one split share their episodes (task, repeat_idx), so the question "does B beat A?"
is answered by the per-episode difference, resampled in pairs (stages/evaluate/metrics.py,
``paired_differences``), not by comparing two independent intervals. Runs of a ``--sample`` are
paired with a full run over the episodes they share.
"""

from __future__ import annotations

import pandas as pd

from stages.errors import MtrackError
from stages.evaluate.metrics import paired_differences
from stages.report import paper
from stages.report.inputs import METRIC_NAMES, Run
from stages.report.learned import Training
from stages.report.params import PairedParams
from stages.report.tables import Panel, PlotSpec, Table

KEY = ["task", "repeat_idx"]
SHOWN = ("SR", "GC")  # PLWSR and PLWGC stay in the CSV


# A record's columns after its labels (_records), and the gains table's labels.
VALUES = ["n", "n_run", "n_base"] + [f"{m}_{x}" for m in METRIC_NAMES for x in ("base", "run", "diff", "diff_lo", "diff_hi")] \
    + ["SR_verdict", "GC_verdict"]
GAINS_LABELS = ["agent", "split", "run", "training", "base"]


def verdict(lo: float, hi: float) -> str:
    """Where the interval of a difference lies with respect to 0."""
    return "above 0" if lo > 0 else "below 0" if hi < 0 else "overlaps 0"


def align(base: Run, run: Run) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Both runs' rows of the episodes they share, in one order (empty where they share none)."""
    a = base.episodes.drop_duplicates(KEY).set_index(KEY)
    b = run.episodes.drop_duplicates(KEY).set_index(KEY)
    shared = a.index.intersection(b.index).sort_values()
    return a.loc[shared].reset_index(), b.loc[shared].reset_index()


def pair(base: Run, run: Run) -> tuple[pd.DataFrame, pd.DataFrame]:
    """:func:`align` for a paired comparison: an error for runs of other splits or no shared episode."""
    if base.split != run.split:
        raise MtrackError(f"runs {base.name} ({base.split}) and {run.name} ({run.split}) are of different splits: "
                          "a paired comparison needs the same episodes")
    a, b = align(base, run)
    if a.empty:
        raise MtrackError(f"runs {base.name} ({base.path}) and {run.name} ({run.path}) share no episode "
                          "(task, repeat_idx): nothing to pair")
    return a, b


Paired = tuple[Run, pd.DataFrame, pd.DataFrame]  # a run, then the base's and its rows of their shared episodes


def _records(base: Run, pairs: list[Paired], params: PairedParams) -> tuple[list[dict], list[str]]:
    """One record per run: its metrics minus the base run's over their shared episodes."""
    records, notes = [], []
    for run, a, b in pairs:
        diffs = paired_differences(a, b, params.bootstrap, params.confidence, params.seed)
        rec: dict = {"run": run.name, "base": base.name, "n": len(a), "n_run": len(run.episodes),
                     "n_base": len(base.episodes)}
        for m in METRIC_NAMES:
            d = diffs[m]
            rec[f"{m}_base"], rec[f"{m}_run"] = 100 * d["a"], 100 * d["b"]
            rec[f"{m}_diff"], rec[f"{m}_diff_lo"], rec[f"{m}_diff_hi"] = 100 * d["diff"], 100 * d["lo"], 100 * d["hi"]
        rec["SR_verdict"] = verdict(rec["SR_diff_lo"], rec["SR_diff_hi"])
        rec["GC_verdict"] = verdict(rec["GC_diff_lo"], rec["GC_diff_hi"])
        records.append(rec)
        if len(a) < max(len(run.episodes), len(base.episodes)):
            notes.append(f"{run.name}: paired over the {len(a)} episodes it shares with {base.name} "
                         f"({len(run.episodes)} and {len(base.episodes)} in the runs); the base and run columns "
                         "are over those episodes")
    return records, notes


def _panel(title: str, data: pd.DataFrame) -> Panel:
    return Panel(
        title=title, categories=list(data["run"]),
        series={m: list(data[f"{m}_diff"]) for m in SHOWN},
        intervals={m: (list(data[f"{m}_diff_lo"]), list(data[f"{m}_diff_hi"])) for m in SHOWN},
        labels={m: [f"{v:+.1f} [{lo:+.1f}, {hi:+.1f}] n={n}" for v, lo, hi, n in
                    zip(data[f"{m}_diff"], data[f"{m}_diff_lo"], data[f"{m}_diff_hi"], data["n"], strict=True)]
                for m in SHOWN},
    )


def _table(name: str, title: str, data: pd.DataFrame, panels: list[Panel], notes: list[str], labels: list[str],
           params: PairedParams, what: str) -> Table:
    percent = [f"{m}_{s}" for m in METRIC_NAMES for s in ("base", "run", "diff")]
    hidden = ["n_run", "n_base"] + [f"{m}_{s}" for m in METRIC_NAMES if m not in SHOWN for s in ("base", "run", "diff")]
    headers = {f"{m}_{s}": f"{m} {s}" for m in METRIC_NAMES for s in ("base", "run")}
    headers.update({f"{m}_diff": f"{m} run − base" for m in METRIC_NAMES})
    headers.update({"SR_verdict": "SR difference", "GC_verdict": "GC difference", "n": "paired episodes"})
    share = int(round(100 * params.confidence))
    notes.insert(0, f"Each row: the run minus {what}, episode by episode. Brackets: {share}% paired "
                    f"percentile-bootstrap interval ({params.bootstrap} resamples of the shared episodes, seed "
                    f"{params.seed}; report.paired in params.yaml); a difference is above or below 0 where its "
                    "whole interval is.")
    plot = PlotSpec(title=title, value_label="difference (percentage points)", panels=panels, horizontal=True,
                    caption=f"{share}% paired bootstrap intervals; an interval clear of 0 is a difference")
    return Table(name=name, title=title, data=data, labels=labels, plot=plot, notes=notes, percent=percent,
                 hidden=hidden, headers=headers, interval_note="")


def compare_table(base: Run, runs: list[Run], params: PairedParams) -> Table:
    """One row per run: its metrics minus the base run's over their shared episodes, with paired intervals."""
    if not runs:
        raise MtrackError(f"report compare: only the base run {base.name} given: name at least one run to compare with it")
    records, notes = _records(base, [(r, *pair(base, r)) for r in runs], params)
    data = pd.DataFrame.from_records(records)
    table = _table("compare", f"Paired differences from {base.name}", data, [_panel(f"minus {base.name}", data)],
                  notes, ["run", "base"], params, base.name)
    table.hidden.append("base")  # the title names it
    return table


def gains_table(runs: list[Run], trains: dict[str, Training], params: PairedParams) -> Table:
    """Per learned agent and split, every other run minus the agent's untracked run (trained without
    tracking, run without it, oracle perception: the paper's baseline), episode by episode; no rows
    (the notes say why) where no agent has such a run beside another. ``runs`` are learned runs."""
    from stages.report.learned import with_mtrack
    from stages.report.tables import run_order

    groups: dict[tuple[str, str], list[Run]] = {}
    for r in sorted(runs, key=run_order):
        groups.setdefault((r.field("agent"), r.split), []).append(r)
    records, notes = [], []
    for (agent, split), members in groups.items():
        bases = [r for r in members if with_mtrack(r, trains.get(r.name)) is False and r.field("perception") == "oracle"]
        if not bases:
            notes.append(f"{agent} {split}: no untracked run of the agent trained without tracking (oracle "
                         "perception) to compare the others with")
            continue
        base = max(bases, key=lambda r: len(r.episodes))  # the whole split over a sample of it
        others = [r for r in members if r is not base and trains.get(r.name) is not None
                  and trains[r.name].tracking is not None]
        notes += [f"{r.name}: training unknown ({trains[r.name].why}), left out" for r in members
                  if r is not base and r not in others and r.name in trains]
        pairs = [(r, *align(base, r)) for r in others]
        notes += [f"{r.name}: shares no episode with {base.name}, left out" for r, a, _ in pairs if a.empty]
        pairs = [p for p in pairs if not p[1].empty]
        if not pairs:
            continue
        recs, more = _records(base, pairs, params)
        for rec in recs:
            rec.update(agent=paper.AGENT_NAMES.get(agent, agent), split=split, training=trains[rec["run"]].describe())
        records += recs
        notes += more
    if not records:
        notes.append("No learned run to compare with its agent's untracked run.")
    data = pd.DataFrame.from_records(records, columns=GAINS_LABELS + VALUES)
    # One panel, every run a line (its name says its agent and split): panels per group would give a
    # one-line group bars as tall as the figure.
    panels = [_panel("minus its agent's untracked run on the same split (bases: the table's base column)", data)] \
        if len(data) else []
    return _table("gains", "Each learned run minus its agent's untracked run, episode by episode", data, panels,
                  notes, GAINS_LABELS, params,
                  "its agent's untracked run on the same split (trained and run without tracking)")
