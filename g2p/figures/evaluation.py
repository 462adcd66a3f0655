"""Figures of the evaluation experiments (map "main", refinement 0): paper figs. 3-8, 10, PI sweep.

Every function takes tables following g2p.artifacts.schema, the style, and the output paths
(PNG and/or PDF); it saves the figure and returns it so callers and tests can read back what
was drawn. Errors are in rad; diverged runs are never averaged, only counted in the legend or
next to their bar or point.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure

from g2p.analysis.tables import metrics_from_frames
from g2p.artifacts import schema as S
from g2p.control import CONTROLLERS
from g2p.figures.common import (
    Errors,
    FigureError,
    Style,
    check_columns,
    check_mark,
    diverged_note,
    errors,
    extrapolating,
    extrapolation_key,
    need,
    new_figure,
    outside_legend,
    save,
    select,
    to_rad,
    unique,
)

ERROR_LABEL = "error (rad)"
JOINT_LABELS = {"q_hip": "hip angle (rad)", "q_knee": "knee angle (rad)"}
CHASSIS_LABELS = {"chassis_x": "chassis x (m)", "chassis_z": "chassis height z (m)"}


def _loop(metrics: pa.Table, controller: str) -> pa.Table:
    """Runs of one controller; the closed loop only at its default condition ("")."""
    if controller not in CONTROLLERS:
        raise FigureError(f"controller {controller!r}; allowed: {list(CONTROLLERS)}")
    sel = select(metrics, controller=controller)
    return select(sel, condition="") if controller == "closed" else sel


def error_vs_period(metrics: pa.Table, periods: Mapping[int, float], published: Mapping[str, Any] | None,
                    style: Style, out: Sequence[str | Path], title: str = "") -> Figure:
    """Paper fig. 6: error against cycle period, beside the published physical-system curve.
    `periods` maps trial -> cycle period (s). Each period's point is the mean over the maps
    (learners) whose run there finished; with several maps each map's own error is a thin dot."""
    fig, axes = new_figure(style, style.size("error_vs_period"))
    ax = axes[0, 0]
    for ctrl in CONTROLLERS:
        runs = _loop(metrics, ctrl)
        ok = runs.filter(pa.array(~runs[S.DIVERGED].to_numpy(zero_copy_only=False).astype(bool)))
        trials = ok[S.TRIAL].to_numpy()
        missing = sorted(set(trials.tolist()) - set(periods))
        if missing:
            raise FigureError(f"trials {missing} have no cycle period; periods are known for trials {sorted(periods)}")
        x = np.array([periods[int(t)] for t in trials], dtype=float)
        y = ok[S.ERROR].to_numpy()
        n_maps = len(unique(runs, S.LEARNER)) if S.LEARNER in runs.column_names else 1
        if n_maps > 1:
            ax.plot(x, y, "o", color=style.color(ctrl), alpha=style.thin_alpha, ms=style.marker_size / 2, mew=0,
                    label=f"sim {style.label(ctrl)}, each map")
        px = np.unique(x)  # a period's mean: every finished run at it (one per map)
        mean = np.array([y[x == v].mean() for v in px])
        note = diverged_note(errors(runs))
        label = f"sim {style.label(ctrl)}" + (f", mean of {n_maps} maps" if n_maps > 1 else "") + note
        ax.plot(px, mean, "o-", color=style.color(ctrl), lw=style.line_width, ms=style.marker_size, label=label)
    if published is not None:
        phys = need(published, "physical", "reference")
        curve = need(phys, "cycle_period", "reference.physical")
        px = np.asarray(need(curve, "period", "reference.physical.cycle_period"), dtype=float)
        for ctrl in CONTROLLERS:
            py = to_rad(need(curve, ctrl, "reference.physical.cycle_period"), phys["units"], "reference.physical")
            if py.shape != px.shape:
                raise FigureError(f"reference.physical.cycle_period.{ctrl} has {py.size} values for {px.size} periods")
            ax.plot(px, py, "s--", color=style.color(ctrl), lw=style.line_width, ms=style.marker_size,
                    mfc="none", label=f"phys {style.label(ctrl)} (published)")
    ax.set_xlabel("cycle period (s)")
    ax.set_ylabel(ERROR_LABEL)
    ax.set_ylim(bottom=0)
    outside_legend(fig, ax, style)
    if title:
        ax.set_title(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig


def _runs_of_trial(raw: pa.Table, trial: int) -> pa.Table:
    check_columns(raw, S.RAW_SCHEMA.names, "raw frame log")
    rows = select(raw, trial=int(trial))
    if rows.num_rows == 0:
        raise FigureError(f"trial {trial} is not in the raw log; trials present: {unique(raw, S.TRIAL)}")
    return rows


def _one_run(rows: pa.Table, controller: str, condition: str = "") -> pa.Table:
    run = select(rows, controller=controller, condition=condition)
    if run.num_rows == 0:
        have = sorted({(c, k) for c, k in zip(rows[S.CONTROLLER].to_pylist(), rows[S.CONDITION].to_pylist())})
        raise FigureError(f"no {controller} run with condition {condition!r}; runs present: {have}")
    if int(np.sum(run[S.FRAME_INDEX].to_numpy() == 0)) != 1:
        raise FigureError(f"{controller} run with condition {condition!r} appears more than once in this trial")
    return run.sort_by(S.FRAME_INDEX)


def _panel_size(style: Style, extra_panels: int) -> tuple[float, float]:
    """The sample-run size, taller by `figures.sizes.height_per_panel` per extra panel."""
    w, h = style.size("sample_run")
    return w, h + extra_panels * float(need(style.sizes, "height_per_panel", "figures.sizes"))


def _run_label(style: Style, controller: str, run: pa.Table) -> str:
    m = metrics_from_frames(run)
    if bool(m[S.DIVERGED][0].as_py()):
        return f"{style.label(controller)} (diverged)"
    return f"{style.label(controller)}, error {m[S.ERROR][0].as_py():.3f} rad"


def _angle_panels(axes: np.ndarray, runs: dict[str, pa.Table], style: Style,
                  suffix: dict[str, str] | None = None) -> None:
    """Desired (from the open-loop run) and each run's actual angle, one panel per joint; the
    legend label of each run gets `suffix[controller]` appended."""
    t_des = runs["open"][S.TIMESTAMP].to_numpy()
    for ax, q_des, q in zip(axes, S.Q_DES, S.Q):
        # On top and dashed, so the closed loop (which tracks it closely) does not hide it.
        ax.plot(t_des, runs["open"][q_des].to_numpy(), color=style.color("desired"), lw=style.line_width, ls="--",
                zorder=3, label=style.label("desired"))
        for ctrl, run in runs.items():
            ax.plot(run[S.TIMESTAMP].to_numpy(), run[q].to_numpy(), color=style.color(ctrl),
                    lw=style.line_width, label=_run_label(style, ctrl, run) + (suffix or {}).get(ctrl, ""))
        ax.set_ylabel(JOINT_LABELS[q])


def sample_run(raw: pa.Table, trial: int, style: Style, out: Sequence[str | Path], title: str = "",
               chassis: Sequence[str] = (), condition: str = "") -> Figure:
    """Paper figs. 4, 5, 7, 8: desired vs open- vs closed-loop angles of one trial over time,
    with one extra panel per chassis signal in `chassis` (e.g. chassis_x on the gantry)."""
    bad = [c for c in chassis if c not in S.CHASSIS]
    if bad:
        raise FigureError(f"chassis panels {bad} unknown; allowed: {list(S.CHASSIS)}")
    rows = _runs_of_trial(raw, trial)
    runs = {"open": _one_run(rows, "open"), "closed": _one_run(rows, "closed", condition)}
    fig, axes = new_figure(style, _panel_size(style, len(chassis)), len(S.Q) + len(chassis), 1, sharex=True)
    axes = axes[:, 0]
    _angle_panels(axes[: len(S.Q)], runs, style)
    for ax, col in zip(axes[len(S.Q):], chassis):
        for ctrl, run in runs.items():
            ax.plot(run[S.TIMESTAMP].to_numpy(), run[col].to_numpy(), color=style.color(ctrl), lw=style.line_width,
                    label=style.label(ctrl))
        ax.set_ylabel(CHASSIS_LABELS[col])
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title, fontsize=style.font_size + 1)
    outside_legend(fig, axes[0], style, ncols=3)
    save(fig, out)
    return fig


def _bar_errors(e: Errors) -> tuple[float, float]:
    mean, sd = e.mean_sd()
    # With one run there is no spread to show; a zero-length bar is drawn rather than NaN.
    return mean, (0.0 if np.isnan(sd) else sd)


def across_tasks(metrics: Mapping[str, pa.Table], labels: Mapping[str, str], style: Style,
                 out: Sequence[str | Path], published: Mapping[str, Any] | None = None,
                 refinement: pa.Table | None = None, refinement_label: str = "",
                 refinement_rows: Mapping[str, str] | None = None, show_physical: bool = True,
                 show_published_simulation: bool = True, title: str = "") -> Figure:
    """Paper fig. 3: mean ± sd error of open and closed loop per experiment.

    `metrics` maps experiment -> its metrics table (drawn in the order of `labels`); the
    optional refinement group is the last refinement of `refinement`, one bar per controller
    run with the map `refinement_rows[controller]`. Published physical-system bars (hatched)
    and published simulation means (markers) sit beside the simulation bars where known.
    """
    groups: list[tuple[str, str | None, dict[str, Errors]]] = []
    for name, label in labels.items():
        if name not in metrics:
            continue
        groups.append((label, name, {c: errors(_loop(metrics[name], c)) for c in CONTROLLERS}))
    if refinement is not None:
        if not refinement_rows or any(c not in refinement_rows for c in CONTROLLERS):
            raise FigureError(f"a refinement group needs refinement_rows {{controller: map}} for {list(CONTROLLERS)}, "
                              f"got {refinement_rows!r}")
        last = max(unique(refinement, S.REFINEMENT))
        at_last = select(refinement, refinement=int(last))
        groups.append((refinement_label or f"refinement {last}", None,
                       {c: errors(select(at_last, controller=c, map=refinement_rows[c])) for c in CONTROLLERS}))
    if not groups:
        raise FigureError(f"no experiment to draw: labels name {list(labels)}, metrics hold {list(metrics)}")
    phys = (published or {}).get("physical", {}) if show_physical else {}
    phys_ms = phys.get("mean_sd", {})
    with_phys = any(name in phys_ms.get(c, {}) for _, name, _ in groups for c in CONTROLLERS)
    series = [("sim", c) for c in CONTROLLERS] + ([("phys", c) for c in CONTROLLERS] if with_phys else [])
    width = 0.8 / len(series)
    fig, axes = new_figure(style, style.size("across_tasks"))
    ax = axes[0, 0]
    x = np.arange(len(groups), dtype=float)
    for k, (src, ctrl) in enumerate(series):
        pos = x - 0.4 + width * (k + 0.5)
        heights, sds = np.full(len(groups), np.nan), np.full(len(groups), np.nan)
        for g, (_, name, errs) in enumerate(groups):
            if src == "sim":
                heights[g], sds[g] = _bar_errors(errs[ctrl])
            elif name in phys_ms.get(ctrl, {}):
                heights[g], sds[g] = to_rad(phys_ms[ctrl][name], phys["units"], "reference.physical")
        kw = {"color": style.color(ctrl)} if src == "sim" else {
            "facecolor": "none", "edgecolor": style.color(ctrl), "hatch": "//"}
        ax.bar(pos, heights, width, yerr=sds, capsize=2, label=f"{src} {style.label(ctrl)}", **kw)
        if src == "sim":
            for g, (_, _, errs) in enumerate(groups):
                if errs[ctrl].n_diverged:
                    ax.annotate(f"{errs[ctrl].n_diverged}/{errs[ctrl].total}\ndiverged", (pos[g], heights[g] if
                                np.isfinite(heights[g]) else 0.0), ha="center", va="bottom",
                                fontsize=style.font_size - 2, xytext=(0, 8), textcoords="offset points")
    sim_pub = (published or {}).get("simulation", {}) if show_published_simulation else {}
    if sim_pub:
        mx, my = [], []
        for k, ctrl in enumerate(CONTROLLERS):
            for g, (_, name, _) in enumerate(groups):
                if name in sim_pub.get("mean", {}).get(ctrl, {}):
                    mx.append(x[g] - 0.4 + width * (k + 0.5))
                    my.append(float(to_rad(sim_pub["mean"][ctrl][name], sim_pub["units"], "reference.simulation")))
        if mx:
            approx = " (approx.)" if sim_pub.get("approximate") else ""
            ax.plot(mx, my, "D", color=style.color("published"), ms=style.marker_size, ls="none",
                    label=f"published sim mean{approx}")
    ax.set_xticks(x, [g[0] for g in groups])
    ax.set_ylabel(f"{ERROR_LABEL}, bars: mean ± sd")
    ax.set_ylim(bottom=0)
    outside_legend(fig, ax, style, ncols=3)
    if title:
        ax.set_title(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig


def _error_vs_condition(metrics: pa.Table, x_of_value, xlabel: str, style: Style, out: Sequence[str | Path],
                        title: str, log_y: bool = False, mark_above: float | None = None) -> Figure:
    """Closed-loop mean ± sd error per sweep value, with the open loop of the same tasks as a
    reference band in the open-loop colour (mean: dashed line; mean ± sd: dotted lines). With
    `mark_above`, an x over each value's mean where some of its runs commanded velocities outside
    the map's training range on more than that fraction of their steps, and their count."""
    check_mark(mark_above)
    closed = select(metrics, controller="closed")
    values = unique(closed, S.CONDITION_VALUE)
    if not values or any(not np.isfinite(v) for v in values):
        raise FigureError(f"closed-loop runs need finite condition_value sweep values, got {values}")
    stats = [errors(select(closed, condition_value=float(v))) for v in values]
    ms = np.array([s.mean_sd() for s in stats])
    x = np.array([x_of_value(v) for v in values], dtype=float)
    n_div = sum(s.n_diverged for s in stats)
    total = sum(s.total for s in stats)
    fig, axes = new_figure(style, style.size("error_vs_condition"))
    ax = axes[0, 0]
    note = f" ({n_div} of {total} diverged)" if n_div else ""
    ax.errorbar(x, ms[:, 0], yerr=np.nan_to_num(ms[:, 1]), fmt="o-", color=style.color("closed"), capsize=3,
                lw=style.line_width, ms=style.marker_size, label=f"{style.label('closed')} mean ± sd{note}")
    for xi, s, m in zip(x, stats, ms[:, 0]):
        if s.n_diverged:
            ax.annotate(f"{s.n_diverged}/{s.total} div.", (xi, m if np.isfinite(m) else 0.0), xytext=(0, 8),
                        textcoords="offset points", ha="center", fontsize=style.font_size - 2)
    if mark_above is not None:
        n_out = [extrapolating(select(closed, condition_value=float(v)), mark_above) for v in values]
        hit = [i for i, k in enumerate(n_out) if k and np.isfinite(ms[i, 0])]
        if hit:
            ax.plot(x[hit], ms[hit, 0], "x", color="0.2", ms=style.marker_size * 1.6, mew=style.line_width,
                    ls="none", gid="extrapolation", label=f"m/n: m of the point's n runs {extrapolation_key(mark_above)}")
            for i in hit:
                ax.annotate(f"{n_out[i]}/{stats[i].n}", (x[i], ms[i, 0]), xytext=(6, -11), textcoords="offset points",
                            ha="left", fontsize=style.font_size - 2)  # beside the error bar, not on it
    ol = errors(select(metrics, controller="open"))
    ol_mean, ol_sd = ol.mean_sd()
    color = style.color("open")
    ax.axhline(ol_mean, color=color, ls="--", lw=style.line_width,
               label=f"{style.label('open')} mean ± sd{diverged_note(ol)}")
    if np.isfinite(ol_sd):
        for y in (ol_mean - ol_sd, ol_mean + ol_sd):
            ax.axhline(y, color=color, ls=":", lw=style.line_width)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ERROR_LABEL)
    if log_y:
        ax.set_yscale("log")
    else:
        # Room above the open-loop reference band, which otherwise sits on the frame.
        ax.set_ylim(0, 1.1 * np.nanmax([ol_mean + np.nan_to_num(ol_sd), *(ms[:, 0] + np.nan_to_num(ms[:, 1]))]))
    outside_legend(fig, ax, style, ncols=1)  # one entry a line: the extrapolation key is long
    if title:
        ax.set_title(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig


def error_vs_delay(metrics: pa.Table, dt: float, style: Style, out: Sequence[str | Path], title: str = "",
                   mark_above: float | None = None) -> Figure:
    """Paper fig. 10: closed-loop error per feedback delay (condition_value steps, drawn in ms
    with the physics step `dt` in s), the open loop as the reference."""
    if not dt > 0:
        raise FigureError(f"timestep dt={dt!r} s must be > 0")
    ms_per_step = 1000.0 * float(dt)
    return _error_vs_condition(metrics, lambda v: v * ms_per_step, "feedback delay (ms)", style, out, title,
                               mark_above=mark_above)


def pi_sensitivity(metrics: pa.Table, style: Style, out: Sequence[str | Path], title: str = "",
                   log_y: bool = False, mark_above: float | None = None) -> Figure:
    """Closed-loop error per PI gain exponent k (gains (P, I) × 2^k), the open loop as reference."""
    return _error_vs_condition(metrics, float, "gain exponent k (P, I gains × 2^k)", style, out, title, log_y,
                               mark_above)
