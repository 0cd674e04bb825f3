"""``mtrack tag``: train the milestone builder, tag a split into milestones, score it."""

from __future__ import annotations

from pathlib import Path

import typer

from mtrack_cli._common import PARAMS_OPTION, console, fail, handle_errors

MODEL_DIR = Path("data/tag/model")
OUT_DIR = Path("data/tag")

cli = typer.Typer(
    name="tag",
    help=(
        "The milestone builder (BERT-CRF). `mtrack tag --split S` writes data/tag/milestones.parquet "
        "(one row per merged step: targets, types, word spans, scores); `mtrack tag train` trains the "
        "tagger on ALFRED's metadata labels; `mtrack tag score --split S` prints entity P/R/F1."
    ),
    invoke_without_command=True,
    no_args_is_help=False,
)

# --alfred as every command names the ALFRED root; --root, this group's older name, still works.
ALFRED_OPTION = typer.Option(None, "--alfred", "--root", help="ALFRED root (real or generated); default: params tag.root.")
MODEL_OPTION = typer.Option(MODEL_DIR, "--model", help="Model directory written by `mtrack tag train`.")
DEVICE_OPTION = typer.Option(None, "--device", help="torch device, e.g. cpu (default: params tag.device).")


def _params(params_path: Path, overrides: dict):
    from stages.params import load_section
    from stages.tag.params import TagParams

    return load_section(TagParams, "tag", params_path, overrides)


def _root(params, alfred: Path | None) -> Path:
    return Path(alfred) if alfred is not None else Path(params.root)


@cli.callback()
@handle_errors
def tag_split(
    ctx: typer.Context,
    split: list[str] = typer.Option(None, "--split", help="Split to tag, e.g. valid_seen; repeat for several."),
    alfred: Path = ALFRED_OPTION,
    model: Path = MODEL_OPTION,
    out: Path = typer.Option(OUT_DIR, "--out", help="Directory for milestones.parquet."),
    device: str = DEVICE_OPTION,
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Tag every step sentence of --split (repeatable) into OUT/milestones.parquet (tag.milestones/v1).

    A step whose sentence has no target is merged into the next one, as in the paper.
    """
    if ctx.invoked_subcommand is not None:
        return
    if not split:
        console.print(ctx.get_help())
        fail("give --split SPLIT to tag a split, or a subcommand (train, score)")
    from stages.tag.stage import run_milestones

    p = _params(params_path, {"device": device})
    path = run_milestones(p, _root(p, alfred), split, model, out)
    from stages.artifacts import read_table
    from stages.tag.stage import MILESTONES

    df = read_table(path, MILESTONES)
    n_empty = int((df["targets"].map(len) == 0).sum())
    console.print(f"wrote {path}: {len(df)} steps of {df[['task', 'repeat_idx']].drop_duplicates().shape[0]} "
                  f"annotations; {n_empty} without targets")


@cli.command("train")
@handle_errors
def train(
    alfred: Path = ALFRED_OPTION,
    out: Path = typer.Option(MODEL_DIR, "--out", help="Model directory (checkpoint.pt, model.pt, train.json)."),
    epochs: int = typer.Option(None, "--epochs", help="Training epochs (params tag.epochs)."),
    max_train_sentences: int = typer.Option(None, "--max-train-sentences",
                                            help="Train on a seeded sample of this many sentences (0 = all)."),
    freeze_encoder: bool = typer.Option(None, "--freeze-encoder/--finetune-encoder",
                                        help="Freeze the encoder and cache its features (default) or fine-tune it."),
    head: str = typer.Option(None, "--head", help="Emission head: bilstm or linear."),
    device: str = DEVICE_OPTION,
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Train the milestone builder on --alfred's train split, selecting on params tag.valid_split.

    Labels come from ALFRED's metadata (see stages/tag/labels.py). Reruns resume from
    OUT/checkpoint.pt; OUT/model.pt is the best epoch. The full ALFRED recipe:
    `mtrack tag train --alfred ../shared/alfred` (see README / the tag report for timings).
    """
    from stages.tag.train import run_train

    p = _params(params_path, {"epochs": epochs, "max_train_sentences": max_train_sentences,
                              "freeze_encoder": freeze_encoder, "head": head, "device": device})
    summary = run_train(p, _root(p, alfred), out, log=console.print)
    best = summary["best"]
    console.print(f"model: {out / 'model.pt'} (epoch {best['epoch']}, {p.valid_split} entity F1 {best['f1']:.2f}); "
                  f"{summary['total_seconds']:.0f} s")


@cli.command("score")
@handle_errors
def score(
    split: str = typer.Option(..., "--split", help="Split to score, e.g. valid_seen."),
    alfred: Path = ALFRED_OPTION,
    model: Path = MODEL_OPTION,
    out: Path = typer.Option(OUT_DIR, "--out", help="Directory for score_<split>.json."),
    device: str = DEVICE_OPTION,
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Entity-level precision / recall / F1 per type (seqeval conventions) and the top confusions."""
    from rich.table import Table

    from stages.tag.stage import run_score

    p = _params(params_path, {"device": device})
    doc = run_score(p, _root(p, alfred), split, model, out)
    cov = doc["coverage"]
    console.print(f"{split}: {doc['all']['sentences']} sentences, label coverage {100 * cov['coverage']:.1f}% "
                  f"(every target aligned: {100 * cov['full_coverage']:.1f}%)")
    for name in ("all", "fully_aligned"):
        t = Table(title=f"{split} entity scores ({name.replace('_', ' ')} sentences)")
        for col in ("type", "precision", "recall", "F1", "support"):
            t.add_column(col, justify="right" if col != "type" else "left")
        sc = doc[name]
        for typ, v in [*sc["per_type"].items(), ("micro", sc["micro"])]:
            t.add_row(typ, f"{v['precision']:.2f}", f"{v['recall']:.2f}", f"{v['f1']:.2f}", str(v["support"]))
        console.print(t)
    t = Table(title="most frequent confusions (all sentences)")
    t.add_column("kind")
    t.add_column("words")
    t.add_column("count", justify="right")
    for c in doc["all"]["confusions"][:10]:
        t.add_row(c["kind"], c["example"], str(c["count"]))
    console.print(t)
    console.print(f"wrote {out / f'score_{split}.json'}")
