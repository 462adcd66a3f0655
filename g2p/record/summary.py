"""The summary recording of one experiment, rebuilt from its metrics table (one row per run).

Evaluation experiments: the error against the trial (timeline `trial`), one line per learner
(main map) and their mean ± sd; learning studies: the error against the refinement (timeline
`refinement`), one line per trial (learner) and their mean ± sd. Rows are (controller, map,
condition) in the palette's colours. Entity paths: `error/<row>/mean`, `error/<row>/sd` (mean - sd,
mean + sd), `error/<row>/<member>_<k>` (member: learner or trial), `info` (a markdown table).
The mean view has a legend; the per-member view has none (hundreds of lines), its colours are the
mean view's.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb

from g2p.analysis.tables import read_metrics, summarize
from g2p.artifacts import schema as S
from g2p.record import settings
from g2p.record.logs import LEARNER, Track
from g2p.record.run import INFO, _tint, layout, row_colours, rrd_stream
from g2p.record.settings import RecordError

TRIAL_TIMELINE = "trial"
REFINEMENT_TIMELINE = "refinement"
ERROR_ROOT = "error"


def _groups(table) -> list[tuple[Track, np.ndarray]]:
    """(label holder, row indices) per (controller, condition, map), in table order."""
    ctrl = table[S.CONTROLLER].to_numpy(zero_copy_only=False).astype(str)
    cond = table[S.CONDITION].to_numpy(zero_copy_only=False).astype(str)
    maps = table[S.MAP].to_numpy(zero_copy_only=False).astype(str)
    seen: dict[tuple[str, str, str], list[int]] = {}
    for i, key in enumerate(zip(ctrl, cond, maps)):
        seen.setdefault(key, []).append(i)
    single = len({k[1] for k in seen}) == 1  # a condition every group shares names nothing
    return [(Track(*k, show_condition=not single), np.array(v)) for k, v in seen.items()]


def _info(cfg: Mapping[str, Any], experiment: str, table, learning: bool, source: Path) -> str:
    exp = cfg["experiment"][experiment]
    if learning:
        refs = sorted(set(table[S.REFINEMENT].to_pylist()))
        ends = pa.array(sorted({refs[0], refs[-1]}), pa.int32())
        table = table.filter(pc.is_in(table[S.REFINEMENT], value_set=ends))
    lines = [f"## {exp['number']}. {exp['title']}: error per {'refinement' if learning else 'trial'}", "",
             "Error: mean over joints of the RMSE (rad); diverged runs are counted apart, never averaged."
             + (" First and last refinement:" if learning else ""), "",
             "| controller | map | condition | refinement | error mean ± sd | n | diverged |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in summarize(table).to_pylist():
        mean, sd = r[f"{S.ERROR}_mean"], r[f"{S.ERROR}_stddev"]
        txt = "n/a" if mean is None else f"{mean:.4f} ± {sd:.4f}" if sd is not None else f"{mean:.4f}"
        lines.append(f"| {r[S.CONTROLLER]} | {r[S.MAP]} | {r[S.CONDITION] or '-'} | {r[S.REFINEMENT]} | {txt} | "
                     f"{r[f'{S.ERROR}_count'] or 0} | {r[f'{S.DIVERGED}_sum']} |")
    lines += ["", f"Rebuilt from `{source}`."]
    return "\n".join(lines)


def record_summary(cfg: Mapping[str, Any], metrics_path: str | Path, experiment: str, out: str | Path) -> Path:
    """Write the summary recording of `experiment` from its metrics Parquet to `out` (.rrd)."""
    settings.check(cfg)
    if experiment not in cfg["experiment"]:
        raise RecordError(f"unknown experiment {experiment!r}; allowed: {sorted(cfg['experiment'])}")
    metrics_path = Path(metrics_path)
    if not metrics_path.exists():
        raise RecordError(f"no metrics for experiment {experiment!r}: {metrics_path} does not exist; run the pipeline "
                          f"for it first")
    table = read_metrics(metrics_path)
    if table.num_rows == 0:
        raise RecordError(f"{metrics_path} has no runs; nothing to summarize")
    names = set(pc.unique(table[S.EXPERIMENT]).to_pylist())
    if names != {experiment}:
        raise RecordError(f"{metrics_path} holds runs of {sorted(names)}, not of {experiment!r}")
    diverged = table[S.DIVERGED].to_numpy(zero_copy_only=False).astype(bool)
    if diverged.all():
        raise RecordError(f"every run of {experiment!r} in {metrics_path} diverged; there is no error to plot")
    learning = cfg["experiment"][experiment]["kind"] == "refinement"
    rc = cfg["record"]
    err = table[S.ERROR].to_numpy(zero_copy_only=False).astype(float)
    trial = table[S.TRIAL].to_numpy().astype(np.int64)
    ref = table[S.REFINEMENT].to_numpy().astype(np.int64)

    if learning:
        x, member, axis, who = ref, trial, REFINEMENT_TIMELINE, "trial"
    else:
        lrn = table[LEARNER].to_numpy().astype(np.int64) if LEARNER in table.column_names else np.zeros_like(trial)
        x, member, axis, who = trial, lrn, TRIAL_TIMELINE, "learner"
    st = rc["summary"]
    groups = _groups(table)
    colours = row_colours(cfg, [h for h, _ in groups])

    out = Path(out)
    with rrd_stream(out, f"g2p:{experiment}:summary") as rec:
        mean_paths, member_paths = [], []
        for (holder, rows), colour in zip(groups, colours):
            ok = rows[~diverged[rows]]
            if ok.size == 0:
                continue  # every run of this group diverged: the info table counts them
            xs = np.unique(x[ok])
            vals = [err[ok][x[ok] == v] for v in xs]
            means, sds = np.array([v.mean() for v in vals]), np.array([v.std() for v in vals])
            idx = [rr.TimeColumn(axis, sequence=xs)]
            path = f"{ERROR_ROOT}/{holder.slug}/mean"
            rec.log(path, rr.SeriesLines(names=[holder.label], colors=[colour], widths=[float(st["mean_width"])]),
                    static=True)
            rec.log(path, rr.SeriesPoints(names=[holder.label], colors=[colour]), static=True)
            rec.send_columns(path, idx, rr.Scalars.columns(scalars=means))
            band = _tint(colour, float(st["sd_tint"]))
            spath = f"{ERROR_ROOT}/{holder.slug}/sd"
            rec.log(spath, rr.SeriesLines(names=[f"{holder.label} ± sd"] * 2, colors=[band] * 2), static=True)
            rec.send_columns(spath, idx, rr.Scalars.columns(scalars=np.column_stack([means - sds, means + sds])))
            mean_paths += [path, spath]
            thin = _tint(colour, float(st["member_tint"]))
            for k in np.unique(member[ok]):
                sel = ok[member[ok] == k]
                sel = sel[np.argsort(x[sel])]
                mpath = f"{ERROR_ROOT}/{holder.slug}/{who}_{k}"
                rec.log(mpath, rr.SeriesLines(names=[f"{holder.label} {who} {k}"], colors=[thin]), static=True)
                rec.send_columns(mpath, [rr.TimeColumn(axis, sequence=x[sel])], rr.Scalars.columns(scalars=err[sel]))
                member_paths.append(mpath)
        rec.log(INFO, rr.TextDocument(_info(cfg, experiment, table, learning, metrics_path),
                                      media_type=rr.MediaType.MARKDOWN), static=True)
        views = [rrb.TimeSeriesView(origin=f"/{ERROR_ROOT}", contents=[f"+ /{p}" for p in mean_paths],
                                    name=f"error (rad) per {axis}: mean ± sd over {who}s",
                                    plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop)),
                 rrb.TimeSeriesView(origin=f"/{ERROR_ROOT}", contents=[f"+ /{p}" for p in member_paths],
                                    name=f"error (rad) per {axis}, every {who} (colours as on the left)",
                                    plot_legend=rrb.PlotLegend(visible=False))]
        bp = layout(rrb.Vertical(rrb.Horizontal(*views), rrb.TextDocumentView(origin=f"/{INFO}", name="summary"),
                                 row_shares=[3, 2]), axis)
        rec.send_blueprint(bp, make_active=True, make_default=True)
    return out
