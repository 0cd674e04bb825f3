"""``mtrack``: the entry point that gathers every command group."""

from __future__ import annotations

import typer

from stages import __version__

from . import agents, detect, evaluate, prepare, report, tag, world

app = typer.Typer(
    name="mtrack",
    help=(
        "M-Track for ALFRED-style long-horizon vision-and-language navigation, on a CPU.\n\n"
        "Stages read and write versioned artifacts under data/<stage>/; params.yaml holds every "
        "hyperparameter and CLI flags override it for ad-hoc runs."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"mtrack {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """M-Track toolkit."""


# Every command module keeps its commands on its own Typer, ``cli``: a named group (``mtrack tag ...``)
# or a nameless one whose command joins the root (``mtrack prepare``). This order is --help's.
for module in (prepare, evaluate, agents, detect, tag, report, world):
    app.add_typer(module.cli)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
