"""The report tables as data: one builder per table, each returning a :class:`Table`.

Builders are pure (DataFrames in, a Table out) so they are unit-tested without files; the
rendering to Markdown, CSV, PNG and the terminal lives in stages/report/render.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from stages.report import learned, paper
from stages.report.fatal import FAILURES, FED_LABELS, NEXT
from stages.report.inputs import METRIC_NAMES, Run
from stages.track.modes import MODES, tracks

NEXT_LABELS = {
    "collision": "Collision",
    "other_object": "Interact with other object",
    "wander": "Wander endlessly",
    "next_subtask": "Navigate to next subtask location",
    "other": "Other (stopped, no pattern)",
}
FAILURE_LABELS = {"interaction": "Interaction failure", "navigation": "Navigation failure"}


@dataclass
class Panel:
    """One subplot: grouped bars, one group per category, one bar per series."""

    title: str
    categories: list[str]
    series: dict[str, list[float]]
    # Optional 95% intervals per series, as (lo, hi) lists aligned with ``categories``.
    intervals: dict[str, tuple[list[float], list[float]]] = field(default_factory=dict)
    # Optional text per bar (aligned with ``categories``) in place of its value, e.g. the value and its
    # episode count, or why a bar is missing ("not run" is not "no paper figure").
    labels: dict[str, list[str]] = field(default_factory=dict)
    # Optional reference values per series (aligned with ``categories``), drawn as a marker on that
    # series' bar rather than as a bar of their own (the paper's figure beside ours).
    marks: dict[str, list[float]] = field(default_factory=dict)


@dataclass
class PlotSpec:
    title: str
    value_label: str
    panels: list[Panel]
    horizontal: bool = False
    # Stack the series within each category (one bar per category) instead of grouping them.
    stacked: bool = False
    # Optional colour per series name (matplotlib colour strings).
    colors: dict[str, str] = field(default_factory=dict)
    # Draw a single panel as a categories x series grid of coloured, annotated cells.
    heatmap: bool = False
    decimals: int = 1
    # A line under the title (e.g. what the shortened run names leave out).
    caption: str = ""
    legend_columns: int = 0  # 0: up to 3; the legend fills column by column
    mark_label: str = ""  # the legend entry of the panels' marks


@dataclass
class Table:
    """A rendered-to-be table: ``data`` is numeric (the CSV); ``labels`` are its row-label columns."""

    name: str
    title: str
    data: pd.DataFrame
    labels: list[str]
    plot: PlotSpec
    notes: list[str] = field(default_factory=list)
    # Columns shown as percentages / integers in Markdown and the terminal.
    percent: list[str] = field(default_factory=list)
    # Columns kept in the CSV only (counts, secondary scores), to keep the printed table narrow.
    hidden: list[str] = field(default_factory=list)
    # Display names of columns (e.g. run names without the parts all runs share).
    headers: dict[str, str] = field(default_factory=dict)
    # Markdown appended after the notes (e.g. the paper's own table, for comparison).
    appendix: str = ""
    # What the brackets are, said under the Markdown table where it has intervals ('' for none: the
    # notes say it).
    interval_note: str = "Brackets: 95% bootstrap interval from the run's metrics.json."


def short_names(names: list[str]) -> dict[str, str]:
    """Run names without the '-'-separated parts every run shares: the parts that tell them apart."""
    parts = [n.split("-") for n in names]
    if len(names) < 2 or len({len(p) for p in parts}) != 1:
        return {n: n for n in names}
    keep = [i for i in range(len(parts[0])) if len({p[i] for p in parts}) > 1]
    out = {n: "-".join(p[i] for i in keep) or n for n, p in zip(names, parts, strict=True)}
    return out if len(set(out.values())) == len(names) else {n: n for n in names}


def name_pattern(names: list[str]) -> str:
    """'valid_unseen-perturbed-*-oracle' for runs that differ only in their tracker ('' if none shared)."""
    short = short_names(names)
    if all(short[n] == n for n in names):
        return ""
    parts = [n.split("-") for n in names]
    return "runs " + "-".join(p if len({q[i] for q in parts}) == 1 else "*" for i, p in enumerate(parts[0]))


def shared_note(names: list[str]) -> list[str]:
    """A note naming what the shortened run names leave out."""
    short = short_names(names)
    if all(short[n] == n for n in names):
        return []
    common = [p for i, p in enumerate(names[0].split("-")) if len({n.split("-")[i] for n in names}) == 1]
    return [f"Run columns leave out the name parts every run shares ({', '.join(common)}); runs are named "
            "<split>-<agent>-<tracker>-<perception>."]


def run_order(run: Run) -> tuple:
    """Unseen before seen, then agent, perception, and tracker mode in the paper's order."""
    group = split_group(run.split)
    tracker = run.field("tracker")
    return (
        {"unseen": 0, "seen": 1}.get(group, 2), group, run.field("agent"), run.field("perception"),
        MODES.index(tracker) if tracker in MODES else len(MODES), run.name,
    )


def split_group(split: str) -> str:
    """'valid_unseen' -> 'unseen', 'valid_seen' -> 'seen'; other splits are their own group."""
    s = split.lower()
    if "unseen" in s:
        return "unseen"
    if "seen" in s:
        return "seen"
    return s


def _group_order(groups: set[str]) -> list[str]:
    return [g for g in ("unseen", "seen") if g in groups] + sorted(groups - {"unseen", "seen"})


def episode_metrics(ep: pd.DataFrame) -> dict[str, float]:
    """SR, GC, PLWSR, PLWGC as fractions, with ALFRED's formulas (ratios of sums, L*-weighted)."""
    if len(ep) == 0:
        return {k: float("nan") for k in METRIC_NAMES}
    weight = ep["expert_length"].astype(float).to_numpy()
    wsum = weight.sum()
    gc_total = ep["gc_total"].astype(float).sum()
    return {
        "SR": float(ep["success"].astype(float).mean()),
        "GC": float(ep["gc_met"].astype(float).sum() / gc_total) if gc_total > 0 else float("nan"),
        "PLWSR": float((ep["plw_sr"].to_numpy() * weight).sum() / wsum) if wsum > 0 else float("nan"),
        "PLWGC": float((ep["plw_gc"].to_numpy() * weight).sum() / wsum) if wsum > 0 else float("nan"),
    }


def run_label(run: Run) -> str:
    """A model's name without its split: 'perturbed + proactive (oracle)'."""
    return f"{run.field('agent')} + {run.field('tracker')} ({run.field('perception')})"


def model_label(run: Run, trains: dict[str, learned.Training]) -> str:
    """What a table calls the model a run measured: a learned run's label says its training."""
    t = trains.get(run.name)
    return learned.label(run, t) if t else run_label(run)


def _metric_rows(runs: list[Run], trains: dict[str, learned.Training] | None = None) -> tuple[list[dict], list[str]]:
    """Per run: label, group, fractions of each metric and metrics.json intervals; plus notes.
    ``trains``: the learned runs' training (their label says it; ``mtrack``: the paper's setting)."""
    trains = trains or {}
    rows, notes = [], []
    for run in runs:
        ours = episode_metrics(run.episodes)
        t = trains.get(run.name)
        row = {
            "model": model_label(run, trains), "run": run.name, "agent": run.field("agent"),
            "tracker": run.field("tracker"), "perception": run.field("perception"),
            "group": split_group(run.split), "n": len(run.episodes), "fingerprint": run.fingerprint,
            "mtrack": learned.with_mtrack(run, t),
        }
        for key in METRIC_NAMES:
            row[key] = ours[key]
            lo = hi = float("nan")
            if run.metrics is not None:
                entry = run.metrics[key]
                lo, hi = float(entry.get("lo", np.nan)), float(entry.get("hi", np.nan))
                value = float(entry["value"])
                if np.isfinite(ours[key]) and abs(value - ours[key]) > 1e-6:
                    notes.append(
                        f"{run.path / 'metrics.json'}: field '{key}.value' is {value:.6g} but episodes.parquet "
                        f"gives {ours[key]:.6g}; the table shows the episodes' figure"
                    )
            row[f"{key}_lo"], row[f"{key}_hi"] = lo, hi
        rows.append(row)
    # Two runs of one model on one split group would collide in a row; where the episode counts do
    # not decide between them, each row is named by its run instead.
    left_out, tied, dropped = samples_left_out([(r["model"], r["group"], r["n"], r["run"]) for r in rows])
    for i in tied:
        rows[i]["model"] = rows[i]["run"]
    return [r for i, r in enumerate(rows) if i not in left_out], notes + dropped


def samples_left_out(entries: Sequence[tuple[str, str, int, str]]) -> tuple[set[int], set[int], list[str]]:
    """Of (model, split group, episodes, run) entries: the indices left out because the same model
    has a run of more episodes on that split group (a sample beside the whole split is the same
    measurement on fewer episodes), the indices of runs of one model whose counts tie at the most
    (the caller tells them apart), and a note per model naming what was left out."""
    by_key: dict[tuple[str, str], list[int]] = {}
    for i, (model, group, _, _) in enumerate(entries):
        by_key.setdefault((model, group), []).append(i)
    left_out: set[int] = set()
    tied: set[int] = set()
    notes = []
    for (model, group), same in by_key.items():
        if len(same) < 2:
            continue
        most = max(entries[i][2] for i in same)
        top = [i for i in same if entries[i][2] == most]
        if len(top) == 1:
            left = [i for i in same if i != top[0]]
            left_out |= set(left)
            others = ", ".join(f"{entries[i][3]} ({entries[i][2]})" for i in left)
            notes.append(f"{model}, {group}: {entries[top[0]][3]} ({most} episodes) is shown; {others} of the same "
                         "model is left out")
        else:
            tied |= set(same)
    return left_out, tied, notes


def whole_splits(runs: Sequence[Run], trains: dict[str, learned.Training]) -> tuple[list[Run], list[str]]:
    """The runs a per-run table shows: a sample is left out beside its model's whole split, as in
    the results table (samples_left_out); notes name the runs left out."""
    left_out, _, notes = samples_left_out([(model_label(r, trains), split_group(r.split), len(r.episodes), r.name)
                                           for r in runs])
    return [r for i, r in enumerate(runs) if i not in left_out], notes


def results_table(runs: list[Run], trains: dict[str, learned.Training] | None = None) -> Table:
    """The paper's Table 1: SR / PLWSR / GC on unseen and seen splits, one row per model; beside a
    learned agent in the paper's two settings (``trains``), the paper's figure."""
    rows, notes = _metric_rows(runs, trains)
    groups = _group_order({r["group"] for r in rows})
    models = list(dict.fromkeys(r["model"] for r in rows))
    metrics = ("SR", "PLWSR", "GC")
    data = pd.DataFrame({"model": models})
    percent = []
    for g in groups:
        for m in metrics:
            col = f"{g}_{m}"
            percent.append(col)
            vals = {r["model"]: r for r in rows if r["group"] == g}
            data[col] = [100 * vals[x][m] if x in vals else np.nan for x in models]
            data[f"{col}_lo"] = [100 * vals[x][f"{m}_lo"] if x in vals else np.nan for x in models]
            data[f"{col}_hi"] = [100 * vals[x][f"{m}_hi"] if x in vals else np.nan for x in models]
            if trains:
                data[f"{col}_paper"] = [_paper_result(rows, x, g, m) for x in models]
                percent.append(f"{col}_paper")
        data[f"{g}_n"] = [next((r["n"] for r in rows if r["group"] == g and r["model"] == x), 0) for x in models]
        for what in ("run", "fingerprint"):
            data[f"{g}_{what}"] = [next((r[what] for r in rows if r["group"] == g and r["model"] == x), "")
                                   for x in models]
    hidden = [f"{g}_{what}" for g in groups for what in ("n", "run", "fingerprint")]
    counts = {g: sorted({int(v) for v in data[f"{g}_n"] if v}) for g in groups}
    notes += [f"{g}: {', '.join(map(str, counts[g]))} episodes per run" for g in groups]
    # One row per model, its SR / PLWSR / GC bars side by side and the paper's figure a mark on each:
    # with a bar per model and per paper figure the legend would need a colour per row.
    panels = []
    for g in groups:
        series = {m: list(data[f"{g}_{m}"]) for m in metrics}
        intervals = {m: (list(data[f"{g}_{m}_lo"]), list(data[f"{g}_{m}_hi"])) for m in metrics}
        # The run's size once per row, on its SR bar; "not run" once per row too.
        labels = {m: ["" if np.isnan(v) else f"{v:.1f}" for v in data[f"{g}_{m}"]] for m in metrics}
        labels["SR"] = ["not run" if np.isnan(v) else f"{v:.1f} n={int(k)}"
                        for v, k in zip(data[f"{g}_SR"], data[f"{g}_n"], strict=True)]
        marks = {m: list(data[f"{g}_{m}_paper"]) for m in metrics} if trains else {}
        c = counts[g]
        n = " or ".join(map(str, c)) if len(c) <= 2 else f"{c[0]}-{c[-1]}"
        panels.append(Panel(f"{g} (n = {n} episodes per run)", models, series, intervals, labels, marks))
    notes.append("Scores in %; PLWSR is SR weighted by expert/agent path length (ALFRED's definition).")
    if trains:
        notes.append("paper: the paper's Table 1 (ALFRED *test* unseen / seen, its enhanced agents with RL and its "
                     "ALFRED-trained detector), beside our runs of the same setting: trained without tracking and "
                     "tested untracked, or trained with tracking and tested proactive (M-Track); ours are on our "
                     "world's validation splits.")
    return Table(
        "results", "Results: SR / PLWSR / GC per model (like the paper's Table 1)", data, ["model"],
        PlotSpec("Results by model (whiskers: 95% bootstrap interval from metrics.json)", "score (%)", panels,
                 horizontal=True, colors=dict(zip(metrics, ("#1f77b4", "#ff7f0e", "#2ca02c"), strict=True)),
                 caption=learned.KEPT_NOTE if learned.any_kept(trains) else "",
                 mark_label="the paper's Table 1 (ALFRED test), on the rows of its two settings" if trains else "",
                 legend_columns=4),
        notes, percent, hidden,
    )


def _paper_result(rows: list[dict], model: str, group: str, metric: str) -> float:
    row = next((r for r in rows if r["model"] == model and r["mtrack"] is not None), None)
    if row is None or (row["agent"], row["mtrack"]) not in paper.TEST_RESULTS:
        return np.nan
    return paper.TEST_RESULTS[(row["agent"], row["mtrack"])].get(group, {}).get(metric, np.nan)


def ablation_table(runs: list[Run]) -> Table:
    """The paper's Table 4: one row per agent x perception x tracker mode, SR and GC per split group."""
    rows, notes = _metric_rows(runs)
    groups = _group_order({r["group"] for r in rows})
    keys = sorted(
        {(r["agent"], r["perception"], r["tracker"], r["model"]) for r in rows},
        key=lambda k: (k[0], k[1] != "detector", MODES.index(k[2]) if k[2] in MODES else 99, k[3]),
    )
    records = []
    for agent, perception, tracker, model in keys:
        rec = {
            "agent": agent, "perception": perception, "tracker": tracker,
            "detector": perception == "detector", "passive": tracker == "passive",
            "proactive": tracker == "proactive", "gt": tracker == "gt",
        }
        for g in groups:
            match = [r for r in rows if r["model"] == model and r["group"] == g]
            for m in ("SR", "GC"):
                rec[f"{g}_{m}"] = 100 * match[0][m] if match else np.nan
        records.append(rec)
    data = pd.DataFrame.from_records(records)
    percent = [f"{g}_{m}" for g in groups for m in ("SR", "GC")]
    # The gain over the same agent and perception without the tracker, on the headline metric.
    head = f"{groups[0]}_SR" if groups else None
    if head is not None:
        base = {(r["agent"], r["perception"]): r[head] for r in records if not tracks(r["tracker"])}
        data[f"{head}_gain"] = [
            r[head] - base[(r["agent"], r["perception"])] if (r["agent"], r["perception"]) in base else np.nan
            for r in records
        ]
        percent.append(f"{head}_gain")
    labels = [f"{a} / {p} / {t}" for a, p, t in zip(data["agent"], data["perception"], data["tracker"], strict=True)]
    panels = []
    for g in groups:
        panels.append(Panel(g, labels, {"SR": list(data[f"{g}_SR"]), "GC": list(data[f"{g}_GC"])}))
    notes.append(
        "Components: detector = our Mask R-CNN + reachability head (else oracle perception); passive = milestones "
        "checked after each action; proactive = checked before interactions; gt = milestones from the plan (upper bound)."
    )
    return Table(
        "ablation", "Ablation: tracker mode and perception (like the paper's Table 4)", data,
        ["agent", "perception", "tracker", "detector", "passive", "proactive", "gt"],
        PlotSpec("Ablation: SR and GC by agent / perception / tracker", "score (%)", panels, horizontal=True),
        notes, percent,
    )


def tasks_table(runs: list[Run], paper_runs: dict[str, str] | None = None) -> Table:
    """Completion by task type: subtasks completed / total (the paper's 'completion rate') and SR, per run;
    ``paper_runs``: run -> split group, for runs of VLN-BERT-L + M-Track (the paper's one such table)."""
    paper_runs = paper_runs or {}
    types = [t for t in paper.TASK_TYPE_NAMES]
    extra = sorted({t for r in runs for t in r.episodes["task_type"].astype(str)} - set(types))
    types += extra
    data = pd.DataFrame({"task_type": types, "name": [paper.TASK_TYPE_NAMES.get(t, t) for t in types]})
    percent, series = [], {}
    for run in runs:
        ep = run.episodes
        by = ep.groupby(ep["task_type"].astype(str))
        done = by["subtasks_completed"].sum().astype(float)
        total = by["subtasks_total"].sum().astype(float)
        sr = by["success"].mean().astype(float)
        n = by.size()
        data[f"{run.name}_completion"] = [100 * done[t] / total[t] if t in total and total[t] > 0 else np.nan for t in types]
        if run.name in paper_runs:
            theirs = paper.TASK_COMPLETION.get(paper_runs[run.name], {})
            data[f"{run.name}_completion_paper"] = [float(theirs.get(t, np.nan)) for t in types]
            percent.append(f"{run.name}_completion_paper")
        data[f"{run.name}_SR"] = [100 * sr[t] if t in sr else np.nan for t in types]
        data[f"{run.name}_n"] = [int(n[t]) if t in n else 0 for t in types]
        percent += [f"{run.name}_completion", f"{run.name}_SR"]
        series[run.name] = list(data[f"{run.name}_completion"])
        if run.name in paper_runs:
            series[f"{run.name} paper"] = list(data[f"{run.name}_completion_paper"])
    keep = data[[c for c in data.columns if c.endswith("_n")]].sum(axis=1) > 0
    data = data[keep].reset_index(drop=True)
    series = {k: [v for v, m in zip(vals, keep, strict=True) if m] for k, vals in series.items()}
    notes = ["completion = subtasks completed / subtasks in the plan, summed over the type's episodes (%); "
             "tasks.csv also has each run's SR (<run>_SR) and episode count (<run>_n) per type."]
    short = short_names([r.name for r in runs])
    notes += shared_note([r.name for r in runs])
    hidden = ["task_type"] + [c for r in runs for c in (f"{r.name}_SR", f"{r.name}_n")]
    headers = {f"{r.name}_completion": short[r.name] for r in runs}
    headers.update({f"{r}_completion_paper": "paper" for r in paper_runs})
    if paper_runs:
        notes.append("paper: the paper's supplementary table, VLN-BERT-L + M-Track on ALFRED valid unseen / seen, "
                     f"beside {', '.join(short[r] for r in paper_runs)}.")
    return Table(
        "tasks", "Completion by task type, % of subtasks (like the paper's supplementary table)", data,
        ["task_type", "name"],
        PlotSpec("Subtask completion by task type (% of the plan's subtasks)", "subtasks completed (%)",
                 [Panel("", list(data["name"]), {short.get(k) or f"paper ({short[k[:-6]]})": v
                                                  for k, v in series.items()})], heatmap=True,
                 caption=name_pattern([r.name for r in runs])),
        notes, percent, hidden, headers,
    )


def builder_table(scores: dict[str, dict[str, float]]) -> Table:
    """Milestone builder entity F1 per target type, ours beside the paper's (Table 2)."""
    splits = sorted(scores, key=lambda s: (s not in paper.BUILDER_F1, s))
    kinds = ["navigation", "interaction"]
    data = pd.DataFrame({"target_type": [k.capitalize() for k in kinds]})
    percent, panels = [], []
    for split in splits:
        data[f"{split}_ours"] = [scores[split].get(k, np.nan) for k in kinds]
        data[f"{split}_paper"] = [paper.BUILDER_F1.get(split, {}).get(k, np.nan) for k in kinds]
        percent += [f"{split}_ours", f"{split}_paper"]
        series = {"ours": list(data[f"{split}_ours"])}
        if split in paper.BUILDER_F1:
            series["paper"] = list(data[f"{split}_paper"])
        panels.append(Panel(split, list(data["target_type"]), series))
    notes = ["Entity-level F1 (%). The paper's figures are on ALFRED's valid_seen / valid_unseen: compare like with "
             "like only when ours were scored on ALFRED too (the root each file was scored on is below)."]
    return Table(
        "builder", "Milestone builder F1 (like the paper's Table 2)", data, ["target_type"],
        PlotSpec("Milestone builder entity F1: ours vs the paper", "F1 (%)", panels, decimals=2), notes, percent,
    )


def _paper_error_counts() -> dict[tuple[str, str], tuple[int, ...]]:
    """The paper's error table keyed by (error type, next action), sub-rows under their error type."""
    out, current = {}, ""
    for err, nxt, counts in paper.ERROR_TABLE:
        current = err or current
        out[(current, nxt)] = counts
    return out


def errors_table(classified: dict[str, pd.DataFrame], paper_cols: dict[str, str] | None = None) -> Table:
    """First fatal error counts, one column per run (the paper's supplementary error table);
    ``paper_cols``: run -> the paper's column (paper.ERROR_RUNS) shown beside it."""
    names = list(classified)
    paper_cols = paper_cols or {}
    rows: list[tuple[str, str, list[int]]] = []
    rows.append(("No error", "", [int((classified[r]["failure"] == "none").sum()) for r in names]))
    for f in FAILURES:
        rows.append((FAILURE_LABELS[f], "", [int((classified[r]["failure"] == f).sum()) for r in names]))
        for nx in NEXT:
            counts = [int(((classified[r]["failure"] == f) & (classified[r]["next"] == nx)).sum()) for r in names]
            rows.append(("", NEXT_LABELS[nx], counts))
    crashed = [int((classified[r]["failure"] == "crashed").sum()) for r in names]
    if any(crashed):
        rows.append(("Crashed (not classified)", "", crashed))
    # "row" names each line on its own ("Interaction failure: Collision"): the x axis of `dvc plots`.
    full, full_err = [], ""
    for err, nxt, _ in rows:
        full.append(f"{full_err}: {nxt}" if not err else err)
        if err:
            full_err = err.split()[0]
    theirs = _paper_error_counts()
    keys, current = [], ""
    for err, nxt, _ in rows:
        current = err or current
        keys.append((current, nxt))
    columns: dict[str, list] = {}
    for i, name in enumerate(names):
        columns[name] = [r[2][i] for r in rows]
        if name in paper_cols:
            j = paper.ERROR_RUNS.index(paper_cols[name])
            columns[f"{name}_paper"] = [theirs[k][j] if k in theirs else np.nan for k in keys]
    data = pd.DataFrame({"row": full, "error_type": [r[0] for r in rows], "next_action": [r[1] for r in rows],
                         **columns})
    # One stacked bar per run: no error, then interaction and navigation failures by what came next.
    short = short_names(names)
    segments: dict[str, list[float]] = {"No error": [float((classified[r]["failure"] == "none").sum()) for r in names]}
    colors = {"No error": "#bbbbbb"}
    blues = ("#08306b", "#2171b5", "#6baed6", "#9ecae1", "#deebf7")
    oranges = ("#7f2704", "#d94801", "#fd8d3c", "#fdae6b", "#fee6ce")
    for f, palette in zip(FAILURES, (blues, oranges), strict=True):
        for nx, colour in zip(NEXT, palette, strict=True):
            label = f"{FAILURE_LABELS[f].split()[0]}: {NEXT_LABELS[nx]}"
            segments[label] = [
                float(((classified[r]["failure"] == f) & (classified[r]["next"] == nx)).sum()) for r in names
            ]
            colors[label] = colour
    cats = [short[r] for r in names]
    # The paper's bar for each of its columns that a run stands beside, once: the notes say which runs.
    for col in (c for c in paper.ERROR_RUNS if c in paper_cols.values()):
        cats.append(f"paper {col} (ALFRED valid_unseen)")
        for label in segments:
            key = ("No error", "") if label == "No error" else (
                next(v for f, v in FAILURE_LABELS.items() if v.split()[0] == label.split(":")[0]), label.split(": ", 1)[1])
            counts = theirs.get(key)
            segments[label].append(float(counts[paper.ERROR_RUNS.index(col)]) if counts else 0.0)
    value_label = "episodes"
    if paper_cols:  # the paper's 821 episodes beside our few: each bar as shares of its episodes
        totals = np.sum([np.asarray(v, float) for v in segments.values()], axis=0)
        segments = {k: list(100 * np.asarray(v, float) / np.maximum(totals, 1)) for k, v in segments.items()}
        value_label = "% of the run's episodes"
    panels = [Panel("", cats, segments)]
    notes = [
        "First fatal error per failed episode: interaction failure = got within reach of the current subtask's "
        "target but never completed it; navigation failure = never got within reach. The indented rows say what "
        "the agent did next (definitions: stages/report/fatal.py).",
        *shared_note(names),
    ]
    return Table(
        "errors", "First fatal error per episode (like the paper's supplementary error table)", data,
        ["error_type", "next_action"],
        PlotSpec("First fatal error per episode, by run (blue: interaction failure, orange: navigation failure)",
                 value_label, panels, horizontal=True, stacked=True, colors=colors, caption=name_pattern(names)),
        notes + ([f"paper: the paper's counts (ALFRED valid_unseen, 821 episodes) beside each run of its setting: "
                  f"{', '.join(f'{short[n]} = {c}' for n, c in paper_cols.items())}."] if paper_cols else []),
        hidden=["row"], headers={**short_names(names), **{f"{n}_paper": f"paper {c}" for n, c in paper_cols.items()}},
        appendix=_paper_errors_markdown(),
    )


def fed_markdown(classified: dict[str, pd.DataFrame], tracked: Sequence[str]) -> str:
    """For the ``tracked`` runs, their next subtask errors by what the tracker fed at the onset
    (fatal.fed_at_onset): tracking removes them only where it still fed the failing step."""
    names = [n for n in tracked if "fed" in classified[n] and (classified[n]["fed"] != "").any()]
    if not names:
        return ""
    short = short_names(names)
    keys = list(FED_LABELS)
    lines = ["## Next subtask errors of tracked runs, by what the tracker fed when they began", "",
             "| run | next subtask errors | " + " | ".join(FED_LABELS[k] for k in keys) + " |",
             "| --- | ---: | " + " | ".join("---:" for _ in keys) + " |"]
    for n in names:
        fed = classified[n].loc[classified[n]["next"] == "next_subtask", "fed"]
        lines.append(f"| {short[n]} | {len(fed)} | " + " | ".join(str(int((fed == k).sum())) for k in keys) + " |")
    lines += ["", "The failing step is the subtask still unfinished when the episode ended (definitions: "
              "stages/report/fatal.py). 'A later step' means the tracker had already moved on: a milestone check "
              "passed, or the step was skipped, while the world's subtask was not done."]
    return "\n".join(lines) + "\n"


def _paper_errors_markdown() -> str:
    """The paper's supplementary error table (valid_unseen, 821 episodes), for comparison."""
    lines = ["## The paper's table (ALFRED valid_unseen, 821 episodes; L = LSTM-L, V = VLN-BERT-L)", "",
             "| error type | next action | " + " | ".join(paper.ERROR_RUNS) + " |",
             "| --- | --- | " + " | ".join("---:" for _ in paper.ERROR_RUNS) + " |"]
    for err, nxt, counts in paper.ERROR_TABLE:
        lines.append(f"| {err} | {nxt} | " + " | ".join(map(str, counts)) + " |")
    return "\n".join(lines) + "\n"


def score_split(path: Path) -> str:
    """data/tag/score_valid_seen.json -> 'valid_seen'."""
    stem = path.stem
    return stem[len("score_"):] if stem.startswith("score_") else stem
