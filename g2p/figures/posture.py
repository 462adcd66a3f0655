"""Holding a posture under a weight (experiment 4): angle traces and chassis height.

Whether the leg collapses is read from the chassis height: the leg counts as collapsed when
the chassis ends more than `collapse_drop` below the height it has with the leg at the
final desired posture and its lowest point on the floor. That height comes from the model
itself (forward kinematics of the heavy plant), so it follows any change to the geometry.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure

from g2p.artifacts import schema as S
from g2p.figures.common import FigureError, Style, new_figure, outside_legend, save
from g2p.figures.evaluation import CHASSIS_LABELS, _angle_panels, _one_run, _panel_size, _runs_of_trial
from g2p.plant.standing import standing_chassis_height  # noqa: F401  (re-exported for figures)


def collapse_verdicts(raw: pa.Table, trial: int, standing_z: float, collapse_drop: float) -> dict[str, str]:
    """Per controller: 'collapsed', 'held' or 'diverged', from the final chassis height."""
    rows = _runs_of_trial(raw, trial)
    out = {}
    for ctrl in ("open", "closed"):
        run = _one_run(rows, ctrl)
        z = run[S.CHASSIS[1]].to_numpy()
        if bool(run[S.DIVERGED][0].as_py()) or not np.isfinite(z[-1]):
            out[ctrl] = "diverged"
        else:
            out[ctrl] = "collapsed" if z[-1] < standing_z - collapse_drop else "held"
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


def posture_under_weight(raw: pa.Table, trial: int, standing_z: float, collapse_drop: float, style: Style,
                         out: Sequence[str | Path], title: str = "", phases: Sequence[float] = ()) -> Figure:
    """Desired vs open- vs closed-loop angles and the chassis height under the weight, with the
    standing height and the collapse threshold (standing_z - collapse_drop) drawn in; the task's
    phases before the last (durations `phases`, s) are shaded."""
    if not collapse_drop > 0:
        raise FigureError(f"collapse_drop={collapse_drop!r} m must be > 0")
    rows = _runs_of_trial(raw, trial)
    runs = {c: _one_run(rows, c) for c in ("open", "closed")}
    verdict = collapse_verdicts(raw, trial, standing_z, collapse_drop)
    fig, axes = new_figure(style, _panel_size(style, 1), len(S.Q) + 1, 1, sharex=True)
    axes = axes[:, 0]
    final_z = {c: run[S.CHASSIS[1]].to_numpy()[-1] for c, run in runs.items()}
    _angle_panels(axes[: len(S.Q)], runs, style,
                  suffix={c: f"; {verdict[c]} (final z {final_z[c]:.3f} m)" for c in runs})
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
