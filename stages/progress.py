"""Progress bars for long stage work, drawn with rich on stderr.

Stages call :func:`track` around their slow loops; set ``MTRACK_PROGRESS=0`` (tests do) to
silence them. Progress goes to stderr so piped stdout stays clean.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import TypeVar

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

T = TypeVar("T")

_console = Console(stderr=True)


def enabled() -> bool:
    return os.environ.get("MTRACK_PROGRESS", "1") not in ("0", "false", "no")


def make_progress() -> Progress:
    return Progress(
        TextColumn("{task.description}", style="bold", markup=False),  # descriptions hold run names: literal
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=_console,
        transient=False,
        disable=not enabled(),
    )


def track(items: Iterable[T], description: str, total: int | None = None) -> Iterator[T]:
    """Iterate ``items`` with a progress bar (a no-op wrapper when progress is disabled)."""
    if total is None and hasattr(items, "__len__"):
        total = len(items)  # type: ignore[arg-type]
    if not enabled():
        yield from items
        return
    with make_progress() as progress:
        task = progress.add_task(description, total=total)
        for item in items:
            yield item
            progress.advance(task)


def note(text: str) -> None:
    """One line on stderr about long work starting (where it runs), shown when progress bars are."""
    if enabled():
        _console.print(text, markup=False, highlight=False)
