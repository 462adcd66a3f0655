"""Per-run metrics computed from raw frame logs alone (the compute_metrics stage)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_meta, read_table, write_text

# The raw-log columns the metrics read (activations and commands are not needed).
METRIC_INPUTS = list(S.RUN_KEYS) + [S.FRAME_INDEX, *S.Q_DES, *S.Q, *S.CHASSIS, S.DIVERGED, S.DIVERGENCE_REASON]


def run_boundaries(table: pa.Table) -> np.ndarray:
    """Start offsets of each run (a run's frames are contiguous and start at frame_index 0)."""
    fi = table[S.FRAME_INDEX].to_numpy()
    starts = np.flatnonzero(fi == 0)
    return np.append(starts, len(fi))


def metrics_from_frames(table: pa.Table) -> pa.Table:
    """One row per run: RMSE per joint, their mean (the error), forward travel, chassis drop.

    A diverged run keeps NaN metrics and `diverged=True`, so it can be counted, never averaged.
    """
    b = run_boundaries(table)
    starts, ends = b[:-1], b[1:]
    first = pa.array(starts)
    # Run keys are constant within a run: read them at run starts only (not per frame).
    keys = {k: table[k].take(first).to_numpy(zero_copy_only=False) for k in S.RUN_KEYS}
    qd = np.column_stack([table[c].to_numpy().astype(np.float64) for c in S.Q_DES])
    q = np.column_stack([table[c].to_numpy().astype(np.float64) for c in S.Q])
    cx, cz = (table[c].to_numpy().astype(np.float64) for c in S.CHASSIS)
    div = table[S.DIVERGED].take(first).to_numpy(zero_copy_only=False)
    why = table[S.DIVERGENCE_REASON].take(first).to_pylist()
    sq = (qd - q) ** 2
    n = ends - starts
    # Each run is summed on its own (not as differences of one running sum), so two identical
    # runs get identical metrics wherever they sit in the file.
    rmse = np.sqrt(np.add.reduceat(sq, starts, axis=0) / n[:, None])
    diverged = div.astype(bool)
    rmse[diverged] = np.nan
    cols = dict(keys)
    cols[S.RMSE_HIP], cols[S.RMSE_KNEE] = rmse[:, 0], rmse[:, 1]
    cols[S.ERROR] = rmse.mean(axis=1)
    cols[S.N_FRAMES] = n.astype(np.int32)
    cols[S.FORWARD_TRAVEL] = np.where(diverged, np.nan, cx[ends - 1] - cx[starts])
    cols[S.CHASSIS_DROP] = np.where(diverged, np.nan, cz[starts] - cz[ends - 1])
    cols[S.DIVERGED] = diverged
    cols[S.DIVERGENCE_REASON] = np.array([(why[i] or "diverged") if diverged[i] else "" for i in range(len(starts))],
                                         dtype=object)
    return pa.Table.from_pydict(cols, schema=S.METRICS_SCHEMA)


def metrics_from_files(paths: Sequence[str | Path]) -> pa.Table:
    """Metrics of every run in the given raw-log files, in file order."""
    return pa.concat_tables([metrics_from_frames(read_table(p, columns=METRIC_INPUTS)) for p in paths])


def summarize(metrics: pa.Table, by: Sequence[str] = (S.EXPERIMENT, S.CONTROLLER, S.CONDITION, S.MAP, S.REFINEMENT)) -> pa.Table:
    """Mean, sd and count of the error per group, with the number of diverged runs apart."""
    ok = metrics.filter(pc.invert(metrics[S.DIVERGED]))
    g = ok.group_by(list(by)).aggregate([(S.ERROR, "mean"), (S.ERROR, "stddev", pc.VarianceOptions(ddof=1)),
                                         (S.ERROR, "count")])
    dv = metrics.group_by(list(by)).aggregate([(S.DIVERGED, "sum")])
    return dv.join(g, list(by), join_type="left outer").sort_by([(k, "ascending") for k in by])


def write_metrics(raw_paths: Sequence[str | Path], out: str | Path) -> Path:
    """The compute_metrics stage: metrics of every run of an experiment, from its raw logs."""
    from g2p.artifacts.parquet import write_table

    metrics = metrics_from_files(raw_paths)
    metas = [read_meta(p) for p in raw_paths]
    steps = sum(int(m.get("g2p.physics_steps", 0)) for m in metas)
    meta = {"g2p.config_hash": metas[0].get("g2p.config_hash", ""), "g2p.seed": metas[0].get("g2p.seed", ""),
            "g2p.versions": metas[0].get("g2p.versions", "{}"), "g2p.physics_steps": str(steps),
            "g2p.sources": json.dumps([str(p) for p in raw_paths])}
    n_div = int(pc.sum(metrics[S.DIVERGED]).as_py() or 0)
    print(f"{metrics.num_rows} runs, {n_div} diverged, {steps} physics steps")
    return write_table(metrics, out, meta)


def format_summary(metrics: pa.Table, title: str) -> list[str]:
    """Markdown rows: mean ± sd (n) of the error per controller/condition/map/refinement."""
    s = summarize(metrics).to_pylist()
    lines = []
    for r in s:
        cond = r[S.CONDITION] or "-"
        mean, sd = r[f"{S.ERROR}_mean"], r[f"{S.ERROR}_stddev"]
        sd_txt = f"{sd:.4f}" if sd is not None else "n/a"
        mean_txt = f"{mean:.4f}" if mean is not None else "n/a"
        lines.append(f"| {title} | {r[S.CONTROLLER]} | {cond} | {r[S.MAP]} | {r[S.REFINEMENT]} | {mean_txt} ± {sd_txt} "
                     f"| {r[f'{S.ERROR}_count'] or 0} | {r[f'{S.DIVERGED}_sum']} |")
    return lines


def write_summary(cfg: dict, metric_paths: Sequence[str | Path], out: str | Path) -> Path:
    """reports/summary.md: mean ± sd error (rad) per experiment and controller."""
    out = Path(out)
    lines = ["# Tracking error per experiment (rad; mean ± sd over trials)", "",
             "| experiment | controller | condition | map | refinement | error | n | diverged |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    total_steps = 0
    for p in metric_paths:
        name = Path(p).stem
        exp = cfg["experiment"].get(name, {})
        title = f"{exp.get('number', '?')}. {exp.get('title', name)}"
        lines += format_summary(read_table(p), title)
        total_steps += int(read_meta(p).get("g2p.physics_steps", 0))
    lines += ["", f"Physics steps behind these metrics: {total_steps:,}", ""]
    return write_text("\n".join(lines), out)
