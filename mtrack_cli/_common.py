"""What every command shares: the rich consoles and the error convention.

Any :class:`stages.errors.MtrackError` (and a few plain OS errors) raised by a stage becomes one
red line on stderr and exit code 2; tracebacks are kept for genuine bugs.
Heavy libraries (torch, transformers) are imported inside command bodies so that
``mtrack --help`` stays fast.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer
from rich.console import Console

from stages.errors import MtrackError
from stages.wordnet import use_project_nltk_data

F = TypeVar("F", bound=Callable[..., Any])

console = Console()
err_console = Console(stderr=True)

EXIT_USER_ERROR = 2

PARAMS_OPTION = typer.Option(Path("params.yaml"), "--params", help="params.yaml to read (CLI flags override it).")


def fail(message: str) -> None:
    """Print one error line and exit with code 2."""
    err_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_USER_ERROR)


def handle_errors(fn: F) -> F:
    """Decorate a command so user errors print one line and exit 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        os.environ.setdefault("HF_HUB_OFFLINE", "1")
        os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
        use_project_nltk_data()
        # Spinning OpenMP threads cost ~10x CPU per frame on a busy 2-core machine; torch is
        # imported inside command bodies, so this still takes effect.
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
        try:
            return fn(*args, **kwargs)
        except MtrackError as exc:
            fail(str(exc))
        except FileNotFoundError as exc:
            fail(f"{exc.filename}: no such file or directory")
        except KeyboardInterrupt:
            err_console.print("[yellow]interrupted[/]; completed work is kept and the next run resumes")
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]
