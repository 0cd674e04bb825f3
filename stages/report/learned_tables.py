"""The learned agents' own tables: tracking at training x at test (the paper's Table 3) and the
ablation in the paper's Table 4 rows. Pure: runs and their agents' training in, a Table out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from stages.report import paper
from stages.report.inputs import Run
from stages.report.learned import KEPT_NOTE, Training
from stages.report.tables import Panel, PlotSpec, Table, _group_order, episode_metrics, split_group

SIGN = {False: "−", True: "+"}


@dataclass(frozen=True)
class Cell:
    """The run that fills a cell (None: not run) and what else matched it."""

    run: Run | None
    others: tuple[str, ...] = ()


def _pick(cands: list[Run], trains: dict[str, Training]) -> Cell:
    """The matching run, the one whose selected model came out of A2C first, then the one with the
    most episodes (the whole split over a sample of it, as the results and gains tables choose); ties by name."""
    if not cands:
        return Cell(None)
    ranked = sorted(cands, key=lambda r: (not trains[r.name].rl, -len(r.episodes), r.name))
    return Cell(ranked[0], tuple(r.name for r in ranked[1:]))


def _sr(run: Run | None, metric: str = "SR") -> float:
    return 100 * episode_metrics(run.episodes)[metric] if run is not None else np.nan


def _interval(run: Run | None, metric: str) -> tuple[float, float]:
    if run is None or not run.metrics:
        return np.nan, np.nan
    e = run.metrics.get(metric, {})
    return 100 * float(e.get("lo", np.nan)), 100 * float(e.get("hi", np.nan))


def train_test_table(runs: list[Run], trains: dict[str, Training]) -> Table:
    """SR by M-Track at training (rows) x at test (proactive vs none), per agent, per split group and
    perception; the paper's valid-unseen figures beside ours."""
    known = [r for r in runs if r.name in trains and trains[r.name].tracking is not None]
    agents = [a for a in paper.AGENT_NAMES if any(r.field("agent") == a for r in known)]
    groups = _group_order({split_group(r.split) for r in known})
    perceptions = sorted({r.field("perception") for r in known}, key=lambda p: p != "oracle")
    records, notes, panels = [], [], []
    for g in groups:
        for perc in perceptions:
            grid: dict[tuple[str, bool, bool], Cell] = {}
            block = [r for r in known if split_group(r.split) == g and r.field("perception") == perc]
            if not any(r.field("tracker") in ("none", "proactive") for r in block):
                continue  # a split group x perception nobody ran this table's runs on
            for train in (False, True):
                rec: dict = {"split": g, "perception": perc, "train": SIGN[train]}
                for a in agents:
                    for test, tracker in ((False, "none"), (True, "proactive")):
                        cands = [r for r in known if split_group(r.split) == g and r.field("perception") == perc
                                 and r.field("agent") == a and r.field("tracker") == tracker
                                 and trains[r.name].tracking == train]
                        cell = grid[(a, train, test)] = _pick(cands, trains)
                        col = f"{a}_test_{'on' if test else 'off'}"
                        rec[col] = _sr(cell.run)
                        rec[f"{col}_lo"], rec[f"{col}_hi"] = _interval(cell.run, "SR")
                        rec[f"{col}_paper"] = paper.TRAIN_TEST_SR[a][(train, test)] if g == "unseen" else np.nan
                        rec[f"{col}_run"] = cell.run.name if cell.run else "not run"
                        rec[f"{col}_fingerprint"] = cell.run.fingerprint if cell.run else ""
                        if cell.others:
                            notes.append(f"{g} {perc} {a} train {SIGN[train]} test {SIGN[test]}: "
                                         f"{cell.run.name} (also matched: {', '.join(cell.others)})")
                        if cell.run is not None and not trains[cell.run.name].rl:
                            notes.append(f"{cell.run.name}: its agent is imitation only (no A2C model was selected)")
                records.append(rec)
            for a in agents:
                v = {k: _sr(grid[(a, *k)].run) for k in ((False, False), (False, True), (True, False), (True, True))}
                if all(np.isfinite(x) for x in v.values()):
                    keeps = v[(True, True)] > max(v[(False, True)], v[(True, False)])
                    notes.append(f"{g} {perc} {paper.AGENT_NAMES[a]}: both ({v[(True, True)]:.2f}) "
                                 f"{'>' if keeps else 'is not above'} either alone ({v[(True, False)]:.2f} training, "
                                 f"{v[(False, True)]:.2f} test): the paper's order {'holds' if keeps else 'does not hold'}")
            order = [(tr, te) for tr in (False, True) for te in (False, True)]
            cats = [f"train {SIGN[tr]} / test {SIGN[te]}" for tr, te in order]
            series, intervals, labels = {}, {}, {}
            for a in agents:
                ours, theirs = paper.AGENT_NAMES[a], f"{paper.AGENT_NAMES[a]}: paper"
                cells = [grid[(a, *k)].run for k in order]
                series[ours] = [_sr(r) for r in cells]
                spans = [_interval(r, "SR") for r in cells]
                intervals[ours] = ([lo for lo, _ in spans], [hi for _, hi in spans])
                labels[ours] = [_bar_label(r, v) for r, v in zip(cells, series[ours], strict=True)]
                # Every panel has the same series, so that the one legend's colours hold in each.
                series[theirs] = [paper.TRAIN_TEST_SR[a][k] if g == "unseen" else np.nan for k in order]
                # Seen panels have no paper figure at all, and their title says so: no label per bar.
                labels[theirs] = [f"{v:.1f}" if np.isfinite(v) else "no figure" if g == "unseen" else ""
                                  for v in series[theirs]]
            title = f"{g}, {perc} perception" + ("" if g == "unseen" else " (the paper gives unseen only)")
            panels.append(Panel(title, cats, series, intervals, labels))
    data = pd.DataFrame.from_records(records)
    value_cols = [f"{a}_test_{t}{s}" for a in agents for t in ("off", "on") for s in ("", "_paper")]
    percent = value_cols
    hidden = [f"{a}_test_{t}_{w}" for a in agents for t in ("off", "on") for w in ("run", "fingerprint")]
    headers = {}
    for a in agents:
        for t, test in (("off", False), ("on", True)):
            headers[f"{a}_test_{t}"] = f"{paper.AGENT_NAMES[a]} test {SIGN[test]}"
            headers[f"{a}_test_{t}_paper"] = "paper"
    notes = [
        "SR (%) with (+) or without (−) M-Track at training (rows: the agent was trained with tracking) and at "
        "test (columns: proactive tracking vs none). paper: its Table 3, ALFRED valid unseen, its enhanced agents "
        "(RL and its ALFRED-trained detector); only unseen rows carry it. –: not run (the cell's run is missing, "
        "its CSV column <cell>_run says 'not run').",
        *notes,
    ]
    if not records:
        notes.append("No learned agent's run with a known training: nothing to tabulate.")
    return Table(
        "2x2", "Tracking at training x test (like the paper's Table 3)", data, ["split", "perception", "train"],
        PlotSpec("SR by M-Track at training x test, ours vs the paper", "SR (%)", panels,
                 colors=_paired_colours([paper.AGENT_NAMES[a] for a in agents], ": paper"),
                 caption="ours: SR with its 95% interval over n episodes; a line at 0 is a measured 0",
                 legend_columns=max(len(agents), 1)),
        notes, percent, hidden, headers,
    )


# Ours dark, the paper's the light shade of the same hue: one hue per agent.
_SHADES = (("#08519c", "#9ecae1"), ("#006d2c", "#a1d99b"), ("#a63603", "#fdae6b"), ("#54278f", "#bcbddc"))


def _paired_colours(names: list[str], suffix: str) -> dict[str, str]:
    out = {}
    for i, name in enumerate(names):
        out[name], out[f"{name}{suffix}"] = _SHADES[i % len(_SHADES)]
    return out


def _bar_label(run: Run | None, value: float) -> str:
    """A bar's text: its value and the episodes it is over, or that its run is missing."""
    if run is None:
        return "not run"
    return f"{value:.1f}\nn={len(run.episodes)}"


@dataclass(frozen=True)
class AblationRow:
    """One ablation row: what its run is (test tracker, perception, the agent's training)."""

    key: str  # the paper's row (paper.ABLATION_ROWS), None-like "" for rows the paper has not
    name: str
    rl: bool
    perception: str
    tracker: str
    train_tracking: bool | None  # None: either (with tracking preferred)
    oracle_of: str = ""  # the row whose oracle-perception counterpart this is


# The paper's Table 4 rows (our detector stands for its ALFRED-OD), then the tracked rows with
# oracle perception, which the paper has not: how far the detector falls below the oracle.
ABLATION = (
    AblationRow("imitation", "imitation only", False, "oracle", "none", False),
    AblationRow("rl", "+ RL", True, "oracle", "none", False),
    AblationRow("detector", "+ RL + detector", True, "detector", "none", False),
    AblationRow("binary", "+ binary", True, "detector", "binary", None),
    AblationRow("passive", "+ passive", True, "detector", "passive", True),
    AblationRow("proactive", "+ proactive (M-Track)", True, "detector", "proactive", True),
    AblationRow("gt", "gt milestones", True, "detector", "gt", True),
    AblationRow("", "+ binary, oracle", True, "oracle", "binary", None, oracle_of="binary"),
    AblationRow("", "+ passive, oracle", True, "oracle", "passive", True, oracle_of="passive"),
    AblationRow("", "+ proactive, oracle", True, "oracle", "proactive", True, oracle_of="proactive"),
    AblationRow("", "gt milestones, oracle", True, "oracle", "gt", True, oracle_of="gt"),
)
# A detector row's oracle counterpart: the same agent and tracker with oracle perception.
ORACLE_OF = {"detector": "+ RL", **{r.oracle_of: r.name for r in ABLATION if r.oracle_of}}


def _matches(run: Run, row: AblationRow, t: Training) -> bool:
    return (run.field("tracker") == row.tracker and run.field("perception") == row.perception and t.rl == row.rl
            and (row.train_tracking is None or t.tracking == row.train_tracking))


def _shared_drop(oracle: Run, detector: Run | None) -> float:
    """Oracle minus detector SR over the episodes both ran: a detector sample beside a whole-split
    oracle run is compared on the sample's episodes, not on two different sets."""
    from stages.report.compare import align

    if detector is None:
        return np.nan
    o, d = align(oracle, detector)
    return 100 * (episode_metrics(o)["SR"] - episode_metrics(d)["SR"])  # NaN where they share none


def learned_ablation_table(runs: list[Run], trains: dict[str, Training]) -> Table:
    """The paper's Table 4 for each learned agent: one row per component, ours beside the paper's."""
    known = [r for r in runs if r.name in trains and trains[r.name].tracking is not None]
    agents = [a for a in paper.AGENT_NAMES if any(r.field("agent") == a for r in known)]
    groups = [g for g in ("unseen", "seen")] + sorted({split_group(r.split) for r in known} - {"unseen", "seen"})
    records, notes, missing = [], [], []
    filled: dict[tuple[str, str, str], Run | None] = {}  # (agent, row name, split group) -> its run
    kept_rows: set[tuple[str, str]] = set()  # (agent, row name) whose A2C recipe kept an imitation model
    for a in agents:
        by_name: dict[str, dict[str, Cell]] = {}
        for row in ABLATION:
            cells = by_name[row.name] = {}
            for g in groups:
                cands = [r for r in known if r.field("agent") == a and split_group(r.split) == g
                         and _matches(r, row, trains[r.name])]
                if row.train_tracking is None and cands:  # either training: with tracking first
                    cands.sort(key=lambda r: not trains[r.name].tracking)
                    cands = [r for r in cands if trains[r.name].tracking == trains[cands[0].name].tracking]
                cells[g] = _pick(cands, trains)
                if cells[g].others:
                    notes.append(f"{a} {row.name} {g}: {cells[g].run.name} (also matched: {', '.join(cells[g].others)})")
        for row in ABLATION:
            cells = by_name[row.name]
            ran = any(c.run is not None for c in cells.values())
            if not row.key and not ran:
                continue  # an oracle counterpart nobody ran: not one of the paper's rows
            kept = row.rl and any(c.run is not None and trains[c.run.name].kept_imitation for c in cells.values())
            status = ("ran; A2C ran, selection kept an imitation model" if kept else "ran") if ran else "not run"
            if kept:
                kept_rows.add((a, row.name))
            rec: dict = {"agent": paper.AGENT_NAMES[a], "row": row.name, "status": status,
                         "tracker": row.tracker, "perception": row.perception}
            figures = paper.ABLATION[a].get(row.key) if row.key else None
            for g in groups:
                run = filled[(a, row.name, g)] = cells[g].run
                for i, m in enumerate(("SR", "GC")):
                    rec[f"{g}_{m}"] = _sr(run, m)
                    rec[f"{g}_{m}_lo"], rec[f"{g}_{m}_hi"] = _interval(run, m)
                    j = {"unseen": 0, "seen": 2}.get(g)
                    rec[f"{g}_{m}_paper"] = figures[j + i] if figures and j is not None else np.nan
                rec[f"{g}_run"] = run.name if run else "not run"
                rec[f"{g}_fingerprint"] = run.fingerprint if run else ""
            oracle = by_name.get(ORACLE_OF.get(row.key, ""), {}).get("unseen")
            if row.perception == "detector" and oracle is not None and oracle.run is not None:
                rec["unseen_SR_detector_drop"] = _shared_drop(oracle.run, cells["unseen"].run)
            else:
                rec["unseen_SR_detector_drop"] = np.nan
            if not ran:
                missing.append(f"{paper.AGENT_NAMES[a]} {row.name}")
            records.append(rec)
    data = pd.DataFrame.from_records(records)
    percent = [f"{g}_{m}{s}" for g in groups for m in ("SR", "GC") for s in ("", "_paper")] + ["unseen_SR_detector_drop"]
    hidden = ["unseen_SR_detector_drop"] if data.empty or not np.isfinite(
        data["unseen_SR_detector_drop"].to_numpy(float)).any() else []
    hidden += ["tracker", "perception"] + [f"{g}_{w}" for g in groups for w in ("run", "fingerprint")]
    for g in groups:
        if not data.empty and not np.isfinite(data[f"{g}_SR"].to_numpy(float)).any():
            hidden += [f"{g}_{m}" for m in ("SR", "GC")]  # a split group nobody ran: its paper columns stay
    headers = {"unseen_SR_detector_drop": "unseen SR: oracle − detector (shared episodes)"}
    notes = [
        "Rows as the paper's Table 4: imitation only (no A2C), + RL (A2C), + detector perception (our "
        "counterpart of its ALFRED-OD: the detector trained on our renders, in place of oracle perception), then "
        "+ binary (tracker binary: a head on the agent's state), + passive, + proactive checking and gt milestones, "
        "all with RL and the detector; the tracked rows are agents trained with tracking (binary: either, with "
        "tracking first). Rows ending ', oracle' are not the paper's: the same with oracle perception. "
        "paper: its validation figures (ALFRED). Brackets: 95% interval.",
        *([f"not run: {', '.join(missing)}"] if missing else []), *notes,
    ]
    panels = [] if data.empty else [_ablation_panel(data, filled, kept_rows, g, agents) for g in groups
                                    if f"{g}_SR" not in hidden]
    return Table(
        "ablation", "Ablation of the learned agents (like the paper's Table 4)", data, ["agent", "row", "status"],
        PlotSpec("Ablation: SR by component, ours vs the paper (validation)", "SR (%)", panels, horizontal=True,
                 colors={OURS: "#08519c", OURS_ORACLE: "#6baed6", PAPER: "#bdbdbd"},
                 caption="a paper row per line, our oracle-perception counterpart beside it\n"
                         + KEPT_NOTE),
        notes, percent, hidden, headers,
    )


OURS, OURS_ORACLE, PAPER = "ours", "ours, oracle perception in place of the detector", "paper"


def _ablation_panel(data: pd.DataFrame, filled: dict[tuple[str, str, str], Run | None],
                    kept_rows: set[tuple[str, str]], g: str, agents: list[str]) -> Panel:
    """The paper's rows, one line each, with ours, our oracle-perception counterpart (detector rows)
    and the paper's figure side by side; a bar's text gives its episode count or that it was not run."""
    rows = {(r["agent"], r["row"]): r for r in data.to_dict("records")}
    cats, series, labels = [], {OURS: [], OURS_ORACLE: [], PAPER: []}, {OURS: [], OURS_ORACLE: [], PAPER: []}
    lo_hi = {OURS: ([], []), OURS_ORACLE: ([], [])}
    for a in agents:
        name = paper.AGENT_NAMES[a]
        for row in (r for r in ABLATION if r.key):
            rec = rows.get((name, row.name))
            if rec is None:
                continue
            twin_name = ORACLE_OF[row.key] if row.perception == "detector" else None
            run = filled.get((a, row.name, g))
            twin = filled.get((a, twin_name, g)) if twin_name else None
            star = "*" if {(a, row.name), (a, twin_name)} & kept_rows else ""
            cats.append(f"{name}: {row.name}{star}")
            for key, r in ((OURS, run), (OURS_ORACLE, twin)):
                series[key].append(_sr(r))
                lo, hi = _interval(r, "SR")
                lo_hi[key][0].append(lo)
                lo_hi[key][1].append(hi)
                shown = key == OURS or twin_name  # an oracle row has no twin: no text beside its own bar
                labels[key].append(_bar_label(r, series[key][-1]).replace("\n", " ") if shown else "")
            v = rec[f"{g}_SR_paper"]
            series[PAPER].append(v)
            labels[PAPER].append(f"{v:.1f}" if np.isfinite(v) else "no figure")
    return Panel(g, cats, series, lo_hi, labels)
