"""What every command shares: the rich consoles and the error convention.

Any :class:`stages.errors.MtrackError` or OSError raised by a stage becomes one red line on stderr
(naming the path for an OSError) and exit code 2; tracebacks are kept for genuine bugs.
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
from rich.text import Text

from stages.errors import MtrackError
from stages.wordnet import use_project_nltk_data

F = TypeVar("F", bound=Callable[..., Any])

# Markup off: what the consoles print (paths, task and run names, messages) is printed literally;
# colour is given as a style, never inside the text.
console = Console(markup=False)
err_console = Console(stderr=True, markup=False)

EXIT_USER_ERROR = 2


def fail(message: str) -> None:
    """Print one error line and exit with code 2 (the message is printed literally, never as markup)."""
    err_console.print(Text.assemble(("error:", "bold red"), " ", message), highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_USER_ERROR)


def _params_given(ctx: typer.Context, param: typer.CallbackParam, value: Path) -> Path:
    """A --params file given on the command line must exist (only the default may be absent)."""
    source = ctx.get_parameter_source(param.name)
    # By name: typer ships its own copy of click, whose ParameterSource is another enum.
    if getattr(source, "name", None) != "DEFAULT" and not value.is_file():
        reason = ("is a folder, not a params file" if value.is_dir() else
                  "is not a regular file" if os.path.lexists(value) else "no such params file")
        fail(f"{value}: --params: {reason}")
    return value


PARAMS_OPTION = typer.Option(Path("params.yaml"), "--params", callback=_params_given,
                             help="params.yaml to read (CLI flags override it); without it, ./params.yaml if present.")


def os_error_line(exc: OSError) -> str:
    """``<path>: <reason>`` for an OS error (both paths of a rename), or its text where it names none."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if isinstance(exc, FileNotFoundError) and not exc.strerror:
        reason = "no such file or directory"
    elif isinstance(exc, FileExistsError):  # makedirs over a file
        reason = "exists and is not a folder"
    elif isinstance(exc, NotADirectoryError):
        reason = "a part of this path is a file, not a folder"
    elif isinstance(exc, IsADirectoryError):
        reason = "is a folder, not a file"
    paths = [os.fsdecode(p) for p in (exc.filename, exc.filename2) if p is not None]
    return f"{' -> '.join(paths)}: {reason}" if paths else reason


def handle_errors(fn: F | None = None, *, omp_wait_policy: str | None = "PASSIVE") -> Any:
    """Decorate a command so user errors print one line and exit 2.

    ``omp_wait_policy`` is set (unless the user set one) before the command imports torch:
    PASSIVE suits commands whose processes share a busy 2-core machine, where spinning OpenMP
    threads cost many times the CPU per frame. ``None`` keeps libgomp's default (spin briefly,
    then sleep), which training needs: its many small ops lose much of their parallelism when
    idle threads sleep; detector inference in one process is faster with it too (figures in
    docs/history.md).
    """
    if fn is None:
        return functools.partial(handle_errors, omp_wait_policy=omp_wait_policy)

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        os.environ.setdefault("HF_HUB_OFFLINE", "1")
        os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
        use_project_nltk_data()
        if omp_wait_policy:  # torch is imported inside command bodies: still in time
            os.environ.setdefault("OMP_WAIT_POLICY", omp_wait_policy)
        try:
            return fn(*args, **kwargs)
        except MtrackError as exc:
            fail(str(exc))
        except OSError as exc:  # unreadable input, read-only or full output, a file where a folder goes, ...
            fail(os_error_line(exc))
        except KeyboardInterrupt:
            err_console.print("interrupted; completed work is kept and the next run resumes", style="yellow")
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]
