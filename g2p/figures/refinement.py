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
    check_mark,
    errors,
    extrapolating,
    extrapolation_key,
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


def _curve(ax, runs: pa.Table, label: str, color: str, style: Style, band: bool = True) -> None:
    """The row's mean per refinement (labelled, with its diverged count) and, if `band`, its
    mean ± sd band."""
    refs, mean, sd, all_runs = per_refinement(runs)
    note = f" ({all_runs.n_diverged} of {all_runs.total} runs diverged)" if all_runs.n_diverged else ""
    ax.plot(refs, mean, "o-", color=color, lw=style.line_width, ms=style.marker_size, label=f"{label}{note}")
    ok = np.isfinite(sd)
    if band:
        ax.fill_between(refs[ok], (mean - sd)[ok], (mean + sd)[ok], color=color, alpha=style.sd_alpha, lw=0)
    return refs, mean, sd


def _learner_lines(ax, runs: pa.Table, row: Row, style: Style, mark_above: float | None = None) -> int:
    """One thin line per learner (a refinement experiment's trial is its own learner), and an x on
    each run whose commanded velocity left its map's training range on more than `mark_above` of
    its steps (metric outside_training); returns how many runs were marked."""
    marked = 0
    for t in unique(runs, S.TRIAL):
        one = select(runs, trial=int(t)).sort_by(S.REFINEMENT)
        refs = one[S.REFINEMENT].to_numpy()
        err = one[S.ERROR].to_numpy(zero_copy_only=False).astype(float)
        ax.plot(refs, err, "-", color=row.color, alpha=style.thin_alpha,
                lw=style.line_width * 0.5, label="_nolegend_", gid=f"{row.label} learner {t}")
        if mark_above is not None:
            out = one[S.OUTSIDE_TRAINING].to_numpy(zero_copy_only=False).astype(float) > mark_above
            out &= np.isfinite(err)
            if out.any():
                marked += int(out.sum())
                ax.plot(refs[out], err[out], "x", color=row.color, ms=style.marker_size * 1.2,
                        mew=style.line_width, label="_nolegend_", gid=f"{row.label} learner {t} extrapolating")
    return marked


def refinement_curves(metrics: pa.Table, rows: Sequence[Row], style: Style, out: Sequence[str | Path],
                      title: str = "", mark_above: float | None = None) -> Figure:
    """Paper fig. 9 (and experiments 6, 7): mean ± sd error per refinement, one line and band
    per (controller, map) row, and each learner's own error as a thin line beside it (a diverged
    run leaves a gap in its learner's line); with `mark_above`, an x on each run whose commanded
    velocity left its map's training range on more than that fraction of its steps."""
    if not rows:
        raise FigureError("refinement_curves needs at least one (controller, map) row")
    check_mark(mark_above)
    fig, axes = new_figure(style, style.size("refinement_curves"))
    ax = axes[0, 0]
    marked = 0
    for row in rows:
        runs = _row_runs(metrics, row)
        marked += _learner_lines(ax, runs, row, style, mark_above)
        _curve(ax, runs, row.label, row.color, style)
    # what the lines and bands are, in grey: each row's colour is its own legend entry above
    ax.plot([], [], "-", color="0.3", alpha=style.thin_alpha, lw=style.line_width * 0.5, gid="learner key",
            label="thin: one learner (a task's own map) each")
    ax.fill_between([], [], [], color="0.3", alpha=style.sd_alpha, lw=0, gid="band key",
                    label="dots and band: mean ± 1 sd over the learners")
    if marked:
        ax.plot([], [], "x", color="0.3", ms=style.marker_size * 1.2, mew=style.line_width, gid="extrapolation key",
                label=f"{marked} run{'s' if marked > 1 else ''} {extrapolation_key(mark_above)}")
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
                      title: str = "", bars: int = 5, offset: float = 0.15, mark_above: float | None = None) -> Figure:
    """Experiment 9: one panel per row, one mean curve per babbling duration (condition_value,
    s) with mean ± sd error bars at `bars` evenly spread refinements, each duration's bars
    shifted by `offset` refinements so they do not overlap; with `mark_above`, each curve's
    legend counts its runs whose commanded velocity left the map's training range on more
    than that fraction of their steps."""
    check_mark(mark_above)
    if not rows:
        raise FigureError("babbling_duration needs at least one (controller, map) row")
    durations = unique(metrics, S.CONDITION_VALUE)
    if not durations or not all(np.isfinite(durations)):
        raise FigureError(f"babbling durations (condition_value) must be finite seconds, got {durations}")
    cmap = colormaps[style.color("babbling_cmap")]
    colors = cmap(np.linspace(0.0, 1.0, len(durations))) if len(durations) > 1 else cmap([0.0])
    if bars < 1 or not offset >= 0:
        raise FigureError(f"config keys figures.babbling_duration.error_bars={bars!r} (allowed: >= 1) and "
                          f".offset={offset!r} (allowed: >= 0)")
    w, h = style.size("babbling_duration_panel")
    fig, axes = new_figure(style, (w * len(rows), h), 1, len(rows), sharey=True)
    for ax, row in zip(axes[0], rows):
        runs = _row_runs(metrics, row, allow_conditions=True)
        for k, (d, color) in enumerate(zip(durations, colors)):
            sel = select(runs, condition_value=float(d))
            if sel.num_rows:
                n_out = extrapolating(sel, mark_above) if mark_above is not None else 0
                label = f"{d:g} s babbling" + (f" ({n_out} run{'s' if n_out > 1 else ''} > {mark_above:.0%} outside training)"
                                                if n_out else "")
                refs, mean, sd = _curve(ax, sel, label, color, style, band=False)
                at = np.unique(np.linspace(0, refs.size - 1, min(bars, refs.size)).round().astype(int))
                shift = (k - (len(durations) - 1) / 2) * offset
                ax.errorbar(refs[at] + shift, mean[at], yerr=np.nan_to_num(sd[at]), fmt="none", ecolor=color,
                            capsize=2, lw=style.line_width, label="_nolegend_", gid=f"{row.label} {d:g} s sd")
        ax.set_title(row.label, fontsize=style.font_size)
        ax.set_xlabel("refinement")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        # Below its panel, never over the data; each panel counts its own diverged runs.
        ax.legend(fontsize=style.font_size - 2, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    # The panels share y; set the floor once all are drawn, or the first panel's data fix the range.
    axes[0, 0].set_ylim(bottom=0)
    axes[0, 0].set_ylabel(f"{ERROR_LABEL}: mean over learners,\nbars ± sd")
    if title:
        fig.suptitle(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig


def _pair_layout(rows: Sequence[Row], pairs: Sequence[tuple[str, tuple, tuple]]) -> tuple[list[Row], list[float],
                                                                                           list[tuple]]:
    """Rows in drawing order and their x positions: each pair's two rows side by side, a gap
    between groups, then the rows in no pair; and per drawn pair (id, x_a, x_b)."""
    by_key = {(r.controller, r.map): r for r in rows}
    order, xs, drawn, x = [], [], [], 1.0
    for pid, a, b in pairs:
        missing = [k for k in (tuple(a), tuple(b)) if k not in by_key]
        if missing:
            raise FigureError(f"pair {pid!r} names rows {missing} that this experiment does not run; rows: "
                              f"{list(by_key)}")
        for k in (tuple(a), tuple(b)):
            order.append(by_key[k])
            xs.append(x)
            x += 1.0
        drawn.append((pid, xs[-2], xs[-1]))
        x += 0.5
    for r in rows:
        if r not in order:
            order.append(r)
            xs.append(x)
            x += 1.0
    return order, xs, drawn


def last_refinement_box(metrics: pa.Table, rows: Sequence[Row], style: Style, out: Sequence[str | Path],
                        title: str = "", pairs: Sequence[tuple[str, tuple, tuple]] = (),
                        p_values: dict[str, float] | None = None, test_label: str = "") -> Figure:
    """Box plots of the error at the last refinement, one box per row, with every finished
    run drawn as a point; the tick label gives n and the number of diverged runs. The rows of
    each of `pairs` (id, (controller, map), (controller, map)) stand side by side, with the
    pair's p-value (`p_values[id]`, from the statistics stage) on a bracket above them."""
    if not rows:
        raise FigureError("last_refinement_box needs at least one (controller, map) row")
    rows, xs, drawn = _pair_layout(rows, pairs)
    runs = [_row_runs(metrics, row) for row in rows]
    last = max(max(unique(r, S.REFINEMENT)) for r in runs)
    errs = [errors(select(r, refinement=int(last))) for r in runs]
    fig, axes = new_figure(style, style.size("last_refinement_box"))
    ax = axes[0, 0]
    # An empty box (every run diverged) is drawn as a NaN box, which matplotlib leaves blank.
    data = [e.values if e.n else np.array([np.nan]) for e in errs]
    ticks = [f"{row.label}\nn={e.n}" + (f", {e.n_diverged} diverged" if e.n_diverged else "")
             for row, e in zip(rows, errs)]
    boxes = ax.boxplot(data, positions=xs, tick_labels=ticks, patch_artist=True, showfliers=False, widths=0.5)
    for patch, median, row in zip(boxes["boxes"], boxes["medians"], rows):
        patch.set_facecolor(row.color)
        patch.set_alpha(0.5)
        median.set_color(style.color("median"))
        median.set_gid(f"median {row.label}")  # so a reader of the figure can find each box's median
    for x, e, row in zip(xs, errs, rows):
        ax.plot(np.full(e.n, x), e.values, "o", color=row.color, ms=style.marker_size * 0.6, ls="none")
    top = max([float(np.max(e.values)) for e in errs if e.n] or [1.0])
    for pid, xa, xb in drawn:
        p = (p_values or {}).get(pid)
        if p is None:
            continue
        y = top * 1.05
        ax.plot([xa, xa, xb, xb], [y * 0.98, y, y, y * 0.98], "-", color=style.color("median"),
                lw=style.line_width * 0.8, gid=f"pair {pid}")
        text = "p not computed" if not np.isfinite(p) else f"p = {p:.2g}"
        ax.annotate(f"{text} {test_label}".strip(), ((xa + xb) / 2, y), xytext=(0, 2), textcoords="offset points",
                    ha="center", va="bottom", fontsize=style.font_size - 1)
    ax.set_ylabel(f"{ERROR_LABEL} at refinement {last}")
    ax.tick_params(axis="x", labelsize=style.font_size - 1)
    ax.set_ylim(0, top * 1.2 if drawn and p_values else None)
    if title:
        ax.set_title(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig
