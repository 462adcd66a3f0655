"""Per-run metrics computed from raw frame logs (the compute_metrics stage): every metric the
figures and the report use is a column here, computed once.

The experiment's config supplies what the logs do not say: each trial's task period, the hold
window and collapse threshold of a posture experiment, and the plant that defines standing.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import corrupt, read_meta, read_row_groups, read_table, write_text
from g2p.artifacts.runs import RUN_ID, iter_shared, layout

# The raw-log columns the metrics read (activations and commands are not needed).
METRIC_INPUTS = list(S.RUN_KEYS) + [S.FRAME_INDEX, *S.Q_DES, *S.Q, *S.CHASSIS, S.QD_CMD_OUTSIDE, S.DIVERGED,
                                     S.DIVERGENCE_REASON]


def run_boundaries(table: pa.Table) -> np.ndarray:
    """Start offsets of each run (a run's frames are contiguous and start at frame_index 0)."""
    fi = table[S.FRAME_INDEX].to_numpy()
    starts = np.flatnonzero(fi == 0)
    return np.append(starts, len(fi))


class BadFrames(ValueError):
    """Raw frames no simulation writes (the message names the run and what is wrong)."""


def _check_frames(table: pa.Table, starts: np.ndarray, ends: np.ndarray, q: np.ndarray, qd: np.ndarray,
                  chassis: Sequence[np.ndarray], diverged: np.ndarray, cfg: dict | None, name: str | None) -> None:
    """What the simulation guarantees of its log, so that a damaged log is refused, never averaged:
    each run's frames numbered 0..n-1 in order, and a run
    not marked diverged finite everywhere with its hinge angles within the joint range plus
    `plant.joint_range_margin` (the simulation flags a run beyond it diverged: `spec.simulation_options`)."""
    fi = table[S.FRAME_INDEX].to_numpy()
    n = ends - starts
    if fi.size and fi[0] != 0:
        raise BadFrames(f"row 0: frame_index {int(fi[0])} where 0 was due (each run's frames are numbered 0..n-1 in "
                        f"order: a frame is missing, repeated or out of place)")
    want = np.arange(fi.size) - np.repeat(starts, n)
    bad = np.flatnonzero(fi != want)
    if bad.size:
        i = int(bad[0])
        raise BadFrames(f"row {i}: frame_index {int(fi[i])} where {int(want[i])} was due (each run's frames are "
                        f"numbered 0..n-1 in order: a frame is missing, repeated or out of place)")
    run_of = np.repeat(np.arange(starts.size), n)
    live = ~diverged[run_of]
    signals = np.column_stack([qd, q, *chassis])
    nonfinite = np.flatnonzero(live & ~np.all(np.isfinite(signals), axis=1))
    if nonfinite.size:
        raise BadFrames(f"{_run_text(table, starts[run_of[nonfinite[0]]])}: a non-finite signal at frame "
                        f"{int(fi[nonfinite[0]])} of a run not marked diverged")
    if cfg is None:
        return
    from g2p.plant import Leg

    margin = float(cfg["plant"]["joint_range_margin"])
    plants = table[S.PLANT].take(pa.array(starts)).to_pylist()
    for variant in set(plants):
        leg = Leg.load(variant, cfg["plant"])
        rng = leg.joint_limits
        mine = live & np.isin(run_of, np.flatnonzero(np.asarray(plants) == variant))
        # The bounds the simulation flagged against, rounded as the log rounds the angles (to
        # nearest, so monotonic): an angle within them in float64 is within them as logged.
        lo, hi = (bound.astype(S.SIGNAL_TYPE.to_pandas_dtype()) for bound in leg.valid_range(margin))
        out = np.flatnonzero(mine & np.any((q < lo) | (q > hi), axis=1))
        if out.size:
            r = out[0]
            raise BadFrames(f"{_run_text(table, starts[run_of[r]])}: hinge angles {q[r].tolist()} rad at frame "
                            f"{int(fi[r])} lie beyond the joint range {rng.tolist()} + plant.joint_range_margin "
                            f"{margin:g} in a run not marked diverged")


def _run_text(table: pa.Table, start: int) -> str:
    keys = {k: table[k][int(start)].as_py() for k in (S.EXPERIMENT, S.LEARNER, S.TRIAL, S.CONTROLLER, S.CONDITION,
                                                       S.MAP, S.REFINEMENT) if k in table.column_names}
    return "run " + ", ".join(f"{k}={v!r}" for k, v in keys.items())


def metrics_from_frames(table: pa.Table, cfg: dict | None = None, name: str | None = None) -> pa.Table:
    """One row per run: RMSE per joint, their mean (the error), forward travel, chassis drop, the
    fraction of frames whose commanded velocity lay outside the map's training range, and,
    given the experiment's config, its task period, hold-phase error and depth below standing.

    A diverged run keeps NaN metrics and `diverged=True`, so it can be counted, never averaged.
    Frames no simulation writes raise BadFrames (`_check_frames`).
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
    _check_frames(table, starts, ends, q, qd, (cx, cz), div.astype(bool), cfg, name)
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
    outside = table[S.QD_CMD_OUTSIDE].to_numpy(zero_copy_only=False).astype(np.float64)
    cols[S.OUTSIDE_TRAINING] = np.add.reduceat(outside, starts) / n
    extra = _experiment_metrics(cfg, name, cols, qd, q, cz, starts, ends, diverged)
    cols.update(extra)
    cols[S.DIVERGED] = diverged
    cols[S.DIVERGENCE_REASON] = np.array([(why[i] or "diverged") if diverged[i] else "" for i in range(len(starts))],
                                         dtype=object)
    return pa.Table.from_pydict(cols, schema=S.METRICS_SCHEMA)


def _experiment_metrics(cfg: dict | None, name: str | None, cols: dict, qd: np.ndarray, q: np.ndarray, cz: np.ndarray,
                        starts: np.ndarray, ends: np.ndarray, diverged: np.ndarray) -> dict[str, np.ndarray]:
    """task_period, hold_error, below_standing, collapsed (NaN / False where they do not apply)."""
    n = len(starts)
    nan = np.full(n, np.nan)
    out = {S.TASK_PERIOD: nan.copy(), S.HOLD_ERROR: nan.copy(), S.BELOW_STANDING: nan.copy(),
           S.COLLAPSED: np.zeros(n, bool)}
    if cfg is None or name is None:
        return out
    from g2p.experiments.spec import task_params
    from g2p.plant import Leg
    from g2p.plant.standing import standing_chassis_height

    exp = cfg["experiment"][name]
    dt = float(cfg["plant"]["timestep"])
    periods = {int(t): task_params(cfg, name, int(t)).get("period", np.nan) for t in set(cols[S.TRIAL].tolist())}
    out[S.TASK_PERIOD] = np.array([float(periods[int(t)]) for t in cols[S.TRIAL]])
    window = exp.get("hold_window")
    if window is not None:
        keep = max(1, int(round(float(window) / dt)))
        for i, (s, e) in enumerate(zip(starts, ends)):
            if not diverged[i]:
                seg = slice(max(s, e - keep), e)
                out[S.HOLD_ERROR][i] = float(np.sqrt(((qd[seg] - q[seg]) ** 2).mean(axis=0)).mean())
    plant = cfg["plant"]
    # A chassis that cannot move vertically cannot fall below standing (one Leg per variant, not per run).
    falls = {v: Leg.load(v, plant).chassis_slides[1] is not None for v in set(cols[S.PLANT].tolist())}
    for i, e in enumerate(ends):
        variant = str(cols[S.PLANT][i])
        if diverged[i] or not falls[variant]:
            continue
        out[S.BELOW_STANDING][i] = standing_chassis_height(plant, variant, qd[e - 1]) - cz[e - 1]
    drop = exp.get("collapse_drop")
    if drop is not None:
        out[S.COLLAPSED] = np.nan_to_num(out[S.BELOW_STANDING], nan=-np.inf) > float(drop)
    return out


def _check_unique(new: Sequence[pa.Table], path: str | Path, seen: dict[tuple, str]) -> None:
    """Each run once in an experiment's raw logs: `new` holds `path`'s runs, `seen` every earlier
    run's key and file."""
    keys = list(S.RUN_KEYS)
    for part in new:
        for row in zip(*(part[k].to_pylist() for k in keys)):
            key = tuple("nan" if r != r else r for r in row)  # NaN condition values compare equal here
            if key in seen:
                where = "this file" if seen[key] == str(path) else seen[key]
                raise BadFrames(f"run {dict(zip(keys, row))} is logged twice (again in {where}): a run is logged once")
            seen[key] = str(path)


def metrics_from_files(paths: Sequence[str | Path], cfg: dict | None = None, name: str | None = None) -> pa.Table:
    """Metrics of every run in the given raw-log files, in file order (`cfg`, `name`: the
    experiment's config, for the metrics that need it). Files are read a row group at a time, a
    run that spans two groups carried over whole, so memory is bounded by a row group and a run;
    the runs a file shares with another experiment's shard (g2p.artifacts.runs) are read from
    there, one source shard's share at a time."""
    parts: list[pa.Table] = []
    seen: dict[tuple, str] = {}
    for p in paths:
        carry, n0 = None, len(parts)
        try:
            for group in read_row_groups(p, METRIC_INPUTS):
                found = set(pc.unique(group[S.EXPERIMENT]).to_pylist())
                if name is not None and found - {name}:
                    raise BadFrames(f"frames of experiments {sorted(found)} in a raw log of experiment {name!r}")
                frames = group if carry is None else pa.concat_tables([carry, group])
                last = int(run_boundaries(frames)[-2]) if frames.num_rows else 0  # start of the last run
                if last > 0:
                    parts.append(metrics_from_frames(frames.slice(0, last), cfg, name))
                carry = frames.slice(last)
            if carry is not None and carry.num_rows:
                parts.append(metrics_from_frames(carry, cfg, name))
            lay = layout(p)
            if lay is not None:  # the runs it shares with another experiment's shard, in the shard's run order
                parts += [metrics_from_frames(t, cfg, name) for t in iter_shared(p, METRIC_INPUTS, lay=lay)]
                mine = pa.concat_tables(parts[n0:])
                pos = lay.positions(Path(p), list(zip(*(mine[c].to_pylist() for c in RUN_ID))))
                parts[n0:] = [mine.take(pa.array(np.argsort(pos, kind="stable")))]
            _check_unique(parts[n0:], p, seen)
        except BadFrames as exc:
            raise corrupt(p, str(exc)) from exc
    if not parts:
        return S.METRICS_SCHEMA.empty_table()
    return pa.concat_tables(parts)


def read_metrics(path: str | Path, name: str | None = None) -> pa.Table:
    """A metrics file (data/metrics/<name>.parquet) as compute_metrics writes it, refused
    (CorruptArtifactError naming the file) when it is not one: columns of METRICS_SCHEMA, runs of
    experiment `name` only (if given), and a finite error in every run not marked diverged (a NaN
    there would be dropped from a mean without being counted)."""
    return checked_metrics(read_table(path), path, name)


def checked_metrics(table: pa.Table, path: str | Path, name: str | None = None) -> pa.Table:
    """`read_metrics`'s checks of a metrics table read from `path` (its columns, experiment and errors)."""
    lacking = [f.name for f in S.METRICS_SCHEMA if f.name not in table.column_names and f.name != S.LEARNER]
    if lacking:
        raise corrupt(path, f"it lacks the metrics columns {lacking} (is it a metrics file? columns: "
                            f"{table.column_names[:8]}...)")
    if name is not None:
        found = sorted(set(pc.unique(table[S.EXPERIMENT]).to_pylist()))
        if found and found != [name]:
            raise corrupt(path, f"it holds runs of experiments {found}, not only of {name!r}")
    div = table[S.DIVERGED].to_numpy(zero_copy_only=False).astype(bool)
    err = table[S.ERROR].to_numpy(zero_copy_only=False).astype(float)
    bad = np.flatnonzero(~div & ~np.isfinite(err))
    if bad.size:
        row = {k: table[k][int(bad[0])].as_py() for k in (S.LEARNER, S.TRIAL, S.CONTROLLER, S.CONDITION, S.MAP,
                                                          S.REFINEMENT)}
        raise corrupt(path, f"{bad.size} run(s) not marked diverged have a non-finite error, e.g. {row}")
    return table


def summarize(metrics: pa.Table, by: Sequence[str] = (S.EXPERIMENT, S.CONTROLLER, S.CONDITION, S.MAP, S.REFINEMENT)) -> pa.Table:
    """Mean, sd and count of the error per group, with the number of diverged runs apart."""
    ok = metrics.filter(pc.invert(metrics[S.DIVERGED]))
    g = ok.group_by(list(by)).aggregate([(S.ERROR, "mean"), (S.ERROR, "stddev", pc.VarianceOptions(ddof=1)),
                                         (S.ERROR, "count")])
    dv = metrics.group_by(list(by)).aggregate([(S.DIVERGED, "sum")])
    return dv.join(g, list(by), join_type="left outer").sort_by([(k, "ascending") for k in by])


def write_metrics(raw_paths: Sequence[str | Path], out: str | Path, cfg: dict | None = None,
                  name: str | None = None) -> Path:
    """The compute_metrics stage: metrics of every run of an experiment, from its raw logs."""
    from g2p.artifacts.parquet import write_table

    metrics = metrics_from_files(raw_paths, cfg, name)
    metas = [read_meta(p) for p in raw_paths]
    steps = sum(int(m.get("g2p.physics_steps", 0)) for m in metas)
    # The other experiments' shards its shared runs were read from (their steps are counted there).
    layouts = [layout(p) for p in raw_paths]
    shared = list(dict.fromkeys(Path(os.path.normpath(s.file)).as_posix() for lay in layouts if lay for s in lay.shared))
    meta = {"g2p.config_hash": metas[0].get("g2p.config_hash", ""), "g2p.seed": metas[0].get("g2p.seed", ""),
            "g2p.versions": metas[0].get("g2p.versions", "{}"), "g2p.physics_steps": str(steps),
            "g2p.sources": json.dumps([str(p) for p in raw_paths]), "g2p.shared_sources": json.dumps(shared)}
    n_div = int(pc.sum(metrics[S.DIVERGED]).as_py() or 0)
    print(f"{metrics.num_rows} runs, {n_div} diverged, {steps} physics steps")
    return write_table(metrics, out, meta)


def _num(x: float | None, spec: str = ".4f") -> str:
    return "n/a" if x is None or not np.isfinite(x) else format(x, spec)


def condition_label(condition: str, dt: float) -> str:
    """A sweep condition as a reader reads it: delays in steps and ms, gain exponents as factors."""
    param, _, value = condition.partition("=")
    if param == "delay" and value:
        return f"delay {value} steps ({float(value) * dt * 1e3:g} ms)"
    if param == "gain_exponent" and value:
        return f"gains x 2^{value}"
    return condition or "-"


def format_summary(summary: pa.Table, title: str, dt: float) -> list[str]:
    """Markdown rows of a population summary (g2p.analysis.population.population_summary); `dt`
    (s per step) states delays in ms."""
    from g2p.analysis.population import NESTED  # lazily, as write_summary: the workflow's parse imports this module

    lines = []
    for r in summary.to_pylist():
        ci = f"[{_num(r['ci_low'])}, {_num(r['ci_high'])}]"
        spread = (f"{_num(r['map_sd'])} ({_num(r['map_min'])}..{_num(r['map_max'])})" if r["n_learners"] > 1
                  else "one map")
        # A refinement study gives each task its own learner: not learners x tasks runs.
        own = r["design"] == NESTED and r["n_learners"] == r["n_tasks"] > 1
        units = f"{r['n_learners']} learners, a task each" if own else f"{r['n_learners']} x {r['n_tasks']}"
        lines.append(f"| {title} | {r[S.CONTROLLER]} | {condition_label(r[S.CONDITION], dt)} | {r[S.MAP]} | {r[S.REFINEMENT]} "
                     f"| {_num(r['mean'])} {ci} | {spread} | {units} ({r['design']}) | {r['n_diverged']} |")
    return lines


def write_summary(cfg: dict, metric_paths: Sequence[str | Path], out: str | Path) -> Path:
    """reports/summary.md: per experiment and controller, the population's mean error with its
    interval (crossed bootstrap over learners x tasks for evaluation experiments, one level over
    learners for refinement ones), the spread of the per-map means, and the counts."""
    from g2p.analysis.population import group_rngs, population_summary

    b = cfg["report"]["bootstrap"]
    level = float(b["ci_level"])
    out = Path(out)
    lines = [f"# Tracking error per experiment (rad): population mean [{level:.0%} interval]", "",
             "Evaluation experiments run every task under each learner (an independently babbled map): the "
             "interval resamples learners and tasks independently (crossed). Refinement experiments give each "
             "task its own learner: one level over learners. Diverged runs are counted, never averaged. The error "
             "is the joint-angle RMSE over the whole run (the posture claim of the report reads only the hold "
             "phase at its end). Refinement r is the run after r − 1 refits of its map (refinement 1: the "
             "babbled map itself; 0: an evaluation experiment, which does not refine).", "",
             "| experiment | controller | condition | map | refinement | error [interval] | per-map sd (min..max) "
             "| learners x tasks | diverged |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    total_steps = 0
    number = lambda p: (cfg["experiment"].get(Path(p).stem, {}).get("number", math.inf), Path(p).stem)  # noqa: E731
    for p in sorted(metric_paths, key=number):  # in the paper's order
        name = Path(p).stem
        exp = cfg["experiment"].get(name, {})
        title = f"{exp.get('number', '?')}. {exp.get('title', name)}"
        summary = population_summary(read_metrics(p, name), int(b["n_boot"]), level, group_rngs(int(b["seed"])))
        lines += format_summary(summary, title, float(cfg["plant"]["timestep"]))
        total_steps += int(read_meta(p).get("g2p.physics_steps", 0))
    lines += ["", f"Physics steps behind these metrics: {total_steps:,} (the runs scored here; the main maps' "
              "babbling is counted in report.md's total)", ""]
    return write_text("\n".join(lines), out)
