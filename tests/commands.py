"""Every mtrack command with the arguments it needs to get as far as reading its inputs; ``{out}``
stands for a fresh output path under the test's folder (for the tests that run every command)."""

from __future__ import annotations

COMMANDS: dict[str, list[str]] = {
    "prepare": ["prepare", "--alfred", "{alfred}", "--out", "{out}"],
    "prepare --generate": ["prepare", "--generate", "--n-train", "1", "--n-valid", "1", "--out", "{out}"],
    "evaluate": ["evaluate", "--split", "valid_unseen", "--alfred", "{alfred}", "--out", "{out}", "--workers", "1"],
    "world replay": ["world", "replay", "--alfred", "{alfred}", "--split", "valid_unseen", "--out", "{out}"],
    "world render": ["world", "render", "--alfred", "{alfred}", "--split", "valid_unseen", "--out", "{out}"],
    "world show": ["world", "show", "x/y", "--alfred", "{alfred}", "--out", "{out}/x.png"],
    "world calibrate": ["world", "calibrate", "--alfred", "{alfred}", "--out", "{out}/fitted.py"],
    "tag": ["tag", "--split", "valid_unseen", "--root", "{alfred}", "--model", "{model}", "--out", "{out}"],
    "tag train": ["tag", "train", "--root", "{alfred}", "--out", "{out}"],
    "tag score": ["tag", "score", "--split", "valid_unseen", "--root", "{alfred}", "--model", "{model}",
                  "--out", "{out}"],
    "detect": ["detect", "--split", "valid_unseen", "--frames", "{frames}", "--checkpoint", "{checkpoint}",
               "--out", "{out}/d.parquet"],
    "detect train": ["detect", "train", "--split", "valid_unseen", "--frames", "{frames}", "--out", "{out}"],
    "detect score": ["detect", "score", "--split", "valid_unseen", "--frames", "{frames}",
                     "--checkpoint", "{checkpoint}", "--out", "{out}/s.json"],
    "report results": ["report", "results", "--evaluate-dir", "{runs}", "--out", "{out}"],
    "report errors": ["report", "errors", "--evaluate-dir", "{runs}", "--plan", "none", "--out", "{out}"],
    "report ablation": ["report", "ablation", "--evaluate-dir", "{runs}", "--out", "{out}"],
    "report tasks": ["report", "tasks", "--evaluate-dir", "{runs}", "--out", "{out}"],
    "report builder": ["report", "builder", "{score}", "--out", "{out}"],
    "report all": ["report", "all", "--evaluate-dir", "{runs}", "--tag-dir", "{out}/none", "--plan", "none",
                   "--out", "{out}"],
}


def argv(name: str, **paths) -> list[str]:
    """The command's arguments with ``{placeholders}`` filled from ``paths`` (missing ones: 'absent')."""
    import string

    fields = {f for a in COMMANDS[name] for _, f, _, _ in string.Formatter().parse(a) if f}
    values = {f: str(paths.get(f, "absent")) for f in fields}
    return [a.format(**values) for a in COMMANDS[name]]
