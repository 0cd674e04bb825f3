"""The report stage: evaluation runs (and the tagger's scores) in, data/report/<table>.{md,csv,png} out.

Each ``*_report`` function is one table's ``run(params, inputs..., out_dir) -> outputs``: it reads
its inputs, builds the table (stages/report/tables.py) and writes the three files.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from stages.artifacts import read_table
from stages.errors import MtrackError
from stages.evaluate.schemas import STEPS
from stages.report import learned, paper, tables
from stages.report.fatal import classify_run
from stages.report.inputs import Run, load_plan_targets, load_run, load_steps, read_builder_scores, score_root
from stages.report.params import ReportParams
from stages.report.render import write_all
from stages.report.tables import Table

TABLES = ("errors", "results", "2x2", "ablation", "tasks", "builder", "compare", "gains")


def load_runs(run_dirs: Sequence[Path], paired: bool = False) -> list[Run]:
    """The runs, checked to belong in one table (``paired``: a `report compare`, which may also set
    two tracker rules against each other)."""
    if not run_dirs:
        raise MtrackError("no evaluation runs given")
    runs = sorted((load_run(p) for p in run_dirs), key=tables.run_order)
    names = [r.name for r in runs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise MtrackError(f"run(s) {', '.join(dup)} given twice ({', '.join(str(r.path) for r in runs if r.name in dup)})")
    learned.check_together(runs)
    if not paired:
        learned.check_one_rule(runs)
    return runs


def _named(table: Table, runs: Sequence[Run], trains: dict[str, learned.Training] | None = None) -> Table:
    """The table with its Markdown naming the runs it was made of (and what a starred training means)."""
    if learned.any_kept(trains) and learned.KEPT_NOTE not in table.notes:
        table.notes.append(learned.KEPT_NOTE)
    table.appendix = "\n".join(x for x in (table.appendix, learned.runs_markdown(list(runs), trains)) if x)
    return table


def _finish(table: Table, params: ReportParams, out_dir: Path) -> tuple[Table, dict[str, Path]]:
    """Write the table's three files."""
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


def errors_table(params: ReportParams, runs: Sequence[Run], plan: Path | None = None) -> Table:
    """First fatal error table, one column per run; ``plan`` is prepare's actions.parquet (optional)."""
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
    trains = learned.trainings(runs)
    shown, left = tables.whole_splits(runs, trains)
    classified = classify_runs(params, shown, plan)
    paper_cols = {}
    for r in shown:
        setting = learned.with_mtrack(r, trains.get(r.name))
        if setting is not None and tables.split_group(r.split) == "unseen":
            paper_cols[r.name] = paper.ERROR_COLUMNS[(r.field("agent"), setting)]
    table = tables.errors_table(classified, paper_cols)
    table.notes += notes + left
    tracked = [r.name for r in shown if r.field("tracker") != "none"]
    table.appendix = "\n".join(x for x in (tables.fed_markdown(classified, tracked), table.appendix) if x)
    if plan is None:
        table.notes.append(
            "No plan table (--plan): 'other object' means an interaction while the target was out of reach, and "
            "moving on is seen only from distances; both are much less reliable than with the plan."
        )
    return _named(table, runs, trains)


def errors_report(
    params: ReportParams, run_dirs: Sequence[Path], out_dir: Path, plan: Path | None = None
) -> tuple[Table, dict[str, Path]]:
    return _finish(errors_table(params, load_runs(run_dirs), plan), params, out_dir)


def results_table(runs: Sequence[Run]) -> Table:
    trains = learned.trainings(runs)
    return _named(tables.results_table(runs, trains), runs, trains)


def results_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(results_table(load_runs(run_dirs)), params, out_dir)


def _learned_runs(runs: list[Run], table: str) -> list[Run]:
    mine = [r for r in runs if learned.is_learned(r)]
    if not mine:
        raise MtrackError(f"report {table}: none of the {len(runs)} runs is a learned agent's ({', '.join(r.name for r in runs[:4])}"
                          f"{', ...' if len(runs) > 4 else ''}): evaluate --agent lstm or vlnbert first")
    return mine


def train_test_table(runs: Sequence[Run]) -> Table:
    """Tracking at training x test for the learned agents among ``runs`` (the paper's Table 3)."""
    from stages.report import learned_tables

    mine = _learned_runs(list(runs), "2x2")
    trains = learned.trainings(mine)
    return _named(learned_tables.train_test_table(mine, trains), mine, trains)


def train_test_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(train_test_table(load_runs(run_dirs)), params, out_dir)


def ablation_table(runs: Sequence[Run]) -> Table:
    """The learned agents' runs in the paper's Table 4 rows; scripted runs only: one row per
    agent x perception x tracker."""
    mine = [r for r in runs if learned.is_learned(r)]
    if not mine:
        return _named(tables.ablation_table(runs), runs)
    from stages.report.learned_tables import learned_ablation_table

    trains = learned.trainings(mine)
    table = learned_ablation_table(mine, trains)
    if len(mine) < len(runs):
        table.notes.append(f"Scripted agents' runs left out: {', '.join(r.name for r in runs if r not in mine)}.")
    return _named(table, mine, trains)


def ablation_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(ablation_table(load_runs(run_dirs)), params, out_dir)


def tasks_table(runs: Sequence[Run]) -> Table:
    trains = learned.trainings(runs)
    shown, left = tables.whole_splits(runs, trains)
    paper_runs = {r.name: tables.split_group(r.split) for r in shown
                  if r.field("agent") == "vlnbert" and learned.with_mtrack(r, trains.get(r.name))}
    table = tables.tasks_table(shown, paper_runs)
    table.notes += left
    return _named(table, runs, trains)


def tasks_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(tasks_table(load_runs(run_dirs)), params, out_dir)


def builder_table(score_files: Sequence[Path]) -> Table:
    """The builder's F1 table from data/tag/score_<split>.json files."""
    if not score_files:
        raise MtrackError("no tagger score files given (expected data/tag/score_<split>.json)")
    scores = {tables.score_split(Path(p)): read_builder_scores(p) for p in score_files}
    table = tables.builder_table(scores)
    for p in score_files:
        root = score_root(p)
        if root:
            table.notes.append(f"{tables.score_split(Path(p))}: scored on {root} ({p})")
    return table


def builder_report(
    params: ReportParams, score_files: Sequence[Path], out_dir: Path
) -> tuple[Table, dict[str, Path]]:
    """The builder's F1 table from data/tag/score_<split>.json files."""
    return _finish(builder_table(score_files), params, out_dir)


def compare_report(params: ReportParams, base_dir: Path, run_dirs: Sequence[Path],
                   out_dir: Path) -> tuple[Table, dict[str, Path]]:
    """Each run minus the base run, episode by episode, with paired bootstrap intervals (compare.py)."""
    from stages.report.compare import compare_table

    runs = load_runs([base_dir, *run_dirs], paired=True)
    base = next(r for r in runs if r.path == Path(base_dir))
    by_path = {r.path: r for r in runs}
    others = [by_path[Path(d)] for d in run_dirs if by_path[Path(d)] is not base]  # in the order asked for
    trains = learned.trainings(runs)
    return _finish(_named(compare_table(base, others, params.paired), runs, trains), params, out_dir)


def gains_table(params: ReportParams, runs: Sequence[Run]) -> Table:
    """Every learned run minus its agent's untracked run, paired (compare.py)."""
    from stages.report.compare import gains_table as build

    mine = _learned_runs(list(runs), "gains")
    trains = learned.trainings(mine)
    return _named(build(mine, trains, params.paired), mine, trains)


def gains_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: Path) -> tuple[Table, dict[str, Path]]:
    return _finish(gains_table(params, load_runs(run_dirs)), params, out_dir)


def all_tables(params: ReportParams, run_dirs: Sequence[Path], plan: Path | None = None,
               score_files: Sequence[Path] = ()) -> list[Table]:
    """Every table of `mtrack report all`, in its order, built without writing (the HTML page's)."""
    runs = load_runs(run_dirs)
    out = [results_table(runs), errors_table(params, runs, plan), ablation_table(runs), tasks_table(runs)]
    if any(learned.is_learned(r) for r in runs):
        out.insert(1, train_test_table(runs))
        out.insert(2, gains_table(params, runs))
    return out + ([builder_table(score_files)] if score_files else [])


def episode_report(params: ReportParams, run_dir: Path, task: str, repeat_idx: int | None, out_dir: Path,
                   plan: Path | None = None, fmt: str = "gif", alfred: Path | None = None):
    """One episode of a run replayed as an animation and a contact sheet (stages/report/episode.py),
    labelled with the first fatal error the classifier finds in it."""
    from stages.report.episode import render_episode
    from stages.report.fatal import FatalError
    from stages.report.replay import load_episode

    run = load_run(run_dir)
    steps = read_table(Path(run_dir) / "steps.parquet", STEPS)
    ep = load_episode(run_dir, task, repeat_idx, run.episodes, steps)
    targets = load_plan_targets(plan, [ep.task]) if plan is not None else None
    fe = classify_run(pd.DataFrame([ep.row]), ep.steps, params.errors, targets).iloc[0]
    fatal = FatalError(fe.failure, fe.next, int(fe.subtask), int(fe.t_fail), int(fe.t_next))
    return render_episode(ep, out_dir, fatal, fmt, alfred)
