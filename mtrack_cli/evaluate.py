"""``mtrack evaluate``: run an agent under a tracker mode over a split, with SR / GC / PLW scores."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from mtrack_cli._common import PARAMS_OPTION, console, err_console, handle_errors

cli = typer.Typer()


@cli.command("evaluate")
@handle_errors
def evaluate(
    split: str = typer.Option(..., "--split", help="Split to evaluate, e.g. valid_unseen."),
    agent: str = typer.Option("expert", "--agent",
                              help="Agent: expert or perturbed (scripted; params: agents), or lstm / vlnbert "
                                   "(learned: --checkpoint names the folder `mtrack train-agent` wrote)."),
    tracker: str = typer.Option("none", "--tracker",
                                help="none (whole instruction), binary (one sentence at a time; a head on a learned agent's "
                                     "state says when to move on: <checkpoint>/binary.pt), passive, proactive "
                                     "(builder milestones) or gt (proactive with the plan's milestones)."),
    perception: str = typer.Option("oracle", "--perception",
                                   help="What the checker sees: oracle (renderer ground truth) or detector."),
    alfred: Path = typer.Option(Path("data/generated"), "--alfred",
                                help="ALFRED root to evaluate on (the generated world by default)."),
    milestones: Path = typer.Option(Path("data/tag/milestones.parquet"), "--milestones",
                                    help="The builder's milestones for --split (passive and proactive)."),
    checkpoint: Path = typer.Option(None, "--checkpoint",
                                    help="A learned agent's folder (or its model.pt), for --agent lstm / vlnbert."),
    detector_checkpoint: Path = typer.Option(None, "--detector-checkpoint",
                                             help="Detector checkpoint for --perception detector (params "
                                                  "evaluate.detector_checkpoint)."),
    workers: int = typer.Option(None, "--workers", help="Worker processes (params evaluate.workers)."),
    backend: str = typer.Option("local", "--backend",
                                help="Where the workers run: local (processes on this machine) or ray (Ray actors; "
                                     "needs the extra: pip install -e '.\\[ray]')."),
    address: str = typer.Option(None, "--address",
                                help="--backend ray: the Ray cluster to join (host:port, or auto for the one "
                                     "`ray start` runs here); without it a local Ray instance of --workers CPUs "
                                     "is started and stopped."),
    limit: int = typer.Option(None, "--limit", help="Evaluate only the first K episodes of the split."),
    sample: int = typer.Option(None, "--sample", help="Evaluate K episodes spread evenly over the split."),
    run: str = typer.Option(None, "--run", help="Run name, a plain folder name under --out "
                                                 "(default <split>-<agent>-<tracker>-<perception>)."),
    out: Path = typer.Option(Path("data/evaluate"), "--out", help="Parent directory of the run folder."),
    fresh: bool = typer.Option(False, "--fresh", help="Discard the run folder's earlier results instead of resuming "
                                                      "(only a folder whose run.json is this run's)."),
    restart_changed: bool = typer.Option(False, "--restart-changed",
                                         help="Resume the run folder if it holds this same run; if it holds the "
                                              "same run name with other settings, discard it and start over "
                                              "(what `dvc repro` needs: an interrupted stage resumes, a changed one "
                                              "reruns)."),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Evaluate an agent with M-Track (or without it) and write the run's artifacts.

    Writes <out>/<run>/episodes.parquet (per episode: success, goal conditions, PLW scores, steps, failed actions, subtasks, crashes, injected failures), steps.parquet (per step: action, rank of the candidate taken, rejected candidates, milestone, checker verdict, distances to the current and next subtask's targets) and metrics.json (SR, GC, PLWSR, PLWGC with seeded 95% bootstrap intervals).

    Episodes run in --workers processes (or Ray actors, on this machine or a cluster: --backend ray); an interrupted run resumes where it stopped, whichever backend ran it; an episode that crashes is recorded as crashed and the run goes on; --fresh starts over; --restart-changed starts over only where the folder's settings differ.
    """
    from stages.agents.params import AgentParams
    from stages.artifacts import plain_name
    from stages.backends import make_backend
    from stages.evaluate import EvaluateParams, RunSpec, run_name
    from stages.evaluate import run as run_eval
    from stages.evaluate.runner import detector_fields, validate
    from stages.params import load_section
    from stages.track.modes import reads_state, uses_builder
    from stages.track.params import TrackParams
    from stages.world.params import WorldParams

    validate(agent, tracker, perception)
    if fresh and restart_changed:
        from stages.errors import MtrackError

        raise MtrackError("--fresh and --restart-changed: give one (--fresh always starts over)")
    pool = make_backend(backend, address)
    # The run's folder is <out>/<run>: a name with a separator, '.' or '..' would leave --out.
    if run is not None:
        plain_name(run, "--run")
    else:
        plain_name(split, "--split")
    eparams = load_section(EvaluateParams, "evaluate", params_path,
                           {"workers": workers,
                            "detector_checkpoint": str(detector_checkpoint) if detector_checkpoint else None})
    from stages.agents import LEARNED

    agent_checkpoint, digest = None, ""
    if agent in LEARNED:
        from stages.agents.learned.checkpoint import digest as file_digest
        from stages.agents.learned.checkpoint import model_path
        from stages.errors import MtrackError

        if checkpoint is None:
            raise MtrackError(f"--checkpoint: agent '{agent}' is learned: give the folder `mtrack train-agent` wrote")
        agent_checkpoint = str(checkpoint)
        digest = file_digest(model_path(checkpoint))
    binary_digest = ""
    if reads_state(tracker):  # validate() made sure the agent is learned
        from stages.agents.learned.binary import load_head

        binary_digest = file_digest(load_head(checkpoint, digest).path)
    spec = RunSpec(
        run=run or run_name(split, agent, tracker, perception),
        split=split, agent=agent, tracker=tracker, perception=perception, alfred=str(alfred),
        milestones=str(milestones) if uses_builder(tracker) else None,
        evaluate=eparams,
        track=load_section(TrackParams, "track", params_path),
        agents=load_section(AgentParams, "agents", params_path),
        world=load_section(WorldParams, "world", params_path),
        checkpoint=agent_checkpoint, checkpoint_digest=digest, binary_digest=binary_digest,
        **detector_fields(perception, eparams, params_path),
    )
    out_dir = out / spec.run
    res = run_eval(spec, out_dir, limit=limit, sample=sample, fresh=fresh, restart_changed=restart_changed, backend=pool)
    if res.resumed:
        err_console.print(f"resumed: {res.resumed} episodes were already done")
    m = res.metrics
    table = Table(title=f"mtrack evaluate {spec.run}: {m['n']} episodes ({m['crashed']} crashed)")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column(f"{int(eparams.confidence * 100)}% interval", justify="right")
    for k in ("SR", "GC", "PLWSR", "PLWGC"):
        table.add_row(k, f"{100 * m[k]['value']:.2f}", f"[{100 * m[k]['lo']:.2f}, {100 * m[k]['hi']:.2f}]")
    console.print(table)
    if m.get("trajectory_unread"):
        err_console.print(f"{m['trajectory_unread']} crashed episodes could not read their trajectory: {m['note']}",
                          style="yellow", highlight=False)
    console.print(f"wrote {out_dir}/episodes.parquet, steps.parquet, metrics.json")
