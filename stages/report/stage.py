"""The report stage: evaluation runs (and the tagger's scores) in, data/report/<table>.{md,csv,png} out.

Each ``*_report`` function is one table's ``run(params, inputs..., out_dir) -> outputs``: it reads
its inputs, builds the table (stages/report/tables.py) and writes the three files.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from stages.errors import MtrackError
from stages.report import tables
from stages.report.fatal import classify_run
from stages.report.inputs import Run, load_plan_targets, load_run, load_steps, read_builder_scores, score_root
from stages.report.params import ReportParams
from stages.report.render import write_all
from stages.report.tables import Table

TABLES = ("errors", "results", "ablation", "tasks", "builder")


def _load(run_dirs: Sequence[Path]) -> list[Run]:
    if not run_dirs:
        raise MtrackError("no evaluation runs given")
    runs = sorted((load_run(p) for p in run_dirs), key=tables.run_order)
    names = [r.name for r in runs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise MtrackError(f"run(s) {', '.join(dup)} given twice ({', '.join(str(r.path) for r in runs if r.name in dup)})")
    return runs


def _finish(table: Table, params: ReportParams, out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return table, write_all(table, Path(out_dir), params.decimals, params.dpi)


def classify_runs(
    params: ReportParams, runs: Sequence[Run], plan: Path | None = None
) -> dict[str, pd.DataFrame]:
    """Run name -> per-episode first fatal errors (stages/report/fatal.py)."""
    targets = load_plan_targets(plan) if plan is not None else None
    out = {}
    for run in runs:
        steps = load_steps(run.path)
        out[run.name] = classify_run(run.episodes, steps, params.errors, targets)
    return out


def errors_report(
    params: ReportParams, run_dirs: Sequence[Path], out_dir: Path, plan: Path | None = None
) -> tuple[Table, dict[str, Path]]:
    """First fatal error table, one column per run; ``plan`` is prepare's actions.parquet (optional)."""
    runs = _load(run_dirs)
    notes = []
    if plan is not None:  # a plan table of another world would silently classify every episode without it
        tasks = set().union(*(set(r.episodes["task"].astype(str)) for r in runs))
        covered = len(tasks & set(load_plan_targets(plan, tasks)))
        if covered == 0:
            raise MtrackError(f"{plan}: holds the plan of none of the runs' {len(tasks)} tasks (a plan table of "
                              "another world?): give the evaluated root's prepare actions.parquet, or --plan none")
        if covered < len(tasks):
            notes.append(f"{plan} holds the plans of {covered} of the runs' {len(tasks)} tasks; the rest are "
                         "classified without a plan.")
    classified = classify_runs(params, runs, plan)
    table = tables.errors_table(classified)
    table.notes += notes
    if plan is None:
        table.notes.append(
            "No plan table (--plan): 'other object' means an interaction while the target was out of reach, and "
            "moving on is seen only from distances; both are much less reliable than with the plan."
        )
    return _finish(table, params, out_dir)


def results_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(tables.results_table(_load(run_dirs)), params, out_dir)


def ablation_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(tables.ablation_table(_load(run_dirs)), params, out_dir)


def tasks_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(tables.tasks_table(_load(run_dirs)), params, out_dir)


def builder_report(
    params: ReportParams, score_files: Sequence[Path], out_dir: Path
) -> tuple[Table, dict[str, Path]]:
    """The builder's F1 table from data/tag/score_<split>.json files."""
    if not score_files:
        raise MtrackError("no tagger score files given (expected data/tag/score_<split>.json)")
    scores = {tables.score_split(Path(p)): read_builder_scores(p) for p in score_files}
    table = tables.builder_table(scores)
    for p in score_files:
        root = score_root(p)
        if root:
            table.notes.append(f"{tables.score_split(Path(p))}: scored on {root} ({p})")
    return _finish(table, params, out_dir)
