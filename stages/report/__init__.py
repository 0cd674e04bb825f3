"""The paper's tables from evaluation runs: first fatal errors, results, ablation, task types, builder F1."""

from stages.report.fatal import FatalError, classify, classify_run
from stages.report.params import ErrorParams, ReportParams
from stages.report.stage import (
    TABLES,
    ablation_report,
    builder_report,
    classify_runs,
    compare_report,
    errors_report,
    gains_report,
    results_report,
    tasks_report,
    train_test_report,
)

__all__ = [
    "TABLES", "ErrorParams", "FatalError", "ReportParams", "ablation_report", "builder_report", "classify",
    "classify_run", "classify_runs", "compare_report", "errors_report", "gains_report", "results_report", "tasks_report",
    "train_test_report",
]
