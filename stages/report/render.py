"""Rendering a :class:`~stages.report.tables.Table`: Markdown, CSV (for `dvc plots`), PNG and rich.

Every file is written through stages.artifacts.atomic_path, so a failed render leaves the old
report in place.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table as RichTable

from stages.artifacts import atomic_path
from stages.report.tables import Table


def _fmt(value: object, col: str, table: Table, decimals: int) -> str:
    if isinstance(value, bool | np.bool_):
        return "✓" if value else ""
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            return "–"
        if col in table.percent:
            return f"{value:.{decimals}f}"
        return f"{value:.{decimals}f}" if value != int(value) else str(int(value))
    return str(value)


_SUFFIXES = ("ours", "paper", "SR", "GC", "PLWSR", "n", "gain", "completion")


def _header(col: str, table: Table) -> str:
    """'unseen_SR' -> 'unseen SR', '<run>_completion' -> '<run> completion'; run names are kept."""
    if col in table.headers:
        return table.headers[col]
    if col in table.labels:
        return col.replace("_", " ")
    words = []
    while True:
        for suf in _SUFFIXES:
            if col.endswith("_" + suf):
                words.insert(0, suf)
                col = col[: -len(suf) - 1]
                break
        else:
            break
    head = col.replace("_", " ") if col in ("unseen", "seen") or not words else col
    return " ".join([head, *words])


def display_columns(table: Table) -> list[str]:
    """The columns a reader sees: interval bounds stay in the CSV only."""
    return [c for c in table.data.columns if not c.endswith(("_lo", "_hi")) and c not in table.hidden]


def _interval_text(table: Table, col: str, i: int, decimals: int) -> str:
    lo, hi = f"{col}_lo", f"{col}_hi"
    if lo in table.data.columns and hi in table.data.columns:
        a, b = table.data[lo].iloc[i], table.data[hi].iloc[i]
        if np.isfinite(a) and np.isfinite(b):
            return f" [{a:.{decimals}f}, {b:.{decimals}f}]"
    return ""


def cells(table: Table, decimals: int, intervals: bool = True) -> tuple[list[str], list[list[str]]]:
    cols = display_columns(table)
    body = []
    for i in range(len(table.data)):
        row = []
        for c in cols:
            text = _fmt(table.data[c].iloc[i], c, table, decimals)
            if intervals and c in table.percent and text != "–":
                text += _interval_text(table, c, i, 1)
            row.append(text)
        body.append(row)
    return [_header(c, table) for c in cols], body


def markdown(table: Table, decimals: int = 2) -> str:
    head, body = cells(table, decimals)
    lines = [f"# {table.title}", "", "| " + " | ".join(head) + " |"]
    align = ["---" if c in table.labels else "---:" for c in display_columns(table)]
    lines.append("| " + " | ".join(align) + " |")
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in body]
    bounds = [c for c in table.data.columns if c.endswith("_lo")]
    if table.interval_note and any(np.isfinite(table.data[c].to_numpy(dtype=float)).any() for c in bounds):
        lines += ["", table.interval_note]
    lines += [""] + [f"- {n}" for n in table.notes] + [""]
    if table.appendix:
        lines += [table.appendix]
    return "\n".join(lines)


def write_markdown(table: Table, path: Path, decimals: int = 2) -> Path:
    with atomic_path(path, ".md") as tmp:
        tmp.write_text(markdown(table, decimals))
    return path


def write_csv(table: Table, path: Path) -> Path:
    """The numeric table; booleans as 0/1 so `dvc plots` and spreadsheets read it directly."""
    data = table.data.copy()
    for c in data.columns:
        if data[c].dtype == bool:
            data[c] = data[c].astype(int)
    with atomic_path(path, ".csv") as tmp:
        data.to_csv(tmp, index=False, float_format="%.4f")
    return path


def write_png(table: Table, path: Path, dpi: int = 110) -> Path:
    """Grouped bar chart(s), one panel per PlotSpec panel, with value labels and a legend."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    spec = table.plot
    panels = spec.panels or []
    n = max(len(panels), 1)
    ncat = max((len(p.categories) for p in panels), default=1)
    nseries = max((len(p.series) for p in panels), default=1)
    if spec.heatmap:  # the longer of categories and series as rows (see _heatmap)
        size = (3.0 + 1.1 * min(ncat, nseries), 2.6 + 0.45 * max(ncat, nseries))
    elif spec.stacked:
        size = (11.0, 2.2 + 0.45 * ncat)
    elif spec.horizontal:
        size = (6.5 * n, 1.2 + 0.3 * ncat * max(nseries, 2))
    else:
        size = (max(5.0, 1.2 * sum(len(p.categories) for p in panels)) + 2.5 * n, 4.6)
    # Horizontal panels of the same rows share them: the row labels once, at the left.
    same_rows = len({tuple(p.categories) for p in panels}) == 1
    fig, axes = plt.subplots(1, n, figsize=size, squeeze=False,
                             sharey=n > 1 and (not spec.horizontal or (same_rows and not spec.heatmap)),
                             sharex=spec.horizontal and not spec.heatmap and n > 1)
    for ax, panel in zip(axes[0], panels, strict=False):
        if spec.heatmap:
            _heatmap(fig, ax, panel, spec)
        elif spec.stacked:
            _stacked(ax, panel, spec)
        else:
            _bars(ax, panel, spec)
    title = spec.title + (f"\n{spec.caption}" if spec.caption else "")
    fig.suptitle(title, fontsize=11)
    # Every panel's entries, once each: a series (or the marks) may be drawn in a later panel only.
    entries: dict[str, object] = {}
    for ax in axes[0]:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, h)
    if spec.mark_label in entries:  # matplotlib lists lines before bars; the reference reads best last
        entries[spec.mark_label] = entries.pop(spec.mark_label)
    handles, labels = list(entries.values()), list(entries)
    # Room above the panels for the title's lines, in inches: a fraction alone is too little on a
    # tall figure and the title would run into the panels' own titles.
    fig.tight_layout(rect=(0, 0, 1, 1 - (0.1 + 0.2 * (title.count("\n") + 1)) / size[1]))
    if handles:
        # Below the axes, outside them; savefig's tight bounding box makes room for it.
        ncol = spec.legend_columns or (2 if spec.stacked else min(len(labels), 3))
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol, fontsize=8,
                   frameon=False)
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")
    plt.close(fig)
    return path


def _heatmap(fig, ax, panel, spec) -> None:
    """Categories as rows and series as columns, or the other way round where there are more series
    (many runs read down a page, not across it); each cell coloured by its value and labelled with it."""
    names = list(panel.series)
    grid = np.array([np.asarray(panel.series[n], dtype=float) for n in names]).T  # (categories, series)
    rows, cols = list(panel.categories), names
    if len(names) > len(rows):
        grid, rows, cols = grid.T, cols, rows
    im = ax.imshow(np.ma.masked_invalid(grid), cmap="viridis", vmin=0, vmax=100, aspect="auto")
    for (i, j), v in np.ndenumerate(grid):
        text = "–" if np.isnan(v) else f"{v:.{spec.decimals}f}"
        ax.text(j, i, text, ha="center", va="center", fontsize=8, color="black" if v > 60 else "white")
    ax.set_yticks(np.arange(len(rows)), rows, fontsize=9)
    ax.set_xticks(np.arange(len(cols)), cols, fontsize=8, rotation=30, ha="right")
    fig.colorbar(im, ax=ax, label=spec.value_label, fraction=0.04)


def _stacked(ax, panel, spec) -> None:
    """One horizontal bar per category, the series stacked left to right, counts inside."""
    pos = np.arange(len(panel.categories))
    left = np.zeros(len(pos))
    total = np.sum([np.nan_to_num(np.asarray(v, dtype=float)) for v in panel.series.values()], axis=0)
    for name, vals in panel.series.items():
        vals = np.nan_to_num(np.asarray(vals, dtype=float))
        bars = ax.barh(pos, vals, left=left, label=name, color=spec.colors.get(name), edgecolor="white", linewidth=0.5)
        # Label a segment only where it is wide enough to hold its number.
        labels = [f"{int(v)}" if v >= 0.04 * max(total.max(), 1) else "" for v in vals]
        dark = name in spec.colors and spec.colors[name] in ("#08306b", "#2171b5", "#7f2704", "#d94801")
        ax.bar_label(bars, labels=labels, label_type="center", fontsize=7, color="white" if dark else "black")
        left += vals
    ax.set_yticks(pos, panel.categories, fontsize=9)
    if not ax.yaxis_inverted():  # panels sharing the rows share the axis: invert it once
        ax.invert_yaxis()
    ax.set_xlabel(spec.value_label)
    ax.grid(axis="x", alpha=0.3)


def _bars(ax, panel, spec) -> None:
    """Grouped bars: one group per category, one bar per series, value labels, optional intervals."""
    horizontal, value_label = spec.horizontal, spec.value_label
    names = list(panel.series)
    k = max(len(names), 1)
    width = 0.8 / k
    pos = np.arange(len(panel.categories))
    for j, name in enumerate(names):
        vals = np.asarray(panel.series[name], dtype=float)
        offs = pos - 0.4 + width * (j + 0.5)
        err = None
        if name in panel.intervals:
            lo, hi = (np.asarray(v, dtype=float) for v in panel.intervals[name])
            if np.isfinite(lo).any():
                err = np.nan_to_num(np.vstack([np.clip(vals - lo, 0, None), np.clip(hi - vals, 0, None)]))
        shown = np.nan_to_num(vals)
        colour = spec.colors.get(name) or f"C{j}"
        # An outline makes a measured 0 a visible line at the axis; a missing bar gets none, so the
        # two never look alike.
        edge = np.where(np.isnan(vals), 0.0, 1.0)
        style = dict(label=name, capsize=2, color=colour, edgecolor=colour, linewidth=edge)
        if horizontal:
            bars = ax.barh(offs, shown, height=width, xerr=err, **style)
        else:
            bars = ax.bar(offs, shown, width=width, yerr=err, **style)
        labels = panel.labels.get(name) or ["–" if np.isnan(v) else f"{v:.{spec.decimals}f}" for v in vals]
        if err is None:
            ax.bar_label(bars, labels=labels, fontsize=7, padding=2)
            continue
        # Past the interval's end, not the bar's, so that the whisker never runs through the text.
        for at, end, text in zip(offs, shown + err[1], labels, strict=True):
            xy, ha, va, off = ((end, at), "left", "center", (3, 0)) if horizontal else ((at, end), "center", "bottom", (0, 2))
            ax.annotate(text, xy, xytext=off, textcoords="offset points", ha=ha, va=va, fontsize=7)
    marked = [j for j, name in enumerate(names) if np.isfinite(np.asarray(panel.marks.get(name, []), dtype=float)).any()]
    for j in marked:
        marks = np.asarray(panel.marks[names[j]], dtype=float)
        offs = pos - 0.4 + width * (j + 0.5)
        xy = (marks, offs) if horizontal else (offs, marks)
        # One legend entry for all the marks: they mean one thing (the reference), whatever the bar.
        ax.plot(*xy, linestyle="none", marker="|" if horizontal else "_", markersize=10, markeredgewidth=2,
                color="black", label=spec.mark_label if j == marked[0] else "_nolegend_")
    if any(np.nanmin(np.asarray(v, dtype=float), initial=0.0) < 0 for v in panel.series.values()):
        # Differences of either sign: the zero line is what a reader compares them with.
        (ax.axvline if horizontal else ax.axhline)(0.0, color="black", linewidth=0.8)
    if horizontal:
        ax.set_yticks(pos, panel.categories, fontsize=8)
        if not ax.yaxis_inverted():  # panels sharing the rows share the axis: invert it once
            ax.invert_yaxis()
        ax.set_xlabel(value_label)
        ax.margins(x=0.15)
    else:
        ax.set_xticks(pos, panel.categories, fontsize=9)
        ax.set_ylabel(value_label)
        ax.margins(y=0.15)
    if panel.title:
        ax.set_title(panel.title, fontsize=10)
    ax.grid(axis="x" if horizontal else "y", alpha=0.3)


def print_table(table: Table, console: Console, decimals: int = 2) -> None:
    """The table on the terminal: as the Markdown, without the intervals (they are in the .md)."""
    head, body = cells(table, decimals, intervals=False)
    rt = RichTable(title=table.title, title_style="bold")
    for c, h in zip(display_columns(table), head, strict=True):
        rt.add_column(h, justify="left" if c in table.labels else "right")
    for row in body:
        rt.add_row(*row)
    console.print(rt)
    for n in table.notes:
        console.print(n, style="dim", highlight=False, markup=False)


def write_all(table: Table, out_dir: Path, decimals: int = 2, dpi: int = 110) -> dict[str, Path]:
    """data/report/<name>.{md,csv,png}."""
    out_dir = Path(out_dir)
    return {
        "md": write_markdown(table, out_dir / f"{table.name}.md", decimals),
        "csv": write_csv(table, out_dir / f"{table.name}.csv"),
        "png": write_png(table, out_dir / f"{table.name}.png", dpi),
    }
