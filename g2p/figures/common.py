"""Shared pieces of the figures: style from conf/figures, selection of runs, atomic saving.

Every figure is drawn on a `matplotlib.figure.Figure` with an explicit Agg canvas (never
pyplot), so nothing depends on a display or on global pyplot state, and the returned Figure
can be inspected by tests after it has been saved.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from g2p import palette as P
from g2p.artifacts import schema as S

FORMATS = ("png", "pdf")
# The learner column of the population of maps; a table without it holds one learner.
LEARNER = S.LEARNER
UNITS = ("deg", "rad")


class FigureError(ValueError):
    """A figure cannot be drawn from the data or config given; the message says why."""


def need(cfg: Mapping[str, Any], key: str, where: str) -> Any:
    """cfg[key], or a FigureError naming the missing config key."""
    if key not in cfg:
        raise FigureError(f"config key {where}.{key} is missing (have: {sorted(cfg)})")
    return cfg[key]


@dataclass(frozen=True)
class Row:
    """One (controller, map) row of a refinement experiment, with how it is drawn (its colour from
    the palette: g2p.palette.row_color)."""

    controller: str
    map: str
    label: str
    color: str


@dataclass(frozen=True)
class Style:
    """Appearance read from conf/figures (see conf/figures/default.yaml)."""

    dpi: float
    font_size: float
    line_width: float
    marker_size: float
    sd_alpha: float
    thin_alpha: float
    sizes: Mapping[str, Any]
    colors: Mapping[str, str]
    labels: Mapping[str, str]
    rows: tuple[Row, ...]

    @classmethod
    def from_config(cls, fig_cfg: Mapping[str, Any], palette: Mapping[str, Any]) -> Style:
        """The figures' style; every loop and row colour comes from `palette` (conf/palette), and
        figures.colors holds only the colours the palette does not define."""
        w = "figures"
        own = dict(need(fig_cfg, "colors", w))
        dup = sorted(set(own) & set(palette))
        if dup:
            raise FigureError(f"config keys figures.colors.{dup} duplicate palette colours; define them once, in "
                              f"palette (conf/palette), and remove them from figures.colors")
        rows = tuple(Row(c, m, str(need(r, "label", f"{w}.rows[]")), P.row_color(palette, c, m))
                     for r in need(fig_cfg, "rows", w)
                     for c, m in [(str(need(r, "controller", f"{w}.rows[]")), str(need(r, "map", f"{w}.rows[]")))])
        colors = {**own, **{k: P.hex_color(palette, k) for k in P.KEYS}}
        return cls(float(need(fig_cfg, "dpi", w)), float(need(fig_cfg, "font_size", w)),
                   float(need(fig_cfg, "line_width", w)), float(need(fig_cfg, "marker_size", w)),
                   float(need(fig_cfg, "sd_alpha", w)), float(need(fig_cfg, "thin_alpha", w)),
                   dict(need(fig_cfg, "sizes", w)), colors, dict(need(fig_cfg, "labels", w)), rows)

    def size(self, key: str) -> tuple[float, float]:
        w, h = need(self.sizes, key, "figures.sizes")
        return float(w), float(h)

    def color(self, key: str) -> str:
        return str(need(self.colors, key, "figures.colors (or palette)"))

    def label(self, key: str) -> str:
        return str(need(self.labels, key, "figures.labels"))

    def row(self, controller: str, map_name: str) -> Row:
        for r in self.rows:
            if (r.controller, r.map) == (controller, map_name):
                return r
        known = [(r.controller, r.map) for r in self.rows]
        raise FigureError(f"row (controller={controller!r}, map={map_name!r}) has no entry in figures.rows; "
                          f"allowed: {known}")

    def rows_of(self, pairs: Iterable[Sequence[str]]) -> list[Row]:
        """The styled rows of an experiment's `rows: [[controller, map], ...]`."""
        return [self.row(str(c), str(m)) for c, m in pairs]


def new_figure(style: Style, size: tuple[float, float], nrows: int = 1, ncols: int = 1,
               **subplots: Any) -> tuple[Figure, np.ndarray]:
    """A Figure on an Agg canvas and its axes as a 2-D array (nrows, ncols)."""
    fig = Figure(figsize=size, dpi=style.dpi, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **subplots)
    for ax in axes.flat:
        ax.tick_params(labelsize=style.font_size)
        ax.xaxis.label.set_size(style.font_size)
        ax.yaxis.label.set_size(style.font_size)
        ax.title.set_size(style.font_size + 1)
    return fig, axes


def outside_legend(fig: Figure, ax: Any, style: Style, where: str = "lower center", ncols: int = 2) -> Any:
    """One legend of `ax` (an Axes or a list of them) outside the axes, so it never hides data;
    constrained layout makes room for it."""
    handles, labels = [], []
    for a in ax if isinstance(ax, (list, tuple)) else [ax]:
        h, lab = a.get_legend_handles_labels()
        handles += h
        labels += lab
    return fig.legend(handles, labels, loc=f"outside {where}", ncols=ncols, fontsize=style.font_size - 1,
                      frameon=False)


def save(fig: Figure, outputs: Sequence[str | Path]) -> list[Path]:
    """Write `fig` to each path in the format its suffix names (png or pdf).

    Each file is written to a temporary name in the same directory and renamed into place,
    so a killed job never leaves a half-written figure that looks finished. PDFs carry no
    creation date, so the same data give the same bytes.
    """
    if not outputs:
        raise FigureError("no output paths given; pass at least one .png or .pdf path")
    written = []
    for out in outputs:
        out = Path(out)
        fmt = out.suffix.lstrip(".").lower()
        if fmt not in FORMATS:
            raise FigureError(f"output {str(out)!r}: format {fmt!r} unsupported; allowed: {list(FORMATS)}")
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.stem}.{os.getpid()}.tmp.{fmt}")
        meta = {"CreationDate": None} if fmt == "pdf" else None
        try:
            fig.savefig(tmp, format=fmt, metadata=meta)
            os.replace(tmp, out)
        finally:
            if tmp.exists():
                tmp.unlink()
        written.append(out)
    return written


def check_columns(table: pa.Table, columns: Iterable[str], what: str) -> None:
    missing = [c for c in columns if c not in table.column_names]
    if missing:
        raise FigureError(f"{what} lacks columns {missing}; it must follow g2p.artifacts.schema")


def select(table: pa.Table, **equal: Any) -> pa.Table:
    """Rows whose columns equal the given values, e.g. select(m, controller="open")."""
    check_columns(table, equal, "table")
    mask = None
    for col, value in equal.items():
        m = pc.equal(table[col], pa.scalar(value, type=table.schema.field(col).type))
        mask = m if mask is None else pc.and_(mask, m)
    return table if mask is None else table.filter(mask)


@dataclass(frozen=True)
class Errors:
    """Errors of the runs that finished (diverged runs dropped) and how many diverged."""

    values: np.ndarray
    n_diverged: int

    @property
    def n(self) -> int:
        return int(self.values.size)

    @property
    def total(self) -> int:
        return self.n + self.n_diverged

    def mean_sd(self) -> tuple[float, float]:
        """Mean and sample sd (ddof=1) of the finished runs; NaN where undefined (n < 1, n < 2)."""
        mean = float(self.values.mean()) if self.n else float("nan")
        sd = float(self.values.std(ddof=1)) if self.n > 1 else float("nan")
        return mean, sd


def errors(metrics: pa.Table, column: str = S.ERROR) -> Errors:
    """Split a metrics table into finished runs' `column` values and a diverged count.

    A run that did not diverge must have a finite value: a NaN there means a broken metrics
    stage, and averaging around it would hide that, so it raises.
    """
    check_columns(metrics, (column, S.DIVERGED), "metrics table")
    div = metrics[S.DIVERGED].to_numpy(zero_copy_only=False).astype(bool)
    vals = metrics[column].to_numpy(zero_copy_only=False).astype(float)
    bad = ~div & ~np.isfinite(vals)
    if bad.any():
        keys = [c for c in S.RUN_KEYS if c in metrics.column_names]
        first = {k: metrics[k][int(np.flatnonzero(bad)[0])].as_py() for k in keys}
        raise FigureError(f"{int(bad.sum())} run(s) not marked diverged have a non-finite {column}, e.g. {first}")
    return Errors(vals[~div], int(div.sum()))


def extrapolating(metrics: pa.Table, mark_above: float) -> int:
    """Finished runs whose commanded velocity left the map's training range on more than
    `mark_above` of their steps (metric outside_training): there the map extrapolates."""
    check_columns(metrics, (S.OUTSIDE_TRAINING, S.DIVERGED), "metrics table")
    out = metrics[S.OUTSIDE_TRAINING].to_numpy(zero_copy_only=False).astype(float) > mark_above
    return int((out & ~metrics[S.DIVERGED].to_numpy(zero_copy_only=False).astype(bool)).sum())


def extrapolation_key(mark_above: float) -> str:
    """The legend words for an extrapolation mark (two lines: one would run past a two-column legend's edge)."""
    return f"commanding velocities outside the map's training range\non > {mark_above:.0%} of their steps"


def check_mark(mark_above: float | None) -> None:
    if mark_above is not None and not 0.0 <= mark_above <= 1.0:
        raise FigureError(f"config key figures.extrapolation_mark={mark_above!r}; allowed: a fraction in [0, 1]")


def diverged_note(e: Errors) -> str:
    """Legend suffix counting diverged runs: '' when none did."""
    return f" ({e.n_diverged} of {e.total} diverged)" if e.n_diverged else ""


def to_rad(values: Any, units: str, where: str) -> np.ndarray:
    """Published values in `units` ('deg' or 'rad') as rad."""
    arr = np.asarray(values, dtype=float)
    if units == "deg":
        return np.deg2rad(arr)
    if units == "rad":
        return arr
    raise FigureError(f"config key {where}.units: {units!r}; allowed: {list(UNITS)}")


def unique(table: pa.Table, column: str) -> list[Any]:
    """Sorted distinct values of a column."""
    return sorted(pc.unique(table[column]).to_pylist())
