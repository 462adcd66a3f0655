"""Figures of the refinement experiments (6, 7, 9, 10): error per refinement, per babbling
duration, and the spread at the last refinement (paper fig. 9 and its companions).

Rows are (controller, map) pairs; run r of a row used the map refined r-1 times. Diverged
runs carry NaN errors: they are left out of every mean, sd and box and counted instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from g2p.artifacts import schema as S
from g2p.figures.common import (
    Errors,
    FigureError,
    Row,
    Style,
    errors,
    new_figure,
    outside_legend,
    save,
    select,
    unique,
)

ERROR_LABEL = "error (rad)"
REFINEMENT_LABEL = "refinement (run r uses the map refined r - 1 times)"


def _row_runs(metrics: pa.Table, row: Row, allow_conditions: bool = False) -> pa.Table:
    runs = select(metrics, controller=row.controller, map=row.map)
    if runs.num_rows == 0:
        have = sorted(set(zip(metrics[S.CONTROLLER].to_pylist(), metrics[S.MAP].to_pylist())))
        raise FigureError(f"no runs of row (controller={row.controller!r}, map={row.map!r}); rows present: {have}")
    conds = unique(runs, S.CONDITION)
    if not allow_conditions and len(conds) > 1:
        raise FigureError(f"row ({row.controller}, {row.map}) mixes conditions {conds}; draw a sweep of "
                          "conditions with babbling_duration()")
    return runs


def per_refinement(runs: pa.Table) -> tuple[np.ndarray, np.ndarray, np.ndarray, Errors]:
    """Refinement indices, mean and sd error at each, and all the runs' Errors (for counting)."""
    refs = np.array(unique(runs, S.REFINEMENT), dtype=int)
    ms = np.array([errors(select(runs, refinement=int(r))).mean_sd() for r in refs]).reshape(-1, 2)
    return refs, ms[:, 0], ms[:, 1], errors(runs)


def _curve(ax, runs: pa.Table, label: str, color: str, style: Style) -> None:
    refs, mean, sd, all_runs = per_refinement(runs)
    note = f" ({all_runs.n_diverged} of {all_runs.total} runs diverged)" if all_runs.n_diverged else ""
    ax.plot(refs, mean, "o-", color=color, lw=style.line_width, ms=style.marker_size, label=f"{label}{note}")
    band = np.isfinite(sd)
    ax.fill_between(refs[band], (mean - sd)[band], (mean + sd)[band], color=color, alpha=style.sd_alpha, lw=0)


def refinement_curves(metrics: pa.Table, rows: Sequence[Row], style: Style, out: Sequence[str | Path],
                      title: str = "") -> Figure:
    """Paper fig. 9 (and experiments 6, 7): mean ± sd error per refinement, one line and band
    per (controller, map) row."""
    if not rows:
        raise FigureError("refinement_curves needs at least one (controller, map) row")
    fig, axes = new_figure(style, style.size("refinement_curves"))
    ax = axes[0, 0]
    for row in rows:
        _curve(ax, _row_runs(metrics, row), row.label, row.color, style)
    ax.set_xlabel(REFINEMENT_LABEL)
    ax.set_ylabel(ERROR_LABEL)
    ax.set_ylim(bottom=0)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    outside_legend(fig, ax, style)
    if title:
        ax.set_title(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig


def babbling_duration(metrics: pa.Table, rows: Sequence[Row], style: Style, out: Sequence[str | Path],
                      title: str = "") -> Figure:
    """Experiment 9: one panel per row, one mean ± sd curve per babbling duration
    (condition_value, s), so each loop's gain from longer babbling reads off one panel."""
    if not rows:
        raise FigureError("babbling_duration needs at least one (controller, map) row")
    durations = unique(metrics, S.CONDITION_VALUE)
    if not durations or not all(np.isfinite(durations)):
        raise FigureError(f"babbling durations (condition_value) must be finite seconds, got {durations}")
    cmap = colormaps[style.color("babbling_cmap")]
    colors = cmap(np.linspace(0.0, 1.0, len(durations))) if len(durations) > 1 else cmap([0.0])
    w, h = style.size("babbling_duration_panel")
    fig, axes = new_figure(style, (w * len(rows), h), 1, len(rows), sharey=True)
    for ax, row in zip(axes[0], rows):
        runs = _row_runs(metrics, row, allow_conditions=True)
        for d, color in zip(durations, colors):
            sel = select(runs, condition_value=float(d))
            if sel.num_rows:
                _curve(ax, sel, f"{d:g} s babbling", color, style)
        ax.set_title(row.label, fontsize=style.font_size)
        ax.set_xlabel("refinement")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.legend(fontsize=style.font_size - 2)
    # The panels share y; set the floor once all are drawn, or the first panel's data fix the range.
    axes[0, 0].set_ylim(bottom=0)
    axes[0, 0].set_ylabel(ERROR_LABEL)
    if title:
        fig.suptitle(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig


def last_refinement_box(metrics: pa.Table, rows: Sequence[Row], style: Style, out: Sequence[str | Path],
                        title: str = "") -> Figure:
    """Box plots of the error at the last refinement, one box per row, with every finished
    run drawn as a point; the tick label gives n and the number of diverged runs."""
    if not rows:
        raise FigureError("last_refinement_box needs at least one (controller, map) row")
    runs = [_row_runs(metrics, row) for row in rows]
    last = max(max(unique(r, S.REFINEMENT)) for r in runs)
    errs = [errors(select(r, refinement=int(last))) for r in runs]
    fig, axes = new_figure(style, style.size("last_refinement_box"))
    ax = axes[0, 0]
    # An empty box (every run diverged) is drawn as a NaN box, which matplotlib leaves blank.
    data = [e.values if e.n else np.array([np.nan]) for e in errs]
    ticks = [f"{row.label}\nn={e.n}" + (f", {e.n_diverged} diverged" if e.n_diverged else "")
             for row, e in zip(rows, errs)]
    boxes = ax.boxplot(data, tick_labels=ticks, patch_artist=True, showfliers=False, widths=0.5)
    for patch, median, row in zip(boxes["boxes"], boxes["medians"], rows):
        patch.set_facecolor(row.color)
        patch.set_alpha(0.5)
        median.set_color(style.color("median"))
        median.set_gid(f"median {row.label}")  # so a reader of the figure can find each box's median
    for i, (e, row) in enumerate(zip(errs, rows), start=1):
        ax.plot(np.full(e.n, float(i)), e.values, "o", color=row.color, ms=style.marker_size * 0.6, ls="none")
    ax.set_ylabel(f"{ERROR_LABEL} at refinement {last}")
    ax.tick_params(axis="x", labelsize=style.font_size - 1)
    ax.set_ylim(bottom=0)
    if title:
        ax.set_title(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig
