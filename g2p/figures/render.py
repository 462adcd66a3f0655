"""The plot stage: read a figure's Parquet inputs and config, draw it, write PNG and PDF.

`plot(figure, cfg, inputs, outputs)` is what the Snakemake script calls. `cfg` holds the
config sections the rule passes (figures, reference, plant, task, experiment and, for a
one-experiment figure, experiment_name); `inputs` maps input names ("metrics", "raw",
"refinement") to a path or a list of paths.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
from matplotlib.figure import Figure

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_table
from g2p.artifacts.runs import read_runs
from g2p.experiments.spec import task_params
from g2p.figures import evaluation, population, posture, refinement
from g2p.figures.common import LEARNER, FigureError, Style, need, select, unique

Paths = str | Path | Sequence[str | Path]


def _paths(inputs: Mapping[str, Paths], key: str) -> list[Path]:
    if key not in inputs:
        raise FigureError(f"input {key!r} is missing; inputs given: {sorted(inputs)}")
    value = inputs[key]
    return [Path(value)] if isinstance(value, (str, Path)) else [Path(v) for v in value]


def _read(inputs: Mapping[str, Paths], key: str, trial: int | None = None) -> pa.Table:
    """One table from all files of an input (a sample trial's rows only, if `trial` is set)."""
    filters = [(S.TRIAL, "==", int(trial))] if trial is not None else None
    read = read_runs if key == "raw" else read_table  # a raw shard's runs with those it shares (g2p.artifacts.runs)
    parts = [read(p, filters=filters) for p in _paths(inputs, key)]
    return pa.concat_tables(parts)


def _experiment(cfg: Mapping[str, Any]) -> tuple[str, Mapping[str, Any]]:
    name = need(cfg, "experiment_name", "params")
    return name, need(need(cfg, "experiment", "params"), name, "experiment")


def _title(exp: Mapping[str, Any], cfg: Mapping[str, Any] | None = None, kind: str = "") -> str:
    """The experiment's number and title, and the paper figure `kind` reproduces (figures.paper_figures)."""
    fig = (cfg or {}).get("figures", {}).get("paper_figures", {}).get(kind)
    return f"{exp['number']}. {exp['title']}" + (f" (paper fig. {fig})" if fig else "")


def _style(cfg: Mapping[str, Any]) -> Style:
    return Style.from_config(need(cfg, "figures", "params"), need(cfg, "palette", "params"))


def _sample_learner(cfg: Mapping[str, Any], raw: pa.Table) -> pa.Table:
    """The rows of learner figures.sample_learner (all rows when the log has no learner column)."""
    if LEARNER not in raw.column_names:
        return raw
    learner = int(need(cfg["figures"], "sample_learner", "figures"))
    rows = select(raw, **{LEARNER: learner})
    if rows.num_rows == 0:
        raise FigureError(f"config key figures.sample_learner={learner}: no rows of that learner; "
                          f"learners present: {unique(raw, LEARNER)}")
    return rows


def plot_error_vs_period(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    name, exp = _experiment(cfg)
    sweep = exp.get("trial_sweep") or {}
    if sweep.get("param") != "period":
        raise FigureError(f"experiment {name!r}: error_vs_period needs trial_sweep.param 'period', got {sweep!r}")
    metrics = _read(inputs, "metrics")
    periods = dict(zip(metrics[S.TRIAL].to_pylist(), metrics[S.TASK_PERIOD].to_pylist()))  # compute_metrics' column
    return evaluation.error_vs_period(metrics, periods, cfg.get("reference"), _style(cfg), outputs,
                                      _title(exp, cfg, "error_vs_period"))


SWEEP_UNITS = {"period": "s"}  # a trial sweep's parameter as the title states it


def plot_sample_run(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    name, exp = _experiment(cfg)
    runs = need(cfg["figures"], "sample_runs", "figures")
    spec = need(runs, name, "figures.sample_runs")
    trial = int(exp.get("sample_trial", 0))
    title = f"{_title(exp)}: sample run, trial {trial}"
    sweep = exp.get("trial_sweep")
    if sweep:
        unit = SWEEP_UNITS.get(sweep["param"], "")
        title += f", {sweep['param']} = {task_params(cfg, name, trial)[sweep['param']]:.3g}{' ' + unit if unit else ''}"
    raw = _sample_learner(cfg, _read(inputs, "raw", trial))
    if LEARNER in raw.column_names:
        title += f", learner {int(cfg['figures']['sample_learner'])}"
    if spec["paper_figure"] is not None:  # null: a sample run of an experiment of one's own
        title += f" (paper fig. {spec['paper_figure']})"
    return evaluation.sample_run(raw, trial, _style(cfg), outputs, title, chassis=spec.get("chassis", []))


def plot_across_tasks(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    spec = need(cfg["figures"], "across_tasks", "figures")
    metrics = _tables_by_experiment(inputs, "metrics")
    ref = spec.get("refinement") or {}
    refinement_table = _read(inputs, "refinement") if "refinement" in inputs and inputs["refinement"] else None
    # A list of pairs, not a mapping: the order of the groups must survive the JSON params.
    labels = {str(name): str(label) for name, label in need(spec, "experiments", "figures.across_tasks")}
    return evaluation.across_tasks(
        metrics, labels, _style(cfg), outputs,
        published=cfg.get("reference"), refinement=refinement_table, refinement_label=ref.get("label", ""),
        refinement_rows=ref.get("rows"), show_physical=bool(spec.get("show_physical", True)),
        show_published_simulation=bool(spec.get("show_published_simulation", True)),
        title="Mean error across tasks (paper fig. 3)")


def _tables_by_experiment(inputs: Mapping[str, Paths], key: str) -> dict[str, pa.Table]:
    out = {}
    for p in _paths(inputs, key):
        table = read_table(p)
        for name in unique(table, S.EXPERIMENT):
            out[name] = select(table, experiment=name)
    return out


def plot_learners(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    spec = need(cfg["figures"], "learners", "figures")
    labels = {str(name): str(label) for name, label in need(spec, "experiments", "figures.learners")}
    from g2p.analysis.population import group_rngs

    boot = need(need(cfg, "report", "params"), "bootstrap", "report")  # the tables' intervals (summary.md, report.md)
    return population.learners(_tables_by_experiment(inputs, "metrics"), labels, _style(cfg), outputs,
                             group_rngs(int(need(boot, "seed", "report.bootstrap"))),
                             published=cfg.get("reference"), level=float(need(boot, "ci_level", "report.bootstrap")),
                             n_boot=int(need(boot, "n_boot", "report.bootstrap")),
                             title="The population of learners: each map's mean error over the tasks")


def _mark(cfg: Mapping[str, Any]) -> float:
    """figures.extrapolation_mark: the outside_training fraction above which a figure marks a run."""
    return float(need(cfg["figures"], "extrapolation_mark", "figures"))


def plot_error_vs_delay(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    _, exp = _experiment(cfg)
    dt = float(need(need(cfg, "plant", "params"), "timestep", "plant"))
    return evaluation.error_vs_delay(_read(inputs, "metrics"), dt, _style(cfg), outputs,
                                     _title(exp, cfg, "error_vs_delay"), mark_above=_mark(cfg))


def plot_pi_sensitivity(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    _, exp = _experiment(cfg)
    log_y = bool(cfg["figures"].get("pi_sensitivity", {}).get("log_y", False))
    return evaluation.pi_sensitivity(_read(inputs, "metrics"), _style(cfg), outputs, _title(exp), log_y=log_y,
                                     mark_above=_mark(cfg))


def plot_posture(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    name, exp = _experiment(cfg)
    trial = int(exp.get("sample_trial", 0))
    raw = _sample_learner(cfg, _read(inputs, "raw", trial))
    learner = int(need(cfg["figures"], "sample_learner", "figures")) if LEARNER in raw.column_names else None
    phases = [float(need(p, "duration", "task.phases[]")) for p in task_params(cfg, name, trial).get("phases", [])]
    return posture.posture_under_weight(raw, _read(inputs, "metrics"), trial,
                                        float(need(exp, "collapse_drop", "experiment.posture")),
                                        _style(cfg), outputs, _title(exp), phases=phases, learner=learner)


def _rows(cfg: Mapping[str, Any]) -> tuple[Mapping[str, Any], Style, list]:
    _, exp = _experiment(cfg)
    style = _style(cfg)
    return exp, style, style.rows_of(need(exp, "rows", "experiment"))


def plot_refinement_curves(cfg: Mapping[str, Any], inputs: Mapping[str, Paths],
                           outputs: Sequence[str | Path]) -> Figure:
    exp, style, rows = _rows(cfg)
    return refinement.refinement_curves(_read(inputs, "metrics"), rows, style, outputs, _title(exp),
                                        mark_above=_mark(cfg))


def plot_babbling_duration(cfg: Mapping[str, Any], inputs: Mapping[str, Paths],
                           outputs: Sequence[str | Path]) -> Figure:
    exp, style, rows = _rows(cfg)
    spec = need(cfg["figures"], "babbling_duration", "figures")
    return refinement.babbling_duration(_read(inputs, "metrics"), rows, style, outputs, _title(exp),
                                        bars=int(need(spec, "error_bars", "figures.babbling_duration")),
                                        offset=float(need(spec, "offset", "figures.babbling_duration")),
                                        mark_above=_mark(cfg))


def plot_last_refinement_box(cfg: Mapping[str, Any], inputs: Mapping[str, Paths],
                             outputs: Sequence[str | Path]) -> Figure:
    exp, style, rows = _rows(cfg)
    pairs, p_values, test = [], {}, ""
    if inputs.get("stats"):
        stats_cfg = need(cfg, "stats", "params")
        test = str(need(cfg["figures"], "p_value_test", "figures"))
        pairs = [(str(p["id"]), (p["a"]["controller"], p["a"]["map"]), (p["b"]["controller"], p["b"]["map"]))
                 for p in need(stats_cfg, "pairs", "stats")]
        table = _read(inputs, "stats")
        for r in table.filter(table[S.LAST_REFINEMENT]).to_pylist():
            if r[S.TEST] == test:
                p_values[r[S.PAIR_ID]] = float("nan") if r[S.P_VALUE] is None else float(r[S.P_VALUE])
        missing = [pid for pid, _, _ in pairs if pid not in p_values]
        if missing:
            raise FigureError(f"config key figures.p_value_test={test!r}: the statistics table has no last-refinement "
                              f"row of that test for pairs {missing}; tests present: {unique(table, S.TEST)}")
    return refinement.last_refinement_box(_read(inputs, "metrics"), rows, style, outputs,
                                          f"{_title(exp)}: last refinement", pairs=pairs, p_values=p_values,
                                          test_label=f"({test})" if test else "")


FIGURES: dict[str, Callable[[Mapping[str, Any], Mapping[str, Paths], Sequence[str | Path]], Figure]] = {
    "error_vs_period": plot_error_vs_period,
    "sample_run": plot_sample_run,
    "across_tasks": plot_across_tasks,
    "learners": plot_learners,
    "error_vs_delay": plot_error_vs_delay,
    "pi_sensitivity": plot_pi_sensitivity,
    "posture": plot_posture,
    "refinement_curves": plot_refinement_curves,
    "babbling_duration": plot_babbling_duration,
    "last_refinement_box": plot_last_refinement_box,
}


def plot(figure: str, cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    """Draw figure `figure` (a key of FIGURES) from its input files into `outputs`."""
    if figure not in FIGURES:
        raise FigureError(f"figure {figure!r} unknown; allowed: {sorted(FIGURES)}")
    fig = FIGURES[figure](cfg, inputs, outputs)
    print(f"{figure}: wrote {', '.join(str(o) for o in outputs)}")
    return fig
