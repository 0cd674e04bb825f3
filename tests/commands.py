"""Every mtrack command with the arguments it needs to get as far as reading its inputs, and what a
user error looks like from the outside (:func:`one_error_line`).

``{placeholders}`` stand for paths a test fills in (``{out}``: a fresh output path); the tests that
run every command (bad --params, random bytes in every input) share this one list.
"""

from __future__ import annotations

import string

COMMANDS: dict[str, list[str]] = {
    "prepare": ["prepare", "--alfred", "{world}", "--out", "{out}"],
    "prepare --generate": ["prepare", "--generate", "--n-train", "1", "--n-valid", "1", "--out", "{out}"],
    "evaluate": ["evaluate", "--split", "valid_unseen", "--alfred", "{world}", "--out", "{out}", "--workers", "1",
                 "--limit", "1", "--tracker", "passive", "--milestones", "{milestones}"],
    "evaluate --perception detector": ["evaluate", "--split", "valid_unseen", "--alfred", "{world}", "--out", "{out}",
                                       "--workers", "1", "--limit", "1", "--tracker", "gt", "--perception", "detector",
                                       "--detector-checkpoint", "{checkpoint}"],
    "evaluate --agent lstm": ["evaluate", "--split", "valid_unseen", "--alfred", "{world}", "--out", "{out}",
                              "--workers", "1", "--limit", "1", "--agent", "lstm", "--checkpoint", "{agent}"],
    "train-agent": ["train-agent", "--agent", "lstm", "--alfred", "{world}", "--out", "{out}/agent",
                    "--data", "{out}/imitation", "--max-trajectories", "2", "--epochs", "1", "--updates", "0"],
    "train-agent --binary": ["train-agent", "--agent", "lstm", "--binary", "--alfred", "{world}", "--out", "{agent}",
                             "--data", "{out}/imitation"],
    "world replay": ["world", "replay", "--alfred", "{world}", "--split", "valid_unseen", "--out", "{out}"],
    "world render": ["world", "render", "--alfred", "{world}", "--split", "valid_unseen", "--out", "{out}"],
    "world show": ["world", "show", "{task}", "--alfred", "{world}", "--out", "{out}/strip.png"],
    "world calibrate": ["world", "calibrate", "--alfred", "{world}", "--out", "{out}/fitted.py"],
    "tag": ["tag", "--split", "valid_unseen", "--root", "{world}", "--model", "{model}", "--out", "{out}"],
    "tag train": ["tag", "train", "--root", "{world}", "--out", "{out}"],
    "tag score": ["tag", "score", "--split", "valid_unseen", "--root", "{world}", "--model", "{model}",
                  "--out", "{out}"],
    "detect": ["detect", "--split", "valid_unseen", "--frames", "{frames}", "--checkpoint", "{checkpoint}",
               "--out", "{out}/detections.parquet"],
    "detect train": ["detect", "train", "--split", "train", "--frames", "{frames}", "--out", "{out}"],
    "detect score": ["detect", "score", "--split", "valid_unseen", "--frames", "{frames}",
                     "--checkpoint", "{checkpoint}", "--out", "{out}/score.json"],
    "report results": ["report", "results", "--evaluate-dir", "{runs}", "--out", "{out}"],
    "report errors": ["report", "errors", "--evaluate-dir", "{runs}", "--plan", "{plan}", "--out", "{out}"],
    "report 2x2": ["report", "2x2", "--evaluate-dir", "{runs}", "--out", "{out}"],
    "report ablation": ["report", "ablation", "--evaluate-dir", "{runs}", "--out", "{out}"],
    "report tasks": ["report", "tasks", "--evaluate-dir", "{runs}", "--out", "{out}"],
    "report builder": ["report", "builder", "{score}", "--out", "{out}"],
    "report all": ["report", "all", "--evaluate-dir", "{runs}", "--tag-dir", "{out}", "--plan", "none",
                   "--out", "{out}"],
    "report episode": ["report", "episode", "{run}", "{task}", "--evaluate-dir", "{runs}", "--plan", "none",
                       "--out", "{out}"],
    "report html": ["report", "html", "--evaluate-dir", "{runs}", "--tag-dir", "{out}", "--plan", "none",
                    "--videos", "none", "--out", "{out}"],
}


def argv(command: str | list[str], **paths) -> list[str]:
    """A command's arguments (a name in COMMANDS, or the list itself) with ``{placeholders}`` filled
    from ``paths`` (missing ones: 'absent')."""
    args = COMMANDS[command] if isinstance(command, str) else command
    fields = {f for a in args for _, f, _, _ in string.Formatter().parse(a) if f}
    values = {f: str(paths.get(f, "absent")) for f in fields}
    return [a.format(**values) for a in args]


def one_error_line(res) -> str:
    """A CliRunner result that failed the mtrack way: exit 2, one ``error:`` line on stderr, no traceback."""
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in res.output, res.output
    return lines[0]
