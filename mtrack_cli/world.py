"""``mtrack world``: replay expert demonstrations, render detector frames, show a trajectory."""

from __future__ import annotations

from pathlib import Path

import typer

from mtrack_cli._common import PARAMS_OPTION, console, handle_errors

cli = typer.Typer(name="world", help="The household simulator: expert replay, frames for the detector, strips to look at.",
                  no_args_is_help=True)


def _params(params_path: Path, **overrides):
    from stages.params import load_section
    from stages.world.params import WorldParams

    return load_section(WorldParams, "world", params_path, overrides)


@cli.command("replay")
@handle_errors
def replay(
    alfred: Path = typer.Option(Path("data/generated"), "--alfred", help="ALFRED root (json_2.1.0/, layouts/, splits/)."),
    split: str = typer.Option("valid_seen", "--split", help="Split to replay: train, valid_seen or valid_unseen."),
    out: Path = typer.Option(Path("data/world"), "--out", help="Where replay_<split>.parquet/.json go."),
    limit: int = typer.Option(0, "--limit", help="Replay only the first N trajectories (0 = all)."),
    max_trajectories: int = typer.Option(None, "--max-trajectories", help="Subsample N trajectories (seeded)."),
    workers: int = typer.Option(None, "--workers", help="Processes (results do not depend on it)."),
    leave_one_out: bool = typer.Option(
        False, "--leave-one-out",
        help="Build each scene without the replayed expert's own lines of sight (the other trajectories' "
             "only): how the reconstruction holds for a trajectory it has not seen. Writes "
             "replay_<split>_leave_one_out.parquet/.json.",
    ),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Replay every expert trajectory of a split through the mask->instance resolution and
    write data/world/replay_<split>.parquet (task, success, first failing step, reason) and a
    summary JSON. An interrupted run resumes."""
    from stages.world.stage import run_replay

    p = _params(params_path, max_trajectories=max_trajectories, replay_workers=workers,
                replay_own_sight_lines=False if leave_one_out else None)
    path, summary = run_replay(p, alfred, split, out, limit=limit)
    console.print(f"{split}: {summary['successes']}/{summary['n']} expert replays succeed "
                  f"({100 * summary['success_rate']:.2f}%) -> {path}")
    for f in summary["top_failures"][:5]:
        console.print(f"  {f['count']:5d}  {f['reason']}", highlight=False)


@cli.command("calibrate")
@handle_errors
def calibrate(
    alfred: Path = typer.Option(..., "--alfred", help="ALFRED root; only its train trajectories are read."),
    out: Path = typer.Option(Path("stages/world/fitted_extents.py"), "--out",
                             help="The generated constants module (committed)."),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Fit the type table's box extents and anchors to ALFRED's train bboxes (the target's 2-D
    box as AI2-THOR rendered it from the expert's pose) and write them as a constants module."""
    from stages.world.calibrate import run

    path, fits = run(_params(params_path), alfred, out)
    console.print(f"{len(fits)} types fitted -> {path}")
    for f in fits:
        console.print(f"  {f.object_type:18s} n={f.n:5d}  {f.err_table:6.2f} -> {f.err_fit:5.2f} px  "
                      f"{f.extent} {f.anchor}", highlight=False)


@cli.command("render")
@handle_errors
def render(
    alfred: Path = typer.Option(Path("data/generated"), "--alfred", help="ALFRED root."),
    split: str = typer.Option("train", "--split", help="Split whose expert trajectories to render."),
    out: Path = typer.Option(Path("data/world/render"), "--out", help="Shards go to OUT/<split>/."),
    every: int = typer.Option(None, "--every", help="Keep every n-th step (interaction views always)."),
    max_trajectories: int = typer.Option(None, "--max-trajectories", help="Render N trajectories (seeded; 0 = all)."),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Render frames along expert trajectories with ground-truth instances (type, box, mask,
    reachable within 1.5 m) as shard_NNNNN.npz plus index.parquet: the detector's training data."""
    from stages.world.stage import run_render

    p = _params(params_path, render_every=every, max_trajectories=max_trajectories)
    path = run_render(p, alfred, split, out)
    import pandas as pd

    idx = pd.read_parquet(path, columns=["key"])
    console.print(f"{split}: {idx['key'].nunique()} frames with objects, {len(idx)} instances -> {path.parent}")


@cli.command("show")
@handle_errors
def show(
    task: str = typer.Argument(..., help="Trajectory: '<task dir>/<trial>' or a task dir (first trial)."),
    alfred: Path = typer.Option(Path("data/generated"), "--alfred", help="ALFRED root."),
    out: Path = typer.Option(None, "--out", help="PNG path (default data/world/show/<task dir>.png)."),
    frames: int = typer.Option(None, "--frames", help="Frames in the strip."),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Write a PNG strip of a trajectory: RGB with the segmentation overlaid, at its
    interaction steps and evenly spaced navigation steps."""
    from stages.world.stage import show as show_strip

    p = _params(params_path)
    path = out or Path("data/world/show") / f"{task.split('/')[0]}.png"
    console.print(f"wrote {show_strip(p, alfred, task, path, frames)}")
