"""Both DVC pipelines (the demo's dvc.yaml and pipelines/alfred) parse, share one set of stage
definitions, run only real mtrack commands with options those commands have, and the ALFRED one
makes every run the learned agents' ablation table asks for."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest
import typer
import yaml

from mtrack_cli.main import app

REPO = Path(__file__).resolve().parents[1]
ALFRED = REPO / "pipelines" / "alfred"


@pytest.fixture(scope="module")
def stages() -> dict[str, list]:
    """Every stage DVC resolves in the checkout, by the folder of its dvc.yaml (relative to the checkout)."""
    from dvc.repo import Repo

    with Repo(str(REPO)) as repo:
        out: dict[str, list] = {}
        for s in repo.index.stages:
            out.setdefault(str(Path(s.dvcfile.path).parent.relative_to(REPO)), []).append(s)
        return out


def commands(cmd: str) -> list[list[str]]:
    return [shlex.split(part) for part in cmd.split("&&")]


def parse(argv: list[str]) -> typer.Context:
    """``mtrack ARGS`` parsed as the CLI would (types, choices, unknown options), without running it."""
    assert argv[0] == "mtrack", f"not an mtrack command: {shlex.join(argv)}"
    command = typer.main.get_command(app)
    args, path = argv[1:], ["mtrack"]
    while hasattr(command, "commands") and args and args[0] in command.commands:  # a group: its subcommand
        path.append(args[0])
        command = command.commands[args.pop(0)]
    ctx = command.make_context(" ".join(path), list(args))
    # A group (mtrack detect) keeps what it cannot parse for a subcommand (click 8.5: _protected_args).
    rest = [*getattr(ctx, "_protected_args", []), *ctx.args]
    assert not rest, f"{shlex.join(argv)}: {rest} left over"
    return ctx


def test_one_set_of_stage_definitions():
    assert (ALFRED / "dvc.yaml").is_symlink() and (ALFRED / "dvc.yaml").resolve() == (REPO / "dvc.yaml").resolve()


def test_every_stage_of_both_pipelines_runs_real_mtrack_options(stages):
    assert set(stages) == {".", "pipelines/alfred"}
    for group in stages.values():
        for stage in group:
            for argv in commands(stage.cmd):
                parse(argv)  # an unknown or renamed flag, a bad value for a choice or a number: the CLI's own error


def test_a_renamed_flag_is_caught():
    parse(["mtrack", "evaluate", "--split", "valid_unseen", "--sample", "30"])
    with pytest.raises(Exception, match="No such option: --samples"):
        parse(["mtrack", "evaluate", "--split", "valid_unseen", "--samples", "30"])
    with pytest.raises(typer.BadParameter, match="valid number"):
        parse(["mtrack", "detect", "train", "--time-limit", "soon"])
    with pytest.raises(AssertionError, match="left over"):
        parse(["mtrack", "detect", "--split", "valid_seen", "trian"])


def by_flag(argv: list[str]) -> dict[str, str]:
    return {a: b for a, b in zip(argv, argv[1:], strict=False) if a.startswith("--")}


def test_the_alfred_pipeline_makes_every_ablation_run(stages):
    from stages.report.learned_tables import ABLATION

    names = {s.addressing.split(":", 1)[1] for s in stages["pipelines/alfred"]}
    for part in ("prepare", "render", "tag_train", "tag", "detect_train", "detect", "imitation", "report",
                 "binary@lstm", "binary@vlnbert", *(f"train_agent@{i}" for i in range(4))):
        assert part in names
    assert not any(n.startswith("generate") for n in names)  # real ALFRED: nothing generated
    runs = []
    for stage in stages["pipelines/alfred"]:
        for argv in commands(stage.cmd):
            if argv[1] == "evaluate" and "--checkpoint" in argv:
                runs.append(by_flag(argv))
            if argv[1:3] == ["report", "all"]:
                report = argv
    assert report
    for row in ABLATION:
        for agent in ("lstm", "vlnbert"):
            for split in ("valid_seen", "valid_unseen"):
                model = "model.pt" if row.rl else "model_imitation.pt"
                trainings = ("on", "off") if row.train_tracking is None else ("on" if row.train_tracking else "off",)
                hits = [r for r in runs if r["--split"] == split and r["--agent"] == agent
                        and r["--tracker"] == row.tracker and r["--perception"] == row.perception
                        and any(r["--checkpoint"] == f"data/agents/{agent}-tracking-{t}/{model}" for t in trainings)]
                assert len(hits) == 1, f"{row.name} {agent} {split}: {len(hits)} runs"
    assert len({r["--run"] for r in runs}) == len(runs)  # each in its own folder
    assert all("--sample" not in r and "--limit" not in r for r in runs)  # all episodes


def test_the_demo_pipeline_is_the_demos(stages):
    names = {s.addressing for s in stages["."]}
    assert "generate@generated" in names and "binary@lstm" not in names
    learned = [by_flag(argv) for s in stages["."] for argv in commands(s.cmd)
               if argv[1] == "evaluate" and "--checkpoint" in argv]
    assert len(learned) == 4 and all(r["--sample"] == "30" and r["--perception"] == "oracle" for r in learned)


def flat(d: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


# Where the ALFRED recipe's parameters differ from the demo's (pipelines/alfred/params.yaml's header).
ALFRED_RECIPE = {"tag.root", "tag.epochs", "world.render_every", "world.max_trajectories"}


def test_the_alfred_params_are_the_demos_but_for_its_recipe():
    from stages.agents.learned.params import TrainAgentParams
    from stages.params import load_section

    demo = flat(yaml.safe_load((REPO / "params.yaml").read_text()))
    ours = flat(yaml.safe_load((ALFRED / "params.yaml").read_text()))
    differ = {k for k in demo.keys() | ours.keys() if demo.get(k, ...) != ours.get(k, ...)}
    assert {k for k in differ if not k.startswith("train_agent.")} == ALFRED_RECIPE
    # train_agent: the full CPU recipe (the dataclass defaults), 1,500 imitation trajectories per split.
    p = load_section(TrainAgentParams, "train_agent", ALFRED / "params.yaml")
    want = TrainAgentParams()
    want.imitation.max_trajectories = 1500
    assert p == want
