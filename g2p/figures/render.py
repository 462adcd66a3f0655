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

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_table
from g2p.experiments.spec import task_params
from g2p.figures import evaluation, posture, refinement
from g2p.figures.common import FigureError, Style, need, select, unique

Paths = str | Path | Sequence[str | Path]


def _paths(inputs: Mapping[str, Paths], key: str) -> list[Path]:
    if key not in inputs:
        raise FigureError(f"input {key!r} is missing; inputs given: {sorted(inputs)}")
    value = inputs[key]
    return [Path(value)] if isinstance(value, (str, Path)) else [Path(v) for v in value]


def _read(inputs: Mapping[str, Paths], key: str, trial: int | None = None) -> pa.Table:
    """One table from all files of an input (a sample trial's rows only, if `trial` is set)."""
    filters = [(S.TRIAL, "==", int(trial))] if trial is not None else None
    parts = [read_table(p, filters=filters) for p in _paths(inputs, key)]
    return pa.concat_tables(parts)


def _experiment(cfg: Mapping[str, Any]) -> tuple[str, Mapping[str, Any]]:
    name = need(cfg, "experiment_name", "params")
    return name, need(need(cfg, "experiment", "params"), name, "experiment")


def _title(exp: Mapping[str, Any]) -> str:
    return f"{exp['number']}. {exp['title']}"


def _style(cfg: Mapping[str, Any]) -> Style:
    return Style.from_config(need(cfg, "figures", "params"))


def plot_error_vs_period(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    name, exp = _experiment(cfg)
    sweep = exp.get("trial_sweep") or {}
    if sweep.get("param") != "period":
        raise FigureError(f"experiment {name!r}: error_vs_period needs trial_sweep.param 'period', got {sweep!r}")
    periods = {t: float(task_params(cfg, name, t)["period"]) for t in range(int(exp["trials"]))}
    return evaluation.error_vs_period(_read(inputs, "metrics"), periods, cfg.get("reference"), _style(cfg), outputs,
                                      _title(exp))


def plot_sample_run(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    name, exp = _experiment(cfg)
    runs = need(cfg["figures"], "sample_runs", "figures")
    spec = need(runs, name, "figures.sample_runs")
    trial = int(exp.get("sample_trial", 0))
    title = f"{_title(exp)}: sample run, trial {trial}"
    sweep = exp.get("trial_sweep")
    if sweep:
        title += f", {sweep['param']} = {task_params(cfg, name, trial)[sweep['param']]:.3g}"
    return evaluation.sample_run(_read(inputs, "raw", trial), trial, _style(cfg), outputs,
                                 f"{title} (paper fig. {spec['paper_figure']})", chassis=spec.get("chassis", []))


def plot_across_tasks(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    spec = need(cfg["figures"], "across_tasks", "figures")
    metrics = {}
    for p in _paths(inputs, "metrics"):
        table = read_table(p)
        for name in unique(table, S.EXPERIMENT):
            metrics[name] = select(table, experiment=name)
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


def plot_error_vs_delay(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    _, exp = _experiment(cfg)
    dt = float(need(need(cfg, "plant", "params"), "timestep", "plant"))
    return evaluation.error_vs_delay(_read(inputs, "metrics"), dt, _style(cfg), outputs,
                                     f"{_title(exp)} (paper fig. 10)")


def plot_pi_sensitivity(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    _, exp = _experiment(cfg)
    log_y = bool(cfg["figures"].get("pi_sensitivity", {}).get("log_y", False))
    return evaluation.pi_sensitivity(_read(inputs, "metrics"), _style(cfg), outputs, _title(exp), log_y=log_y)


def plot_posture(cfg: Mapping[str, Any], inputs: Mapping[str, Paths], outputs: Sequence[str | Path]) -> Figure:
    _, exp = _experiment(cfg)
    trial = int(exp.get("sample_trial", 0))
    raw = _read(inputs, "raw", trial)
    run = select(raw, controller="open").sort_by(S.FRAME_INDEX)
    if run.num_rows == 0:
        raise FigureError(f"posture trial {trial} has no open-loop run in {[str(p) for p in _paths(inputs, 'raw')]}")
    final = [float(run[c][-1].as_py()) for c in S.Q_DES]
    if not np.all(np.isfinite(final)):
        raise FigureError(f"final desired posture {final} is not finite")
    standing = posture.standing_chassis_height(need(cfg, "plant", "params"), exp["plant"], final)
    return posture.posture_under_weight(raw, trial, standing, float(need(exp, "collapse_drop", "experiment.posture")),
                           _style(cfg), outputs, _title(exp))


def _rows(cfg: Mapping[str, Any]) -> tuple[Mapping[str, Any], Style, list]:
    _, exp = _experiment(cfg)
    style = _style(cfg)
    return exp, style, style.rows_of(need(exp, "rows", "experiment"))


def plot_refinement_curves(cfg: Mapping[str, Any], inputs: Mapping[str, Paths],
                           outputs: Sequence[str | Path]) -> Figure:
    exp, style, rows = _rows(cfg)
    return refinement.refinement_curves(_read(inputs, "metrics"), rows, style, outputs, _title(exp))


def plot_babbling_duration(cfg: Mapping[str, Any], inputs: Mapping[str, Paths],
                           outputs: Sequence[str | Path]) -> Figure:
    exp, style, rows = _rows(cfg)
    return refinement.babbling_duration(_read(inputs, "metrics"), rows, style, outputs, _title(exp))


def plot_last_refinement_box(cfg: Mapping[str, Any], inputs: Mapping[str, Paths],
                             outputs: Sequence[str | Path]) -> Figure:
    exp, style, rows = _rows(cfg)
    return refinement.last_refinement_box(_read(inputs, "metrics"), rows, style, outputs,
                                          f"{_title(exp)}: last refinement")


FIGURES: dict[str, Callable[[Mapping[str, Any], Mapping[str, Paths], Sequence[str | Path]], Figure]] = {
    "error_vs_period": plot_error_vs_period,
    "sample_run": plot_sample_run,
    "across_tasks": plot_across_tasks,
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
