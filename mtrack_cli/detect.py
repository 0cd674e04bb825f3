"""``mtrack detect``: train the Mask R-CNN + reachability detector, run it on frames, score it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from mtrack_cli._common import PARAMS_OPTION, console, err_console, handle_errors

RENDER_ROOT = Path("data/world/render")
MODEL_DIR = Path("data/detect/model")
CHECKPOINT = MODEL_DIR / "checkpoint.pt"
DETECTIONS = Path("data/detect/detections.parquet")

FRAMES_HELP = "Directory holding the <split>/shard_*.npz frames of `mtrack world render`."
CKPT_HELP = "Detector checkpoint written by `mtrack detect train`."

cli = typer.Typer(
    name="detect",
    help=(
        "Object detection: Mask R-CNN with a reachability head, trained from scratch on rendered frames.\n\n"
        "`mtrack detect --split S` writes the detections of split S's frames to "
        "data/detect/detections.parquet; `train` and `score` are the subcommands below."
    ),
    no_args_is_help=False,
)


def _params(params_path: Path, overrides: dict[str, Any]):
    from stages.detect.params import DetectParams
    from stages.params import load_section

    return load_section(DetectParams, "detect", params_path, overrides)


def _frames(root: Path, split: str, max_frames: int = 0):
    from stages.detect.data import EvenSubset
    from stages.detect.shards import ShardFrames
    from stages.errors import MtrackError

    if max_frames < 0:
        raise MtrackError(f"--max-frames: must be 0 (all) or more, got {max_frames}")
    frames = ShardFrames(root / split)
    return EvenSubset(frames, max_frames) if max_frames > 0 else frames


MAX_FRAMES_HELP = "Use at most N frames, evenly spaced over the split (0 = all)."


@cli.callback(invoke_without_command=True)
@handle_errors(omp_wait_policy=None)  # inference in one process runs faster with libgomp's default (docs/history.md)
def detect(
    ctx: typer.Context,
    split: str = typer.Option(None, "--split", help="Split whose rendered frames to run the detector on."),
    frames: Path = typer.Option(RENDER_ROOT, "--frames", help=FRAMES_HELP),
    checkpoint: Path = typer.Option(CHECKPOINT, "--checkpoint", help=CKPT_HELP),
    out: Path = typer.Option(DETECTIONS, "--out", help="Where to write the detections (Parquet, detect.detections/v1)."),
    features: bool = typer.Option(None, "--features/--no-features", help="Also write each detection's RoI feature vector."),
    score_thresh: float = typer.Option(None, "--score-thresh", help="Keep detections scoring at least this."),
    threads: int = typer.Option(None, "--threads", help="Torch CPU threads (default: params detect.train.num_threads)."),
    max_frames: int = typer.Option(0, "--max-frames", help=MAX_FRAMES_HELP),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Run the detector on a split's frames: one row per detection (frame key, class, score, box,
    mask as COCO RLE, reachable probability, optional feature)."""
    if ctx.invoked_subcommand is not None:
        return
    if split is None:
        console.print(ctx.get_help())
        raise typer.Exit(0)
    from stages.detect import stage

    p = _params(params_path, {"features": features, "score_thresh": score_thresh, "train.num_threads": threads})
    path = stage.detect(p, checkpoint, _frames(frames, split, max_frames), out, source_name=str(frames / split))
    import pyarrow.parquet as pq

    n = pq.read_metadata(path).num_rows
    console.print(f"wrote {n} detections of split {split} to {path}")


@cli.command()
@handle_errors(omp_wait_policy=None)
def train(
    split: str = typer.Option("train", "--split", help="Split whose rendered frames to train on."),
    frames: Path = typer.Option(RENDER_ROOT, "--frames", help=FRAMES_HELP),
    out: Path = typer.Option(MODEL_DIR, "--out", help="Checkpoint directory (checkpoint.pt is written there)."),
    fresh: bool = typer.Option(False, "--fresh", help="Start over instead of resuming the checkpoint in --out."),
    steps: int = typer.Option(None, "--steps", help="Optimizer steps in all (params detect.train.steps)."),
    time_limit: float = typer.Option(
        None, "--time-limit", help="Minutes of training in all, resumed runs included (0 = none)."
    ),
    backbone: str = typer.Option(None, "--backbone", help="small_resnet (CPU default), resnet18, resnet50 (paper), mobilenet_v3."),
    threads: int = typer.Option(None, "--threads", help="Torch CPU threads."),
    device: str = typer.Option(None, "--device", help="Torch device (params detect.device, default cpu)."),
    precision: str = typer.Option(
        None, "--precision", help="auto (bfloat16 where the CPU has AVX-512 BF16 or AMX, else float32), bfloat16 (the backbone under autocast) or float32."
    ),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Train the detector from scratch on rendered frames; resumes from --out unless --fresh.

    Checkpoints (model, optimizer, step, resolved params, class list) are saved every detect.train.checkpoint_every steps, so an interrupted run continues where it stopped.
    """
    from stages.detect import stage

    p = _params(
        params_path,
        {
            "train.steps": steps,
            "train.time_limit_min": time_limit,
            "model.backbone": backbone,
            "train.num_threads": threads,
            "device": device,
            "train.precision": precision,
        },
    )
    source = _frames(frames, split)
    console.print(f"training on {len(source)} frames of {frames / split} ({p.model.backbone}, {p.train.steps} steps, "
                  f"{p.train.precision})")
    path = stage.train(p, source, out, resume=not fresh, log=err_console.print, source_name=str(frames / split))
    console.print(f"checkpoint: {path}")


@cli.command()
@handle_errors(omp_wait_policy=None)
def score(
    split: str = typer.Option(..., "--split", help="Split whose rendered frames to score on (e.g. valid_unseen)."),
    frames: Path = typer.Option(RENDER_ROOT, "--frames", help=FRAMES_HELP),
    checkpoint: Path = typer.Option(CHECKPOINT, "--checkpoint", help=CKPT_HELP),
    out: Path = typer.Option(None, "--out", help="Score JSON (default data/detect/score_<split>.json)."),
    max_frames: int = typer.Option(0, "--max-frames", help=MAX_FRAMES_HELP),
    threads: int = typer.Option(None, "--threads", help="Torch CPU threads."),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Box and mask AP@0.5 and mAP@0.5:0.95 (pycocotools), reachability accuracy and F1, per class."""
    from rich.table import Table

    from stages.artifacts import plain_name
    from stages.detect import stage

    p = _params(params_path, {"train.num_threads": threads})
    out = out or Path(f"data/detect/score_{plain_name(split, '--split')}.json")
    s = stage.score(p, checkpoint, _frames(frames, split, max_frames), out, source_name=str(frames / split))
    table = Table(title=f"detect score: {split} ({s['frames']} frames, {s['objects']} objects)")
    for col in ("class", "objects", "box AP50", "box mAP", "mask AP50", "mask mAP", "reach acc", "reach F1"):
        table.add_column(col, justify="left" if col == "class" else "right")

    def row(name: str, n: int, d: dict) -> list[str]:
        r = d["reachable"]
        return [name, str(n)] + [f"{d[k]:.3f}" for k in ("box_ap50", "box_map", "mask_ap50", "mask_map")] + [
            f"{r['accuracy']:.3f}", f"{r['f1']:.3f}"
        ]

    for name, d in sorted(s["per_class"].items()):
        table.add_row(*row(name, d["n_truth"], d))
    table.add_row(*row("ALL", s["objects"], s), style="bold")
    console.print(table)
    r = s.get("reachable_on_truth")
    if r:
        console.print(f"reachability on the {r['n']} ground-truth boxes: accuracy {r['accuracy']:.3f}, F1 {r['f1']:.3f}")
    console.print(f"wrote {out}")
