"""`mtrack report episode`: one recorded episode replayed (stages/report/replay.py) as an annotated
animation (GIF, or MP4 where ffmpeg is on PATH) and a PNG contact sheet.

Each frame is the view the agent acted on, with the executed interaction's mask filled, the
grounded target instance(s) outlined and the candidates the tracker rejected crossed out; beside it
the instruction with the fed sentences highlighted, the milestone's checklist, the action's outcome
and, from its step on, the episode's first fatal error (stages/report/fatal.py).
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from stages.actions import is_interaction
from stages.artifacts import atomic_path
from stages.errors import MtrackError
from stages.evaluate.recorded import boxes
from stages.report.fatal import CRASHED, NO_ERROR, FatalError
from stages.report.inputs import object_type
from stages.report.replay import Episode, ReplayedStep, replay
from stages.report.tables import FAILURE_LABELS, NEXT_LABELS

FORMATS = ("gif", "mp4")
SCALE = 1.5  # the 300 px view shown at 450 px
PANEL_W = 470
STRIP_H = 92  # below the view: the action, its outcome, the fatal error
FRAME_MS = 450  # per step in the animation; the last frame holds longer
LAST_MS = 2500
SHEET_TILES = 20
SHEET_COLS = 5
TILE_W = 240

ACTION_RGB = (0, 200, 255)  # the executed interaction's mask
GROUNDED_RGB = (255, 214, 0)  # the grounded target instance(s)
REJECTED_RGB = (235, 40, 40)  # candidates the tracker rejected
FATAL_RGB = (200, 20, 20)
FED_BG = (255, 240, 150)
INK, DIM, OK_RGB = (20, 20, 20), (120, 120, 120), (0, 130, 60)


@lru_cache(maxsize=8)
def font(size: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=size)


@dataclass
class Context:
    """What every frame of one episode shows besides its own step."""

    run: str
    task_type: str
    goal: str
    sentences: tuple[str, ...]
    n_steps: int
    success: bool
    fatal: FatalError | None
    # Panels by what they show: consecutive steps often share one (same segment, same checklist).
    panels: dict = field(default_factory=dict)

    @property
    def title(self) -> str:
        return f"{self.run} | {self.task_type} | {'SUCCESS' if self.success else 'FAILED'}"


@dataclass
class EpisodeFiles:
    animation: Path
    sheet: Path
    frames: int


def fatal_text(fe: FatalError | None) -> str:
    """'Interaction failure, then Wander endlessly' (or '' for a success / an unclassified episode)."""
    if fe is None or fe.failure in (NO_ERROR, CRASHED):
        return ""
    first = FAILURE_LABELS.get(fe.failure, fe.failure)
    return f"{first}, then {NEXT_LABELS.get(fe.next, fe.next)}" if fe.next else first


def episode_slug(task: str, repeat_idx: int) -> str:
    """A file name for an episode: its task id with '/' as '__', and its repeat."""
    return f"{task.replace('/', '__')}-r{repeat_idx}"


def _items(row: dict, key: str) -> list:
    """A list column's value in a row (Parquet gives arrays; a row without the column, nothing)."""
    v = row.get(key)
    return [] if v is None else list(v)


# --- the view ---------------------------------------------------------------------------------

def _outline(mask: np.ndarray) -> np.ndarray:
    """The mask's boundary pixels (in the mask, with a 4-neighbour outside it)."""
    m = np.pad(mask, 1)
    inner = m[1:-1, 1:-1] & m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
    return mask & ~inner


def _thick(edge: np.ndarray) -> np.ndarray:
    """The boundary grown by one pixel, to stay visible once the view is scaled."""
    e = np.pad(edge, 1)
    return e[1:-1, 1:-1] | e[:-2, 1:-1] | e[2:, 1:-1] | e[1:-1, :-2] | e[1:-1, 2:]


def _instance_of_box(step: ReplayedStep, box: tuple[int, int, int, int]) -> np.ndarray | None:
    """The frame's instance whose screen box is ``box`` (an oracle detection's), or None."""
    x0, y0, x1, y1 = box
    inside = step.instance[max(y0, 0) : max(y1, 0), max(x0, 0) : max(x1, 0)]
    for idx in np.unique(inside[inside >= 0]):
        m = step.instance == idx
        ys, xs = np.nonzero(m)
        if (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1) == tuple(box):
            return m
    return None


def draw_view(step: ReplayedStep) -> Image.Image:
    """The agent's view with the executed mask, the grounded instances and the rejected candidates."""
    rgb = step.rgb.astype(np.float32)
    row = step.row
    outlines: list[tuple[np.ndarray, tuple[int, int, int]]] = []
    if step.mask is not None:
        a = 0.45
        rgb[step.mask] = (1 - a) * rgb[step.mask] + a * np.array(ACTION_RGB, np.float32)
        outlines.append((_thick(_outline(step.mask)) & step.mask, ACTION_RGB))
    box_only = []
    for box in boxes(_items(row, "grounded")):
        m = _instance_of_box(step, box)
        if m is not None:
            outlines.append((_thick(_outline(m)), GROUNDED_RGB))
        else:
            box_only.append(box)
    for edge, _ in outlines:
        rgb[_thick(edge) & ~edge] = (0, 0, 0)  # a dark ring: visible on the world's saturated textures
    for edge, color in outlines:
        rgb[edge] = color
    h, w = step.rgb.shape[:2]
    img = Image.fromarray(rgb.clip(0, 255).astype(np.uint8)).resize((round(w * SCALE), round(h * SCALE)),
                                                                       Image.Resampling.NEAREST)
    d = ImageDraw.Draw(img)
    for box in box_only:
        d.rectangle([v * SCALE for v in box], outline=GROUNDED_RGB, width=3)
    rejected = list(_items(row, "rejected"))
    for i, box in enumerate(boxes(_items(row, "rejected_boxes"))):
        if box == (0, 0, 0, 0):
            continue
        x0, y0, x1, y1 = (v * SCALE for v in box)
        d.rectangle([x0, y0, x1, y1], outline=REJECTED_RGB, width=2)
        d.line([x0, y0, x1, y1], fill=REJECTED_RGB, width=2)
        d.line([x0, y1, x1, y0], fill=REJECTED_RGB, width=2)
        label = "rejected " + (rejected[i].split(":", 1)[-1] if i < len(rejected) else "")
        d.text((x0 + 2, max(y0 - 14, 0)), label, fill=REJECTED_RGB, font=font(12), stroke_width=2,
               stroke_fill=(255, 255, 255))
    return img


# --- the panel --------------------------------------------------------------------------------

def _wrap(text: str, width: float, f: ImageFont.FreeTypeFont) -> list[str]:
    lines, line = [], ""
    for word in text.split():
        cand = f"{line} {word}".strip()
        if line and f.getlength(cand) > width:
            lines.append(line)
            line = word
        else:
            line = cand
    return lines + ([line] if line else [])


def parse_milestone(milestone: str, checklist: list[bool]) -> tuple[str, list[tuple[str, bool]]]:
    """'1:interaction:Ladle,Sink' and its checklist -> ('segment 1, interaction', [(Ladle, False), ...])."""
    idx, _, rest = str(milestone).partition(":")
    kind, _, labels = rest.partition(":")
    names = [x for x in labels.split(",") if x]
    if len(names) != len(checklist):  # a phrase with a comma: show the counts only
        return f"segment {idx}, {kind}: {labels}", [(f"{sum(checklist)}/{len(checklist)} checked", False)]
    return f"segment {idx}, {kind}", list(zip(names, checklist, strict=True))


def draw_panel(step: ReplayedStep, ctx: Context, height: int) -> Image.Image:
    img = Image.new("RGB", (PANEL_W, height), (250, 250, 250))
    d = ImageDraw.Draw(img)
    f, fb, fs = font(13), font(15), font(12)
    x, width = 12, PANEL_W - 24
    y = 8
    for line in _wrap(ctx.title, width, fb):
        d.text((x, y), line, fill=INK if ctx.success else FATAL_RGB, font=fb)
        y += 19
    y += 3
    d.text((x, y), f"{ctx.n_steps} recorded actions; the view is the one each was taken on", fill=DIM, font=fs)
    y += 20
    row = step.row
    fed = set(int(i) for i in (_items(row, "fed")))
    current = step.subtask
    for line in _wrap("Goal: " + ctx.goal, width, f):
        d.text((x, y), line, fill=INK, font=f)
        y += 16
    y += 4
    for i, sentence in enumerate(ctx.sentences):
        lines = _wrap(f"{i + 1}. {sentence}", width - 14, f)
        top = y
        if i in fed:
            d.rectangle([x + 10, top - 1, x + width, top + 16 * len(lines)], fill=FED_BG)
        for line in lines:
            d.text((x + 14, y), line, fill=INK if i in fed else DIM, font=f)
            y += 16
        if i == current:
            d.text((x, top), ">", fill=FATAL_RGB, font=fb)
        y += 2
    y += 6
    milestone = str(row.get("milestone", "") or "")
    checklist = [bool(c) for c in (_items(row, "checklist"))]
    if milestone:
        head, items = parse_milestone(milestone, checklist)
        d.text((x, y), "Milestone: " + head, fill=INK, font=fb)
        y += 20
        for name, done in items:
            d.text((x + 10, y), ("[x] " if done else "[ ] ") + name + ("  reached" if done else "  pending"),
                   fill=OK_RGB if done else INK, font=f)
            y += 16
        verdict = str(row.get("verdict", "") or "")
        if verdict:
            d.text((x + 10, y), "after this step: " + verdict, fill=OK_RGB if verdict.startswith("reached") else DIM,
                   font=f)
            y += 16
    else:
        d.text((x, y), "No milestone (tracker none: the whole instruction is fed)", fill=DIM, font=f)
        y += 16
    ly = height - 20
    for label, color in (("action mask", ACTION_RGB), ("grounded target", GROUNDED_RGB),
                         ("rejected candidate", REJECTED_RGB), ("fed sentences", FED_BG)):
        d.rectangle([x, ly + 2, x + 10, ly + 12], fill=color)
        d.text((x + 14, ly), label, fill=DIM, font=fs)
        x += 22 + d.textlength(label, font=fs)
    return img


def draw_strip(step: ReplayedStep, ctx: Context, width: int) -> Image.Image:
    img = Image.new("RGB", (width, STRIP_H), (255, 255, 255))
    d = ImageDraw.Draw(img)
    row = step.row
    action = str(row["action"])
    ok = bool(row["success"])
    rank = int(row.get("rank", -1))
    oid = row.get("object_id")
    what = action + (f" on {object_type(oid)}" if isinstance(oid, str) and oid else "")
    d.text((10, 6), f"t={step.t} of {ctx.n_steps - 1}:  {what}", fill=INK, font=font(16))
    outcome = "ok" if ok else "FAILED: " + str(row.get("error") or "")
    extra = f"  (agent's candidate #{rank + 1})" if rank > 0 else ""
    d.text((10, 28), (outcome + extra)[:80], fill=OK_RGB if ok else FATAL_RGB, font=font(13))
    fe = ctx.fatal
    text = fatal_text(fe)
    if text and fe is not None and step.t >= fe.t_fail >= 0:
        here = step.t == fe.t_fail
        d.rectangle([0, 50, width, STRIP_H], fill=FATAL_RGB if here else (250, 225, 225))
        color = (255, 255, 255) if here else FATAL_RGB
        # A row is the state after its action: the failure point is where the failing stretch begins.
        head = "FIRST FATAL ERROR starts after this step" if here else f"first fatal error since t={fe.t_fail}"
        d.text((10, 53), f"{head} (subtask {fe.subtask + 1})", fill=color, font=font(13))
        tail = text + (f" (from t={fe.t_next})" if fe.t_next >= 0 else "")
        d.text((10, 71), tail[:70], fill=color, font=font(13))
    return img


def draw_frame(step: ReplayedStep, ctx: Context) -> Image.Image:
    view = draw_view(step)
    strip = draw_strip(step, ctx, view.width)
    height = view.height + STRIP_H
    frame = Image.new("RGB", (view.width + PANEL_W, height), (255, 255, 255))
    frame.paste(view, (0, 0))
    frame.paste(strip, (0, view.height))
    row = step.row
    key = (tuple(_items(row, "fed")), step.subtask, row.get("milestone"), tuple(_items(row, "checklist")),
           row.get("verdict"), height)
    if key not in ctx.panels:
        ctx.panels[key] = draw_panel(step, ctx, height)
    frame.paste(ctx.panels[key], (view.width, 0))
    return frame


# --- the contact sheet ------------------------------------------------------------------------

def sheet_steps(rows: list[dict], fatal: FatalError | None, n: int = SHEET_TILES) -> list[int]:
    """Which steps a contact sheet shows: the first and last, interactions, failed actions,
    rejections, milestone changes and the fatal error's steps first, then evenly spaced ones."""
    total = len(rows)
    if total <= n:
        return list(range(total))
    must = {0, total - 1}
    if fatal is not None:
        must |= {t for t in (fatal.t_fail, fatal.t_next) if 0 <= t < total}
    def event(i: int, r: dict) -> bool:
        if not r["success"]:  # a run of the same failed action (a bump against a wall) shows once
            prev = rows[i - 1] if i else None
            return prev is None or prev["success"] or prev["action"] != r["action"]
        return (is_interaction(str(r["action"])) or bool(_items(r, "rejected"))
                or str(r.get("verdict", "")).startswith(("reached", "skipped")))

    events = [i for i, r in enumerate(rows) if event(i, r)]
    picked = set(must)
    room = n - len(picked)
    if len(events) > room:  # spread over the episode rather than the first few
        events = [events[int(k)] for k in np.linspace(0, len(events) - 1, max(room, 0)).round()]
    picked |= set(events)
    for i in np.linspace(0, total - 1, n).round().astype(int):
        if len(picked) >= n:
            break
        picked.add(int(i))
    return sorted(picked)


def contact_sheet(tiles: list[tuple[ReplayedStep, Image.Image]], ctx: Context, head: str) -> Image.Image:
    """A grid of the chosen steps' views, each captioned with its action and outcome."""
    cols = min(SHEET_COLS, max(len(tiles), 1))
    rows = -(-len(tiles) // cols)
    th = round(TILE_W * tiles[0][1].height / tiles[0][1].width) if tiles else TILE_W
    cap = 34
    top = 64
    sheet = Image.new("RGB", (cols * (TILE_W + 6) + 6, top + rows * (th + cap + 6) + 6), (255, 255, 255))
    d = ImageDraw.Draw(sheet)
    d.text((8, 6), ctx.title, fill=INK if ctx.success else FATAL_RGB, font=font(15))
    d.text((8, 26), head[:150], fill=DIM, font=font(12))
    fe_text = fatal_text(ctx.fatal)
    if fe_text and ctx.fatal is not None:
        d.text((8, 44), f"first fatal error: {fe_text} (t={ctx.fatal.t_fail}, subtask {ctx.fatal.subtask + 1})",
               fill=FATAL_RGB, font=font(12))
    for k, (step, view) in enumerate(tiles):
        x = 6 + (k % cols) * (TILE_W + 6)
        y = top + (k // cols) * (th + cap + 6)
        sheet.paste(view.resize((TILE_W, th), Image.Resampling.BILINEAR), (x, y))
        row = step.row
        fatal_here = ctx.fatal is not None and step.t == ctx.fatal.t_fail and bool(fe_text)
        if fatal_here:
            d.rectangle([x - 3, y - 3, x + TILE_W + 2, y + th + 2], outline=FATAL_RGB, width=3)
        oid = row.get("object_id")
        what = str(row["action"]) + (f" {object_type(oid)}" if isinstance(oid, str) and oid else "")
        d.text((x, y + th + 2), f"t={step.t} {what}"[:38], fill=INK if row["success"] else FATAL_RGB, font=font(12))
        sub = str(row.get("verdict", "") or "")
        if fatal_here:
            sub = "FIRST FATAL ERROR after this step"
        elif not row["success"]:
            sub = "failed: " + str(row.get("error") or "")
        elif _items(row, "rejected"):
            sub = f"tracker rejected {len(_items(row, 'rejected'))} candidate(s)"
        d.text((x, y + th + 17), sub[:44], fill=FATAL_RGB if fatal_here else DIM, font=font(11))
    return sheet


# --- writing ----------------------------------------------------------------------------------

def check_format(fmt: str) -> None:
    """Unknown formats, and mp4 without an encoder, are one error line before any replay."""
    if fmt not in FORMATS:
        raise MtrackError(f"--format: unknown format '{fmt}' (known: {', '.join(FORMATS)})")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise MtrackError("--format mp4: no MP4 encoder here (needs the ffmpeg program on PATH, e.g. Debian's "
                          "ffmpeg package); use --format gif")


def _write_gif(frames: list[Image.Image], path: Path) -> None:
    pal = [f.quantize(colors=255, method=Image.Quantize.FASTOCTREE) for f in frames]
    durations = [FRAME_MS] * (len(pal) - 1) + [LAST_MS]
    with atomic_path(path, ".gif") as tmp:
        pal[0].save(tmp, format="GIF", save_all=True, append_images=pal[1:], duration=durations, loop=0,
                    disposal=1)


def _write_mp4(frames: list[Image.Image], path: Path) -> None:
    w, h = frames[0].size
    w2, h2 = w - w % 2, h - h % 2  # yuv420p needs even sides
    with atomic_path(path, ".mp4") as tmp:
        cmd = ["ffmpeg", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w2}x{h2}",
               "-r", f"{1000 / FRAME_MS:.3f}", "-i", "-", "-pix_fmt", "yuv420p", "-movflags", "+faststart",
               "-f", "mp4", str(tmp)]
        proc = subprocess.run(cmd, input=b"".join(f.crop((0, 0, w2, h2)).tobytes() for f in frames),
                              capture_output=True, check=False)
        if proc.returncode != 0:
            msg = " ".join(proc.stderr.decode(errors="replace").split())[:200]
            raise MtrackError(f"{path}: ffmpeg failed to encode the episode ({msg})")


def render_episode(ep: Episode, out_dir: str | Path, fatal: FatalError | None, fmt: str = "gif",
                   alfred: str | Path | None = None) -> EpisodeFiles:
    """Replay ``ep`` and write ``<out_dir>/<run>/<task>-r<R>.<fmt>`` and its ``_sheet.png``;
    nothing is written when the replay diverges from the recording."""
    from stages.alfred.reader import load_trajectory, locate

    check_format(fmt)
    root = locate(alfred if alfred is not None else ep.spec.get("alfred"))
    split = str(ep.row["split"])
    traj = load_trajectory(root.traj_path(split, ep.task), split, ep.task)
    ann = traj.annotation(ep.repeat_idx)
    ctx = Context(str(ep.row["run"]), str(ep.row["task_type"]), ann.task_desc, tuple(ann.high_descs),
                  len(ep.steps), bool(ep.row["success"]), fatal)
    rows = ep.steps.to_dict("records")
    chosen = set(sheet_steps(rows, fatal))
    frames, tiles = [], []
    for step in replay(ep, alfred):
        frame = draw_frame(step, ctx)
        frames.append(frame)
        if step.t in chosen:
            view = round(step.rgb.shape[0] * SCALE), round(step.rgb.shape[1] * SCALE)
            tiles.append((step, frame.crop((0, 0, view[1], view[0]))))
    if not frames:
        raise MtrackError(f"{ep.run_dir / 'steps.parquet'}: {ep.task} repeat {ep.repeat_idx} has no steps to show")
    out = Path(out_dir) / str(ep.row["run"])
    stem = episode_slug(ep.task, ep.repeat_idx)
    anim = out / f"{stem}.{fmt}"
    (_write_gif if fmt == "gif" else _write_mp4)(frames, anim)
    sheet = out / f"{stem}_sheet.png"
    head = f"{ep.task} repeat {ep.repeat_idx}: " + ann.task_desc
    with atomic_path(sheet, ".png") as tmp:
        contact_sheet(tiles, ctx, head).save(tmp, format="PNG")
    return EpisodeFiles(anim, sheet, len(frames))
