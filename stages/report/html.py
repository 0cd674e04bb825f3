"""`mtrack report html`: one static page, data/report/index.html, with every table of `mtrack report
all` and its plot, and each run's episodes (success, task type, first fatal error) linking to an
episode page (the replayed animation where one was rendered, and the step-by-step table).

Everything is local files and a few lines of vanilla JavaScript: filters by run, task type and
error kind, which the URL's hash also sets (``index.html#run=...&type=...&error=...``).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from stages.artifacts import atomic_path, read_table
from stages.errors import MtrackError
from stages.evaluate.schemas import STEPS
from stages.report.episode import episode_slug, fatal_text, render_episode
from stages.report.fatal import CRASHED, NO_ERROR, FatalError
from stages.report.inputs import Run, object_type
from stages.report.params import ReportParams
from stages.report.render import cells, write_png
from stages.report.replay import load_episode
from stages.report.stage import all_tables, classify_runs, load_runs
from stages.report.tables import Table

VIDEO_CHOICES = ("demo", "all", "none")
DEMO_SUCCESSES = 3  # the demo animates the first success of this many runs, and one episode of each error kind

CSS = """
body{font-family:system-ui,sans-serif;margin:24px;color:#222;max-width:1250px}
h1{margin-bottom:4px} h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:36px}
table{border-collapse:collapse;margin:8px 0;font-size:13px} th,td{border:1px solid #ddd;padding:3px 7px}
th{background:#f0f0f0;text-align:left} td.num{text-align:right} tr.fail td{background:#fff1f1}
tr.ok td{background:#f1fff4} tr.fatal td{background:#ffd9d9;font-weight:bold}
.notes{color:#555;font-size:12px} img.plot{max-width:100%;border:1px solid #eee}
#filters{position:sticky;top:0;background:#fff;padding:8px 0;border-bottom:1px solid #ccc;z-index:1}
#filters label{margin-right:14px} .small{color:#777;font-size:12px} section[hidden],tr[hidden]{display:none}
"""

FILTER_JS = """
const keys = ["run", "type", "error"];
function current() {
  const f = {};
  for (const k of keys) f[k] = document.getElementById("f-" + k).value;
  return f;
}
function apply() {
  const f = current();
  let shown = 0;
  for (const tr of document.querySelectorAll("tr[data-run]")) {
    const ok = keys.every(k => !f[k] || tr.dataset[k] === f[k]);
    tr.hidden = !ok;
    if (ok) shown++;
  }
  for (const s of document.querySelectorAll("section.run")) {
    s.hidden = (f.run && s.dataset.run !== f.run) || !s.querySelector("tr[data-run]:not([hidden])");
  }
  document.getElementById("shown").textContent = shown;
  const h = new URLSearchParams();
  for (const k of keys) if (f[k]) h.set(k, f[k]);
  const text = h.toString();
  if (location.hash.slice(1) !== text) history.replaceState(null, "", text ? "#" + text : location.pathname);
}
function fromHash() {
  const h = new URLSearchParams(location.hash.slice(1));
  for (const k of keys) {
    const sel = document.getElementById("f-" + k);
    const v = h.get(k) || "";
    sel.value = [...sel.options].some(o => o.value === v) ? v : "";
  }
  apply();
}
for (const k of keys) document.getElementById("f-" + k).addEventListener("change", apply);
window.addEventListener("hashchange", fromHash);
fromHash();
"""


@dataclass
class EpisodeEntry:
    """One episode as the page lists it."""

    run: str
    row: dict
    fatal: FatalError
    page: str  # relative to the report folder
    video: str | None = None  # relative to the report folder

    @property
    def error_key(self) -> str:
        """The filter's error kind: 'success', 'crashed', or '<failure>/<next>'."""
        if self.fatal.failure == NO_ERROR:
            return "success"
        if self.fatal.failure == CRASHED:
            return "crashed"
        return f"{self.fatal.failure}/{self.fatal.next}" if self.fatal.next else self.fatal.failure

    @property
    def error_label(self) -> str:
        if self.fatal.failure == NO_ERROR:
            return "success"
        if self.fatal.failure == CRASHED:
            return "crashed"
        return fatal_text(self.fatal)


def _esc(x: object) -> str:
    return html.escape(str(x), quote=True)


def table_html(table: Table, decimals: int, plot: str | None) -> str:
    head, body = cells(table, decimals)
    cols = [c for c in table.data.columns if not c.endswith(("_lo", "_hi")) and c not in table.hidden]
    num = [c not in table.labels for c in cols]
    out = [f'<h2 id="table-{_esc(table.name)}">{_esc(table.title)}</h2>', f'<table class="report" data-table="{_esc(table.name)}">',
           "<tr>" + "".join(f"<th>{_esc(h)}</th>" for h in head) + "</tr>"]
    for row in body:
        out.append("<tr>" + "".join(f'<td{" class=num" if n else ""}>{_esc(v)}</td>'
                                    for v, n in zip(row, num, strict=True)) + "</tr>")
    out.append("</table>")
    if table.notes:
        out.append('<ul class="notes">' + "".join(f"<li>{_esc(n)}</li>" for n in table.notes) + "</ul>")
    if plot:
        out.append(f'<img class="plot" src="{_esc(plot)}" alt="{_esc(table.title)}">')
    return "\n".join(out)


def _fatal_of(df: pd.DataFrame) -> dict[tuple[str, int], FatalError]:
    return {(str(r.task), int(r.repeat_idx)): FatalError(r.failure, r.next, int(r.subtask), int(r.t_fail), int(r.t_next))
            for r in df.itertuples(index=False)}


def pick_videos(entries: Sequence[EpisodeEntry], how: str) -> list[EpisodeEntry]:
    """Which episodes get an animation: all, none, or the demo's few: the first success of the first
    DEMO_SUCCESSES runs that have one, and the first episode of each error kind (over all runs, in
    the page's order)."""
    if how == "all":
        return [e for e in entries if e.fatal.failure != CRASHED]
    if how == "none":
        return []
    out, kinds, succeeded = [], set(), set()
    for e in entries:
        key = e.error_key
        if key == "crashed":
            continue
        if key == "success":
            if e.run not in succeeded and len(succeeded) < DEMO_SUCCESSES:
                succeeded.add(e.run)
                out.append(e)
        elif key not in kinds:
            kinds.add(key)
            out.append(e)
    return out


def episode_page(entry: EpisodeEntry, steps: pd.DataFrame) -> str:
    """The episode's page: its animation (or how to make one) and every step's row."""
    r, fe = entry.row, entry.fatal
    back = "../../index.html"
    title = f"{r['task']} repeat {r['repeat_idx']}"
    parts = [f"<!doctype html><html><head><meta charset=utf-8><title>{_esc(title)}</title><style>{CSS}</style></head><body>",
             f'<p><a href="{back}#run={_esc(entry.run)}">&larr; all episodes</a></p>',
             f"<h1>{_esc(title)}</h1>",
             f"<p>run <b>{_esc(entry.run)}</b> &middot; {_esc(r['task_type'])} &middot; "
             f"<b>{'success' if r['success'] else 'failed'}</b> &middot; {int(r['steps'])} steps "
             f"({len(steps)} actions recorded: Stop is not a step) &middot; "
             f"goal conditions {int(r['gc_met'])}/{int(r['gc_total'])} &middot; first fatal error: "
             f"<b>{_esc(entry.error_label)}</b>"
             + (f" (t={fe.t_fail}, subtask {fe.subtask + 1})" if fe.t_fail >= 0 else "") + "</p>"]
    if entry.video:
        name = Path(entry.video).name
        sheet = Path(entry.video).stem + "_sheet.png"
        if name.endswith(".mp4"):
            parts.append(f'<video class="episode-video" src="{_esc(name)}" controls loop width="920"></video>')
        else:
            parts.append(f'<img class="episode-video" src="{_esc(name)}" alt="the replayed episode" width="920">')
        parts.append(f'<p><a href="{_esc(sheet)}">contact sheet</a> (chosen steps at a glance)</p>')
    else:
        parts.append(f"<p class=small>No animation rendered for this episode: <code>mtrack report episode {_esc(entry.run)} "
                     f"{_esc(r['task'])} --repeat {int(r['repeat_idx'])}</code> makes one.</p>")
    cols = ("t", "subtask", "action", "object", "success", "error", "rank", "rejected", "milestone", "checklist",
            "verdict", "fed sentences")
    parts.append('<table class="steps"><tr>' + "".join(f"<th>{c}</th>" for c in cols) + "</tr>")
    for s in steps.to_dict("records"):
        t = int(s["t"])
        cls = "fatal" if t == fe.t_fail and fe.t_fail >= 0 else ("" if s["success"] else "fail")
        obj = s["object_id"] if isinstance(s["object_id"], str) and s["object_id"] else ""
        fed = [int(i) + 1 for i in (s.get("fed") if s.get("fed") is not None else [])]
        checklist = "".join("x" if c else "." for c in (s.get("checklist") if s.get("checklist") is not None else []))
        values = (t, int(s["subtask"]) + 1, s["action"], object_type(obj) or "", "yes" if s["success"] else "no",
                  s["error"] or "", int(s["rank"]) + 1 if int(s["rank"]) >= 0 else "", ", ".join(s["rejected"]),
                  s["milestone"] or "", checklist, s["verdict"] or "",
                  ", ".join(map(str, fed)))
        parts.append(f'<tr class="{cls}">' + "".join(f"<td>{_esc(v)}</td>" for v in values) + "</tr>")
    parts.append("</table><p class=small>subtask and sentences count from 1; a row is the state after its action; "
                 "the highlighted row is where the first fatal error starts.</p></body></html>")
    return "\n".join(parts)


def _select(name: str, label: str, values: list[tuple[str, str]]) -> str:
    opts = '<option value="">all</option>' + "".join(f'<option value="{_esc(v)}">{_esc(t)}</option>' for v, t in values)
    return f'<label>{label} <select id="f-{name}">{opts}</select></label>'


def index_page(tables_html: list[str], runs: Sequence[Run], entries: Sequence[EpisodeEntry]) -> str:
    by_run: dict[str, list[EpisodeEntry]] = {}
    for e in entries:
        by_run.setdefault(e.run, []).append(e)
    types = sorted({str(e.row["task_type"]) for e in entries})
    errors = sorted({(e.error_key, e.error_label) for e in entries})
    parts = [f"<!doctype html><html><head><meta charset=utf-8><title>mtrack report</title><style>{CSS}</style></head><body>",
             "<h1>mtrack report</h1>",
             f"<p class=small>{len(runs)} evaluation runs, {len(entries)} episodes. Tables: "
             + " &middot; ".join(f'<a href="#table-{_esc(t)}">{_esc(t)}</a>' for t in _table_names(tables_html))
             + ' &middot; <a href="#episodes">episodes</a></p>']
    parts += tables_html
    parts.append('<h2 id="episodes">Episodes</h2>')
    parts.append('<div id="filters">' + _select("run", "run", [(r.name, r.name) for r in runs])
                 + _select("type", "task type", [(t, t) for t in types])
                 + _select("error", "first fatal error", errors)
                 + ' <span class=small><span id="shown">' + str(len(entries)) + "</span> shown</span></div>")
    for run in runs:
        rows = by_run.get(run.name, [])
        parts.append(f'<section class="run" data-run="{_esc(run.name)}"><h3>{_esc(run.name)}</h3>'
                     '<table class="episodes"><tr><th>task</th><th>repeat</th><th>task type</th><th>success</th>'
                     "<th>steps</th><th>first fatal error</th><th>animation</th></tr>")
        for e in rows:
            r = e.row
            parts.append(
                f'<tr class="{"ok" if r["success"] else "fail"}" data-run="{_esc(e.run)}" data-type="{_esc(r["task_type"])}" '
                f'data-error="{_esc(e.error_key)}"><td><a href="{_esc(e.page)}">{_esc(r["task"])}</a></td>'
                f'<td class=num>{int(r["repeat_idx"])}</td><td>{_esc(r["task_type"])}</td>'
                f'<td>{"yes" if r["success"] else "no"}</td><td class=num>{int(r["steps"])}</td>'
                f"<td>{_esc(e.error_label)}</td><td>{'yes' if e.video else ''}</td></tr>")
        parts.append("</table></section>")
    parts.append(f"<script>{FILTER_JS}</script></body></html>")
    return "\n".join(parts)


def _table_names(tables_html: list[str]) -> list[str]:
    import re

    return [m.group(1) for t in tables_html for m in [re.search(r'id="table-([^"]+)"', t)] if m]


def _write_text(path: Path, text: str) -> None:
    with atomic_path(path, path.suffix) as tmp:
        tmp.write_text(text, encoding="utf-8")


@dataclass
class HtmlResult:
    index: Path
    episodes: int
    videos: list[Path]


def html_report(params: ReportParams, run_dirs: Sequence[Path], out_dir: str | Path, plan: Path | None = None,
                score_files: Sequence[Path] = (), videos: str = "demo", fmt: str = "gif",
                alfred: str | Path | None = None) -> HtmlResult:
    """Write ``out_dir``/index.html, its plots under plots/ and the episode pages (and the chosen
    episodes' animations) under episodes/<run>/."""
    if videos not in VIDEO_CHOICES:
        raise MtrackError(f"--videos: unknown choice '{videos}' (known: {', '.join(VIDEO_CHOICES)})")
    out = Path(out_dir)
    runs = load_runs(run_dirs)
    tables = all_tables(params, run_dirs, plan, score_files)
    blocks = []
    for table in tables:
        plot = f"plots/{table.name}.png"
        write_png(table, out / plot, params.dpi)
        blocks.append(table_html(table, params.decimals, plot))
    classified = classify_runs(params, runs, plan)
    entries = []
    steps_of: dict[str, pd.DataFrame] = {}
    for run in runs:
        fatal = _fatal_of(classified[run.name])
        steps_of[run.name] = read_table(run.path / "steps.parquet", STEPS)
        for row in run.episodes.to_dict("records"):
            key = (str(row["task"]), int(row["repeat_idx"]))
            page = f"episodes/{run.name}/{episode_slug(*key)}.html"
            entries.append(EpisodeEntry(run.name, row, fatal[key], page))
    chosen = pick_videos(entries, videos)
    run_of = {r.name: r for r in runs}
    written = []
    for e in chosen:
        run = run_of[e.run]
        ep = load_episode(run.path, str(e.row["task"]), int(e.row["repeat_idx"]), run.episodes, steps_of[e.run])
        files = render_episode(ep, out / "episodes", e.fatal, fmt, alfred)
        e.video = str(files.animation.relative_to(out))
        written.append(files.animation)
    for e in entries:
        st = steps_of[e.run]
        mine = st[(st["task"] == e.row["task"]) & (st["repeat_idx"] == e.row["repeat_idx"])].sort_values("t")
        _write_text(out / e.page, episode_page(e, mine))
    index = out / "index.html"
    _write_text(index, index_page(blocks, runs, entries))
    return HtmlResult(index, len(entries), written)
