"""``mtrack train-agent``: train LSTM-L or VLN-BERT-L by imitation, then A2C, with or without M-Track."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from mtrack_cli._common import PARAMS_OPTION, console, handle_errors

cli = typer.Typer()


@cli.command("train-agent")
@handle_errors
def train_agent(
    agent: str = typer.Option(..., "--agent", help="lstm (LSTM-L) or vlnbert (VLN-BERT-L)."),
    tracking: str = typer.Option("off", "--tracking",
                                 help="on: feed the current segment (imitation: the plan's subgoal boundaries; A2C: "
                                      "the tracker decides); off: the whole instruction in both phases."),
    alfred: Path = typer.Option(Path("data/generated"), "--alfred", help="ALFRED root (real or generated)."),
    out: Path = typer.Option(None, "--out", help="Agent folder (default data/agents/<agent>-tracking-<on|off>)."),
    data: Path = typer.Option(Path("data/agents/imitation"), "--data",
                              help="Imitation data folder (built once per split if missing; shared by every agent)."),
    milestones: Path = typer.Option(None, "--milestones",
                                    help="The builder's milestones of the train split (tracking on: segments are its "
                                         "merged steps, and train_agent.a2c.milestones: builder uses them)."),
    epochs: int = typer.Option(None, "--epochs", min=0, help="Imitation epochs (params train_agent.bc.epochs)."),
    updates: int = typer.Option(None, "--updates", min=0, help="A2C updates; 0 = imitation only (params train_agent.a2c.updates)."),
    max_trajectories: int = typer.Option(None, "--max-trajectories", min=0,
                                         help="Imitation data: trajectories per split, 0 = all (params train_agent.imitation)."),
    fresh: bool = typer.Option(False, "--fresh", help="Discard the folder's training state instead of resuming."),
    restart_changed: bool = typer.Option(False, "--restart-changed",
                                         help="Resume the folder's training if it was started with this call's "
                                              "agent, tracking and params; otherwise discard it and start over "
                                              "(what `dvc repro` needs)."),
    data_only: bool = typer.Option(False, "--data-only",
                                   help="Only build (or check) the imitation data of train and valid_seen, then stop."),
    binary: bool = typer.Option(False, "--binary",
                                help="Train only the binary-classifier baseline's head of the agent already in OUT "
                                     "(params train_agent.binary): OUT/binary.pt, for `mtrack evaluate --tracker binary`."),
    params_path: Path = PARAMS_OPTION,
) -> None:
    """Train a learned agent in the world and write OUT/model.pt (selected on valid_seen).

    Phase 1, imitation: behaviour cloning with teacher forcing along the experts' trajectories replayed in the world (action and object-selection cross-entropy), one epoch per pass, each epoch scored on a fixed valid_seen sample (SR) for model selection and early stopping. Phase 2, A2C in the world with the paper's rewards and the imitation loss mixed in. OUT holds model.pt (what `mtrack evaluate --agent A --checkpoint OUT` loads), model_imitation.pt (the imitation phase's best), checkpoint.pt (an interrupted run resumes from it), curves.csv / curves.png and metrics.json.
    """
    from stages.agents.learned.params import KINDS, TrainAgentParams
    from stages.agents.learned.train import Job, run
    from stages.errors import MtrackError
    from stages.params import load_section
    from stages.track.params import TrackParams
    from stages.world.params import WorldParams

    if agent not in KINDS:
        raise MtrackError(f"--agent: unknown learned agent '{agent}' (known: {', '.join(KINDS)})")
    if fresh and restart_changed:
        raise MtrackError("--fresh and --restart-changed: give one (--fresh always starts over)")
    if tracking not in ("on", "off"):
        raise MtrackError(f"--tracking: expected on or off, got '{tracking}'")
    p = load_section(TrainAgentParams, "train_agent", params_path,
                     {"bc.epochs": epochs, "a2c.updates": updates, "imitation.max_trajectories": max_trajectories})
    out = out or Path("data/agents") / f"{agent}-tracking-{tracking}"
    job = Job(agent, tracking == "on", str(alfred), out, data, str(milestones) if milestones else None)
    world = load_section(WorldParams, "world", params_path)
    if binary:
        from stages.agents.learned.binary import train_head

        b = train_head(out, str(alfred), data, p, world, load_section(TrackParams, "track", params_path).binary_threshold,
                       kind=agent, log=lambda s: console.print(s, markup=False, highlight=False))
        sel = b["curve"][b["selected_epoch"] - 1]
        console.print(f"binary head: {b['train_steps']} train steps ({100 * b['train_positives']:.1f}% last of their "
                      f"sentence), epoch {b['selected_epoch']} selected; valid_seen F1 "
                      f"{sel.get('valid_f1', float('nan')):.3f} at threshold {b['threshold']}", markup=False)
        console.print(f"wrote {out}/binary.pt, binary_metrics.json", markup=False)
        return
    if data_only:
        from stages.agents.learned.train import ensure_data

        for split, folder in ensure_data(job, p, world, log=lambda s: console.print(s, markup=False)).items():
            console.print(f"{split}: {folder}", markup=False, highlight=False)
        return
    m = run(job, p, world, load_section(TrackParams, "track", params_path),
            fresh=fresh, log=lambda s: console.print(s, markup=False, highlight=False), restart_changed=restart_changed)
    table = Table(title=f"mtrack train-agent {agent} (tracking {tracking})")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for k in ("epochs", "updates", "valid_seen_sr_imitation", "valid_seen_sr_selected", "train_items", "train_steps",
              "imitation_data_s", "imitation_s", "a2c_s"):
        v = m[k]
        table.add_row(k, f"{100 * v:.1f}%" if k.startswith("valid_seen_sr") else str(v))
    console.print(table)
    console.print(f"wrote {out}/model.pt, model_imitation.pt, checkpoint.pt, curves.csv, curves.png, metrics.json",
                  markup=False)
