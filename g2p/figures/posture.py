"""Holding a posture under a weight (experiment 4): angle traces and chassis height.

Whether the leg collapsed is the metrics table's verdict (compute_metrics: `below_standing`,
`collapsed`, `diverged`), not recomputed here; the figure draws the standing height that
verdict was measured against (the final chassis z plus `below_standing`) and the threshold
`collapse_drop` below it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure

from g2p.artifacts import schema as S
from g2p.figures.common import LEARNER, FigureError, Style, new_figure, outside_legend, save, select
from g2p.figures.evaluation import CHASSIS_LABELS, _angle_panels, _one_run, _panel_size, _runs_of_trial


def collapse_verdicts(metrics: pa.Table, trial: int, learner: int | None = None) -> dict[str, tuple[str, float]]:
    """Per controller: ('collapsed' | 'held' | 'diverged', below_standing in m) from the metrics
    rows of `trial` (and `learner`, when the table has learners)."""
    keys = {S.TRIAL: int(trial)}
    if learner is not None and LEARNER in metrics.column_names:
        keys[LEARNER] = int(learner)
    out = {}
    for ctrl in ("open", "closed"):
        rows = select(metrics, **keys, controller=ctrl)
        if rows.num_rows != 1:
            raise FigureError(f"metrics hold {rows.num_rows} rows for {keys} controller={ctrl!r}; expected one")
        r = rows.to_pylist()[0]
        below = float(r[S.BELOW_STANDING]) if r[S.BELOW_STANDING] is not None else float("nan")
        if r[S.DIVERGED] or not np.isfinite(below):
            out[ctrl] = ("diverged", below)
        else:
            out[ctrl] = ("collapsed" if r[S.COLLAPSED] else "held", below)
    return out


def _shade_phases(axes, durations: Sequence[float], style: Style) -> None:
    """Shade every phase of the posture task but the last (the final posture, held under the
    weight); `durations` are the task's phase durations (s)."""
    if len(durations) < 2:
        return
    end = float(np.sum(durations[:-1]))
    for i, ax in enumerate(axes):
        ax.axvspan(0.0, end, color=style.color("collapse"), alpha=style.sd_alpha, lw=0, gid="earlier phases",
                   label=f"0-{end:g} s: the task's first posture, before the final one" if i == 0 else "_nolegend_")


def posture_under_weight(raw: pa.Table, metrics: pa.Table, trial: int, collapse_drop: float, style: Style,
                         out: Sequence[str | Path], title: str = "", phases: Sequence[float] = (),
                         learner: int | None = None) -> Figure:
    """Desired vs open- vs closed-loop angles and the chassis height under the weight, with the
    metrics' verdict per loop, the standing height it was measured against and the collapse
    threshold (`collapse_drop` below it) drawn in; the task's phases before the last (durations
    `phases`, s) are shaded."""
    if not collapse_drop > 0:
        raise FigureError(f"collapse_drop={collapse_drop!r} m must be > 0")
    rows = _runs_of_trial(raw, trial)
    runs = {c: _one_run(rows, c) for c in ("open", "closed")}
    verdict = collapse_verdicts(metrics, trial, learner)
    final_z = {c: float(run[S.CHASSIS[1]].to_numpy()[-1]) for c, run in runs.items()}
    standing = [final_z[c] + verdict[c][1] for c in runs if np.isfinite(final_z[c] + verdict[c][1])]
    if not standing:
        raise FigureError(f"posture trial {trial}: both runs diverged, no standing height to draw")
    standing_z = standing[0]
    fig, axes = new_figure(style, _panel_size(style, 1), len(S.Q) + 1, 1, sharex=True)
    axes = axes[:, 0]
    _angle_panels(axes[: len(S.Q)], runs, style,
                  suffix={c: f"; {verdict[c][0]} (final z {final_z[c]:.3f} m)" for c in runs})
    _shade_phases(axes, phases, style)
    ax = axes[-1]
    for ctrl, run in runs.items():
        ax.plot(run[S.TIMESTAMP].to_numpy(), run[S.CHASSIS[1]].to_numpy(), color=style.color(ctrl),
                lw=style.line_width, label="_nolegend_", gid=f"chassis {ctrl}")
    ax.axhline(standing_z, color=style.color("collapse"), ls=":", lw=style.line_width,
               label=f"standing at the final posture ({standing_z:.3f} m)")
    ax.axhline(standing_z - collapse_drop, color=style.color("collapse"), ls="--", lw=style.line_width,
               label=f"collapse threshold ({collapse_drop:g} m lower)")
    ax.set_ylabel(CHASSIS_LABELS[S.CHASSIS[1]])
    ax.set_xlabel("time (s)")
    if title:
        fig.suptitle(title, fontsize=style.font_size + 1)
    outside_legend(fig, [axes[0], ax], style, ncols=2)
    save(fig, out)
    return fig
