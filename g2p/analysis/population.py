"""Estimates over a population of learners: crossed or nested, with the per-map spread.

Evaluation experiments run every task under each of M learners (maps): a crossed design, whose
intervals come from `crossed_bootstrap`. Refinement experiments give each task its own learner
(nested): there the unit is the learner-task, and intervals are one-level bootstraps over units.
The design is read from the units themselves: crossed when there are several tasks and some task
ran under two or more learners (one task under several learners, e.g. the posture, is one level
over learners). A table without a learner column is one learner, hence one level over tasks.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from g2p.analysis.bootstrap import Interval, Stat, crossed_bootstrap, crossed_point, nanmean, one_level
from g2p.analysis.paired import Values, values

CROSSED, NESTED = "crossed", "one-level"
PERCENTILE_KINDS = ("rank", "weak", "strict", "mean")


def is_crossed(learners: np.ndarray, trials: np.ndarray) -> bool:
    """True when there are several tasks and some task ran under two or more learners (learners ×
    tasks). One task under several learners is one level over learners."""
    units = set(zip(np.asarray(learners).tolist(), np.asarray(trials).tolist()))
    tasks = set(np.asarray(trials).tolist())
    return len(tasks) > 1 and len(units) > len(tasks)


def grid(learners: np.ndarray, trials: np.ndarray, arrays: Sequence[np.ndarray]) -> list[np.ndarray]:
    """(learners, tasks) matrices of per-unit values; NaN where a unit is absent."""
    lu, li = np.unique(np.asarray(learners), return_inverse=True)
    tu, ti = np.unique(np.asarray(trials), return_inverse=True)
    out = []
    for a in arrays:
        m = np.full((lu.size, tu.size), np.nan)
        m[li, ti] = np.asarray(a, dtype=float)
        out.append(m)
    return out


@dataclass(frozen=True)
class Estimate:
    value: float
    ci: Interval | None
    design: str
    n_learners: int
    n_tasks: int


def estimate(stat: Stat, learners: np.ndarray, trials: np.ndarray, arrays: Sequence[np.ndarray], n_boot: int,
             level: float, rng: np.random.Generator, max_values: int | None = None) -> Estimate:
    """`stat` of per-unit arrays (one entry per (learner, trial) unit, all aligned), with its interval.

    Crossed units get `crossed_bootstrap`; otherwise a one-level (paired) bootstrap over units,
    holding at most `max_values` resampled values at once (None: all).
    """
    learners, trials = np.asarray(learners, dtype=int), np.asarray(trials, dtype=int)
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    n_l, n_t = int(np.unique(learners).size), int(np.unique(trials).size)
    if learners.size == 0:
        return Estimate(math.nan, None, NESTED, 0, 0)
    if is_crossed(learners, trials):
        g = grid(learners, trials, arrays)
        return Estimate(crossed_point(g, stat), crossed_bootstrap(g, stat, n_boot, level, rng), CROSSED, n_l, n_t)
    value = float(stat(*(a[None, :] for a in arrays), axis=-1)[0])
    return Estimate(value, one_level(arrays, stat, n_boot, level, rng, paired=True, max_values=max_values),
                    NESTED, n_l, n_t)


@dataclass(frozen=True)
class Spread:
    """Per-map (per-learner) means of the finished runs, and their spread."""

    learners: np.ndarray
    means: np.ndarray

    @property
    def n(self) -> int:
        return int(self.means.size)

    @property
    def sd(self) -> float:
        return float(np.std(self.means, ddof=1)) if self.means.size > 1 else math.nan

    @property
    def min(self) -> float:
        return float(self.means.min()) if self.means.size else math.nan

    @property
    def max(self) -> float:
        return float(self.means.max()) if self.means.size else math.nan

    def text(self, fmt: str = ".3g") -> str:
        if self.n < 2:
            return "one map"
        return f"per-map sd {self.sd:{fmt}} ({self.min:{fmt}}..{self.max:{fmt}}, {self.n} maps)"


def per_map(v: Values) -> Spread:
    """Each learner's mean over its finished runs (a learner with none is left out)."""
    f = v.finite()
    lu = np.unique(f.learners)
    return Spread(lu, np.asarray([f.values[f.learners == m].mean() for m in lu], dtype=float))


def percentile_of(value: float, means: np.ndarray, central: float, kind: str) -> tuple[float, Interval, bool]:
    """Where `value` falls among per-map means: its percentile (scipy percentileofscore, `kind`),
    the central `central` range of the means (numpy quantiles) and whether it lies inside."""
    if kind not in PERCENTILE_KINDS:
        raise ValueError(f"percentile kind {kind!r} is unknown; allowed: {list(PERCENTILE_KINDS)}")
    means = np.asarray(means, dtype=float)
    if means.size == 0:
        return math.nan, (math.nan, math.nan), False
    tail = (1.0 - central) / 2.0
    lo, hi = (float(q) for q in np.quantile(means, [tail, 1.0 - tail]))
    from scipy import stats as sps  # lazily: the workflow's parse imports this module

    return float(sps.percentileofscore(means, value, kind=kind)), (lo, hi), lo <= value <= hi


SUMMARY_KEYS = ("experiment", "controller", "condition", "map", "refinement")
SUMMARY_SCHEMA = pa.schema([
    pa.field("experiment", pa.string()), pa.field("controller", pa.string()), pa.field("condition", pa.string()),
    pa.field("map", pa.string()), pa.field("refinement", pa.int32()), pa.field("design", pa.string()),
    pa.field("n_learners", pa.int32()), pa.field("n_tasks", pa.int32()), pa.field("n_runs", pa.int32()),
    pa.field("n_diverged", pa.int32()), pa.field("mean", pa.float64()), pa.field("ci_low", pa.float64()),
    pa.field("ci_high", pa.float64()), pa.field("ci_level", pa.float64()), pa.field("map_sd", pa.float64()),
    pa.field("map_min", pa.float64()), pa.field("map_max", pa.float64()),
])


def sample_key(v: Values) -> str:
    """The name of a population interval's generator (`group_rngs`): a digest of its sample, the
    (learner, task) units and their values. The same runs then draw the same interval wherever
    they are summarised: in every table (summary.md, the report's side-by-side and link-inertia
    tables, the learners figure), in every experiment that shares them (delay 0 is cyclical's
    closed loop) and for runs that are the same computation under two names (refinement 1's
    runs of two maps that are still one map)."""
    h = hashlib.sha256()
    for a in (np.asarray(v.learners, np.int64), np.asarray(v.trials, np.int64), np.asarray(v.values, np.float64)):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def group_rngs(seed: int) -> Callable[[str], np.random.Generator]:
    """`population_summary`'s generators under root `seed`, one per sample (`sample_key`)."""
    from g2p import streams

    return lambda key: streams.rng(int(seed), "summary_bootstrap", streams.stream_id(key))


def population_summary(metrics: pa.Table, n_boot: int, level: float,
                       rng_for: Callable[[str], np.random.Generator], column: str = "error") -> pa.Table:
    """Per (experiment, controller, condition, map, refinement): the population mean of `column`
    over finished runs, its interval (crossed over learners × tasks, else one level over units),
    the per-map sd/min/max, and the run, learner, task and diverged counts (SUMMARY_SCHEMA).

    `rng_for(key)` gives the generator of one group's sample (`sample_key`).
    """
    # A sweep's conditions by parameter, then in the order of their values (delay 2 before delay
    # 10), not as text; a condition without a sweep value first.
    value_of = {c: (c.partition("=")[0], -math.inf if v is None or math.isnan(v) else v)
                for c, v in zip(metrics["condition"].to_pylist(), metrics["condition_value"].to_pylist())}
    order = lambda g: (g[0], g[1], *value_of[g[2]], *g[2:])  # noqa: E731
    groups = sorted(set(zip(*(metrics[k].to_pylist() for k in SUMMARY_KEYS))), key=order)
    rows = []
    for g in groups:
        match = dict(zip(SUMMARY_KEYS, g))
        v = values(metrics, column, **match)
        f = v.finite()
        est = estimate(nanmean, f.learners, f.trials, [f.values], n_boot, level, rng_for(sample_key(f)))
        spread = per_map(v)
        ci = est.ci or (math.nan, math.nan)
        rows.append({**match, "design": est.design, "n_learners": v.n_learners,
                     "n_tasks": int(np.unique(v.trials).size), "n_runs": int(v.trials.size),
                     "n_diverged": v.n_diverged, "mean": est.value, "ci_low": ci[0], "ci_high": ci[1],
                     "ci_level": float(level), "map_sd": spread.sd if spread.n > 1 else math.nan,
                     "map_min": spread.min, "map_max": spread.max})
    return pa.Table.from_pylist(rows, schema=SUMMARY_SCHEMA)
