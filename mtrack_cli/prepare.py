"""``mtrack prepare``: ALFRED json_2.1.0 (or a freshly generated world) -> the prepare tables."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from mtrack_cli._common import PARAMS_OPTION, console, err_console, handle_errors

cli = typer.Typer()


@cli.command("prepare")
@handle_errors
def prepare(
    alfred: Path = typer.Option(None, "--alfred", help="ALFRED root: holds json_2.1.0/ (and splits/, layouts/)."),
    splits: Path = typer.Option(None, "--splits", help="Splits file (default: <alfred>/splits/oct21.json if present)."),
    layouts: Path = typer.Option(None, "--layouts", help="Floor-plan layouts directory (default: <alfred>/layouts)."),
    out: Path = typer.Option(Path("data/prepare"), "--out", help="Where the tables go."),
    split: list[str] = typer.Option(None, "--split", help="Split(s) to read (repeatable; default from params.yaml)."),
    skip_invalid: bool = typer.Option(None, "--skip-invalid/--no-skip-invalid",
                                      help="Go on past bad trajectories and report them."),
    generate: bool = typer.Option(False, "--generate", help="Generate an ALFRED-format world into --out first."),
    n_train: int = typer.Option(None, "--n-train", help="With --generate: number of training tasks."),
    n_valid: int = typer.Option(None, "--n-valid", help="With --generate: tasks per validation split."),
    seed: int = typer.Option(None, "--seed", help="With --generate: the generator's seed."),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Read ALFRED trajectories into versioned Parquet tables.

    Writes tasks, annotations, steps, subgoals, actions and objects (.parquet) plus summary.json into
    --out. With --generate, first writes a procedurally generated ALFRED root (json_2.1.0/, layouts/,
    splits/oct21.json) into --out and then prepares it: the embedded default that needs no download.
    Nothing is overwritten unless every table was built.
    """
    from stages.alfred.params import PrepareParams
    from stages.alfred.prepare import run
    from stages.errors import MtrackError
    from stages.params import load_section

    params = load_section(PrepareParams, "prepare", params_path,
                          {"splits": split or None, "skip_invalid": skip_invalid})
    if generate:
        if alfred is not None:
            raise MtrackError("--generate and --alfred are exclusive: the generated root is written into --out")
        from stages.world.procgen import GenerateParams
        from stages.world.procgen import generate as gen

        gparams = load_section(GenerateParams, "generate", params_path,
                               {"n_train": n_train, "n_valid": n_valid, "seed": seed})
        gen(gparams, out)
        alfred = out
        err_console.print(f"generated an ALFRED root in {out}")
    elif alfred is None:
        raise MtrackError("give --alfred DIR (an ALFRED root) or --generate")
    elif any(v is not None for v in (n_train, n_valid, seed)):
        raise MtrackError("--n-train, --n-valid and --seed only apply with --generate")

    res = run(params, alfred, out, splits, layouts)
    table = Table(title=f"mtrack prepare -> {res.out_dir}")
    names = ["tasks", "annotations", "steps", "subgoals", "actions", "objects"]
    table.add_column("split")
    for n in names:
        table.add_column(n, justify="right")
    for sp, c in res.counts.items():
        table.add_row(sp, *(f"{c[n]:,}" for n in names))
    console.print(table)
    if res.skipped:
        err_console.print(f"skipped {len(res.skipped)} invalid trajectories:", style="yellow")
        for _p, e in res.skipped[:20]:
            err_console.print(f"  {e}", highlight=False)
        if len(res.skipped) > 20:
            err_console.print(f"  ... and {len(res.skipped) - 20} more (see {res.out_dir}/summary.json)")
    if res.short_annotations:
        err_console.print(f"{len(res.short_annotations)} annotations have fewer step sentences than "
                          f"subgoals (kept; listed in {res.out_dir}/summary.json)", style="yellow")
    if res.unknown_fields:
        err_console.print("unknown fields (kept out of the tables): " +
                          ", ".join(f"{k} x{v}" for k, v in sorted(res.unknown_fields.items())))
    console.print(f"done in {res.seconds:.1f} s")
