"""The learned agents' lines of `make demo`: each trained agent's training figures and its
evaluations (SR, GC and their 95% intervals), read from the artifacts that hold them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _cell(m: dict, k: str) -> str:
    return f"{100 * m[k]['value']:.1f} [{100 * m[k]['lo']:.1f}, {100 * m[k]['hi']:.1f}]"


def table(evaluate_dir: Path) -> Table:
    """One row per learned-agent run folder under ``evaluate_dir``, with its agent's training figures
    (from the checkpoint folder the run names)."""
    t = Table(title="learned agents (this world, not ALFRED's leaderboard)")
    for col in ("run", "trained with tracking", "epochs / A2C updates", "train s", "episodes", "SR [95%]", "GC [95%]"):
        t.add_column(col)
    for run in sorted(p for p in evaluate_dir.iterdir() if (p / "run.json").exists()):
        spec = _read(run / "run.json") or {}
        m = _read(run / "metrics.json")
        checkpoint = spec.get("spec", {}).get("checkpoint")
        if m is None or not checkpoint:
            continue
        folder = Path(checkpoint)
        folder = folder if folder.is_dir() else folder.parent
        tm = _read(folder / "metrics.json") or {}
        t.add_row(run.name, "on" if tm.get("tracking") else "off", f"{tm.get('epochs', '?')} / {tm.get('updates', '?')}",
                  f"{tm.get('imitation_s', 0) + tm.get('a2c_s', 0):.0f}", str(m["n"]), _cell(m, "SR"), _cell(m, "GC"))
    return t


def main(argv: list[str]) -> int:
    evaluate_dir = Path(argv[0] if argv else "data/evaluate")
    if not evaluate_dir.is_dir():
        print(f"error: {evaluate_dir}: no evaluation runs", file=sys.stderr)
        return 2
    Console().print(table(evaluate_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
