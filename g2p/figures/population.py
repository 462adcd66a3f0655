"""The population of learners: each learner's (map's) mean error over the tasks, per experiment.

Every evaluation task runs under each of `main_map.learners` independently babbled maps, so
one experiment gives a mean open- and closed-loop error per learner. The figure draws those as
dots (open loop, closed loop) joined by a line per learner, the population mean with its
interval, and the published simulation mean where there is one. A metrics table without a
learner column holds one learner.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from matplotlib.figure import Figure

from g2p.control import CONTROLLERS
from g2p.figures.common import (
    LEARNER,
    FigureError,
    Style,
    errors,
    new_figure,
    outside_legend,
    save,
    select,
    to_rad,
    unique,
)

ERROR_LABEL = "mean error over the tasks (rad)"
OFFSET = {"open": -0.18, "closed": 0.18}   # x of each loop's learner dots within a group
MEAN_SHIFT = 0.1                          # the population mean sits this far outside its dots,
                                          # the published mean as far again


def learner_means(metrics: pa.Table) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, int]]:
    """Learner ids, each learner's mean error per controller (closed loop at its default
    condition; diverged runs left out; NaN when all of a learner's runs diverged), and the
    number of diverged runs per controller."""
    ids = np.array(unique(metrics, LEARNER) if LEARNER in metrics.column_names else [0], dtype=int)
    means, diverged = {}, {}
    for ctrl in CONTROLLERS:
        runs = select(metrics, controller=ctrl)
        runs = select(runs, condition="") if ctrl == "closed" else runs
        per = [errors(select(runs, **{LEARNER: int(m)}) if LEARNER in runs.column_names else runs) for m in ids]
        means[ctrl] = np.array([e.mean_sd()[0] for e in per])
        diverged[ctrl] = sum(e.n_diverged for e in per)
    return ids, means, diverged


def population_interval(metrics: pa.Table, controller: str, level: float, n_boot: int,
                        rng_for: Callable[[str], np.random.Generator]) -> tuple[float, float, float]:
    """The population mean error of `controller` (closed loop at its default condition) over the
    finished runs and its `level` interval: the crossed learners x tasks bootstrap of the report
    (g2p.analysis.population.estimate), one level where the design is not crossed."""
    from g2p.analysis.bootstrap import nanmean
    from g2p.analysis.paired import values
    from g2p.analysis.population import estimate, sample_key

    if not 0 < level < 1:
        raise FigureError(f"interval level={level!r} (report.bootstrap.ci_level); allowed: 0 < level < 1")
    match = {"controller": controller} | ({"condition": ""} if controller == "closed" else {})
    f = values(metrics, **match).finite()
    est = estimate(nanmean, f.learners, f.trials, [f.values], int(n_boot), level, rng_for(sample_key(f)))
    lo, hi = est.ci or (float("nan"), float("nan"))
    return float(est.value), float(lo), float(hi)


def learners(metrics: Mapping[str, pa.Table], labels: Mapping[str, str], style: Style, out: Sequence[str | Path],
             rng_for: Callable[[str], np.random.Generator], published: Mapping[str, Any] | None = None,
             level: float = 0.95, n_boot: int = 2000, title: str = "") -> Figure:
    """Per experiment (in the order of `labels`, those present in `metrics`): each learner's mean
    open- and closed-loop error joined by a thin line, the population mean with its `level`
    interval (crossed bootstrap over learners x tasks; `rng_for(sample_key(...))` gives its
    generator, as in the tables' `population_summary`), and the published simulation mean (diamond)."""
    groups = [(name, label) for name, label in labels.items() if name in metrics]
    if not groups:
        raise FigureError(f"no experiment to draw: labels name {list(labels)}, metrics hold {list(metrics)}")
    sim = (published or {}).get("simulation", {})
    fig, axes = new_figure(style, style.size("learners"))
    ax = axes[0, 0]
    thin = style.thin_alpha
    for g, (name, _) in enumerate(groups):
        ids, means, diverged = learner_means(metrics[name])
        xs = {c: g + OFFSET[c] for c in CONTROLLERS}
        for i, m in enumerate(ids):
            ax.plot([xs["open"], xs["closed"]], [means["open"][i], means["closed"][i]], "-",
                    color=style.color("desired"), alpha=thin, lw=style.line_width * 0.6, gid=f"{name} learner {m}")
        for ctrl in CONTROLLERS:
            ax.plot(np.full(ids.size, xs[ctrl]), means[ctrl], "o", color=style.color(ctrl), alpha=thin,
                    ms=style.marker_size, ls="none", gid=f"{name} {ctrl} learners")
            mean, lo, hi = population_interval(metrics[name], ctrl, level, n_boot, rng_for)
            x = xs[ctrl] + np.sign(OFFSET[ctrl]) * MEAN_SHIFT
            yerr = None if not np.isfinite(lo) else [[mean - lo], [hi - mean]]
            label = f"{style.label(ctrl)}: population mean, {level * 100:g} % interval" if g == 0 else "_nolegend_"
            ax.errorbar([x], [mean], yerr=yerr, fmt="s", color=style.color(ctrl), ms=style.marker_size * 1.4,
                        capsize=3, lw=style.line_width, label=label, gid=f"{name} {ctrl} mean")
            if diverged[ctrl]:
                ax.annotate(f"{diverged[ctrl]} div.", (x, mean), xytext=(0, 8), textcoords="offset points",
                            ha="center", fontsize=style.font_size - 2)
            if name in sim.get("mean", {}).get(ctrl, {}):
                pub = float(to_rad(sim["mean"][ctrl][name], sim["units"], "reference.simulation"))
                ax.plot([x + np.sign(OFFSET[ctrl]) * MEAN_SHIFT], [pub], "D", color=style.color("published"), ms=style.marker_size * 1.2, ls="none",
                        mfc="none", mew=1.5, gid=f"{name} {ctrl} published",
                        label="published simulation mean" if not _has_label(ax, "published") else "_nolegend_")
    ax.set_xticks(np.arange(len(groups)), [f"{label}\n(n = {len(learner_means(metrics[n])[0])} learners)"
                                           for n, label in groups])
    ax.set_ylabel(ERROR_LABEL)
    ax.set_ylim(bottom=0)
    ax.tick_params(axis="x", labelsize=style.font_size - 1)
    outside_legend(fig, ax, style, ncols=3)
    if title:
        ax.set_title(title, fontsize=style.font_size + 1)
    save(fig, out)
    return fig


def _has_label(ax, start: str) -> bool:
    return any(ln.get_label().startswith(start) for ln in ax.get_lines())
