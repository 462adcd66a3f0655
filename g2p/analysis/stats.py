"""Paired statistics of two (controller, map) inputs run on the same tasks (the statistics stage).

Experiment 10 runs every task under both inverse maps, so each comparison is paired: values are
matched by trial (task) index, never by row order, and a task that diverged or is missing under
either input is dropped from that pair and counted. For every pair and refinement this module
runs the paper's one-way ANOVA (scipy's f_oneway) beside the paired tests the design calls for
(Wilcoxon signed-rank, paired t), each with its effect size, plus a percentile-bootstrap
confidence interval of the mean paired difference A - B. Results go to Parquet (STATS_SCHEMA)
and (g2p.analysis.stats_report) to a Markdown table in which every row names both of its inputs;
the settings (conf/stats) are validated in g2p.analysis.stats_settings.

The pairing is g2p.analysis.paired's, by (learner, trial); the interval is g2p.analysis.bootstrap's
(one level over units, or crossed over learners × tasks when some task ran under several learners).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
import pyarrow as pa
from scipy import stats as sps

from g2p import streams
from g2p.analysis.bootstrap import mean_diff
from g2p.analysis.paired import Paired, Values, learners_of, pair, values
from g2p.analysis.population import estimate
from g2p.analysis.stats_settings import (  # noqa: F401 (re-exported: the stage's settings and names)
    ANOVA,
    EFFECT_LABELS,
    EFFECT_SIZES,
    METRIC_COLUMNS,
    PAIRED_T,
    TEST_LABELS,
    TESTS,
    WILCOXON,
    WILCOXON_METHODS,
    ZERO_METHODS,
    Arm,
    Pair,
    Settings,
    load_settings,
)
from g2p.artifacts import schema as S

# A sample standard deviation (ddof=1) needs two values: t, d_z and the ANOVA's within-group
# variance are undefined below this, and a one-task bootstrap has no spread.
MIN_PAIRS = 2
# Differences of inputs that differ by a constant still scatter by a few ulps of the inputs
# (subtraction rounds); within this relative band they count as constant, where t would be
# a meaningless huge number rather than infinity.
ROUNDING = 16 * np.finfo(float).eps

OK = "ok"
TOO_FEW = "too_few_pairs"
ALL_ZERO = "all_differences_zero"
CONSTANT_DIFF = "constant_differences"
ZERO_WITHIN = "zero_within_group_variance"
OUTCOME_TEXT = {
    OK: "computed",
    TOO_FEW: f"fewer than {MIN_PAIRS} paired tasks: no test, effect size or interval is defined",
    ALL_ZERO: "every paired difference is zero: the inputs are identical on every task, so the paired tests are undefined",
    CONSTANT_DIFF: "every paired difference is the same non-zero value (to within rounding): t and d_z would be infinite, so they are not reported",
    ZERO_WITHIN: "both inputs are constant across tasks: the ANOVA's within-group variance is zero, so F is undefined",
}


def bootstrap_rng(settings: Settings, pair_index: int, refinement: int) -> np.random.Generator:
    """The generator of one (pair, refinement): independent of which others are computed."""
    return streams.rng(settings.bootstrap_seed, "stats_bootstrap", int(pair_index), int(refinement))


def rank_biserial(d: np.ndarray, zero_method: str) -> float:
    """Matched-pairs rank-biserial correlation (R+ - R-) / (R+ + R-) from the signed-rank ranks.

    Ranks of |d| are formed as scipy's wilcoxon forms them for `zero_method`: "wilcox" drops zero
    differences before ranking, "pratt" ranks them and then drops their ranks, "zsplit" splits
    their ranks evenly between R+ and R-. +1: A above B on every task; -1: A below B on every task.
    """
    d = np.asarray(d, dtype=float)
    if zero_method not in ZERO_METHODS:
        raise ValueError(f"zero_method {zero_method!r} is unknown; allowed: {list(ZERO_METHODS)}")
    if zero_method == "wilcox":
        d = d[d != 0]
    ranks = sps.rankdata(np.abs(d))
    r_plus, r_minus = ranks[d > 0].sum(), ranks[d < 0].sum()
    if zero_method == "zsplit":
        half = ranks[d == 0].sum() / 2.0
        r_plus, r_minus = r_plus + half, r_minus + half
    total = r_plus + r_minus
    return float((r_plus - r_minus) / total) if total > 0 else math.nan


def _anova(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float, str]:
    # The paper's test: the two inputs as independent groups. eta^2 = SS_between / SS_total.
    if a.size < MIN_PAIRS:
        return math.nan, math.nan, math.nan, TOO_FEW
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        return math.nan, math.nan, math.nan, ZERO_WITHIN
    if np.array_equal(np.sort(a), np.sort(b)):
        # The same values in both groups (two maps not yet refined apart): no variance between them,
        # F = 0 and p = 1 exactly, where scipy's sums of squares leave a rounding residue of either
        # sign (F = -8e-32 gave p = NaN).
        return 0.0, 1.0, 0.0, OK
    res = sps.f_oneway(a, b)
    grand = np.concatenate([a, b]).mean()
    ss_between = a.size * ((a.mean() - grand) ** 2 + (b.mean() - grand) ** 2)
    ss_within = ((a - a.mean()) ** 2).sum() + ((b - b.mean()) ** 2).sum()
    return float(res.statistic), float(res.pvalue), float(ss_between / (ss_between + ss_within)), OK


def _wilcoxon(d: np.ndarray, zero_method: str, method: str) -> tuple[float, float, float, str]:
    if d.size < MIN_PAIRS:
        return math.nan, math.nan, math.nan, TOO_FEW
    if np.all(d == 0):
        return math.nan, math.nan, math.nan, ALL_ZERO
    # The differences are passed, not (a, b): scipy warns that subtracting inside can split ties.
    res = sps.wilcoxon(d, zero_method=zero_method, method=method)
    return float(res.statistic), float(res.pvalue), rank_biserial(d, zero_method), OK


def _paired_t(a: np.ndarray, b: np.ndarray, d: np.ndarray) -> tuple[float, float, float, str]:
    if d.size < MIN_PAIRS:
        return math.nan, math.nan, math.nan, TOO_FEW
    if np.all(d == 0):
        return math.nan, math.nan, math.nan, ALL_ZERO
    if np.ptp(d) <= ROUNDING * max(np.abs(a).max(), np.abs(b).max()):
        return math.nan, math.nan, math.nan, CONSTANT_DIFF
    res = sps.ttest_rel(a, b)
    return float(res.statistic), float(res.pvalue), float(d.mean() / d.std(ddof=1)), OK


def compare_paired(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray, arm_a: Arm, arm_b: Arm,
                   settings: Settings, rng: np.random.Generator, *, pair_id: str, refinement: int,
                   last_refinement: bool = False, n_dropped: int = 0, dropped: str = "",
                   units: tuple[np.ndarray, np.ndarray] | None = None) -> list[dict]:
    """One STATS_SCHEMA row per configured test comparing paired samples `a` and `b`.

    `a[i]` and `b[i]` must be the same task under inputs `arm_a` and `arm_b` (align_by_trial
    builds them); both must be finite. Differences are A - B. Degenerate samples (fewer than
    MIN_PAIRS tasks, all differences zero, constant samples) give NaN results with the reason in
    the `outcome` column instead of an exception. `units` = (learners, trials) of the entries
    (default: one learner): the interval of the mean difference is crossed over learners × tasks
    when some task ran under several learners, else a one-level scipy bootstrap over units.
    """
    desc_a, desc_b = settings.check_pair(arm_a, arm_b, pair_id)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError(f"pair {pair_id!r}: inputs must be 1-D arrays, got shapes {a.shape} and {b.shape}")
    if a.size != b.size:
        raise ValueError(f"pair {pair_id!r}: input A ({desc_a}) has {a.size} values but input B ({desc_b}) has "
                         f"{b.size}; paired samples must have equal length (one value per task in each)")
    for name, x in ((f"A ({desc_a})", a), (f"B ({desc_b})", b)):
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise ValueError(f"pair {pair_id!r}: input {name} has non-finite values at positions {bad.tolist()}; "
                             f"drop diverged runs before comparing (align_by_trial does)")
    n = a.size
    d = a - b
    mean_a, mean_b = (float(a.mean()), float(b.mean())) if n else (math.nan, math.nan)
    learners, trials = units if units is not None else (np.zeros(n, dtype=int), np.arange(n))
    est = estimate(mean_diff, learners, trials, [a, b], settings.n_boot, settings.ci_level, rng,
                   max_values=settings.bootstrap_max_values)
    ci = est.ci or (math.nan, math.nan)
    if n == 0:
        lower = ""
    elif mean_a == mean_b:
        lower = "neither (equal means)"
    else:
        lower = desc_a if mean_a < mean_b else desc_b
    results = {ANOVA: lambda: _anova(a, b), WILCOXON: lambda: _wilcoxon(d, settings.zero_method, settings.wilcoxon_method),
               PAIRED_T: lambda: _paired_t(a, b, d)}
    rows = []
    for test in settings.tests:
        stat, p, effect, outcome = results[test]()
        rows.append({
            S.EXPERIMENT: settings.experiment, S.METRIC: settings.metric, S.PAIR_ID: pair_id,
            S.REFINEMENT: int(refinement), S.LAST_REFINEMENT: bool(last_refinement),
            S.INPUT_A: desc_a, S.INPUT_B: desc_b, S.CONTROLLER_A: arm_a.controller, S.MAP_A: arm_a.map,
            S.CONTROLLER_B: arm_b.controller, S.MAP_B: arm_b.map,
            S.N_PAIRS: n, S.N_DROPPED: int(n_dropped), S.DROPPED: dropped,
            S.MEAN_A: mean_a, S.MEAN_B: mean_b, S.MEAN_DIFFERENCE: float(d.mean()) if n else math.nan,
            S.TEST: test, S.STATISTIC: stat, S.P_VALUE: p, S.ALPHA: settings.alpha,
            S.SIGNIFICANT: bool(p < settings.alpha) if math.isfinite(p) else None,
            S.EFFECT_SIZE_NAME: EFFECT_SIZES[test], S.EFFECT_SIZE: effect,
            S.CI_LEVEL: settings.ci_level, S.CI_LOW: ci[0], S.CI_HIGH: ci[1], S.N_BOOT: settings.n_boot,
            S.LOWER: lower, S.OUTCOME: outcome,
        })
    return rows


def input_values(metrics: pa.Table, arm: Arm, refinement: int, metric: str) -> Values:
    """One input's runs at `refinement`; a non-finite value on a run not marked diverged raises."""
    need = (S.TRIAL, S.CONTROLLER, S.MAP, S.REFINEMENT, S.DIVERGED, metric)
    missing = [c for c in need if c not in metrics.column_names]
    if missing:
        raise ValueError(f"metrics table lacks columns {missing}; it must follow METRICS_SCHEMA ({S.METRICS_SCHEMA.names})")
    try:
        v = values(metrics, metric, controller=arm.controller, map=arm.map, refinement=int(refinement))
    except ValueError as exc:
        raise ValueError(f"metrics table: ({arm.controller}, {arm.map}) at refinement {refinement}: {exc}; each task "
                         f"must run once per learner, input and refinement") from exc
    bad = ~v.diverged & ~np.isfinite(v.values)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"metrics table: trial {v.trials[i]} of ({arm.controller}, {arm.map}) at refinement "
                         f"{refinement} has {metric}={v.values[i]} but is not marked diverged")
    return v


def align_by_trial(metrics: pa.Table, arm_a: Arm, arm_b: Arm, refinement: int, settings: Settings,
                   expected: Iterable[tuple[int, int]] = ()) -> Paired:
    """Match the two inputs' runs at `refinement` by (learner, trial) (row order is irrelevant).

    A unit is dropped, with the reason, when it diverged or is missing in either input;
    `expected` lists the (learner, trial) units expected, so a unit absent from both counts too.
    """
    names = settings.check_pair(arm_a, arm_b, "align_by_trial")
    return pair(input_values(metrics, arm_a, refinement, settings.metric),
                input_values(metrics, arm_b, refinement, settings.metric), names, expected)


def pair_stats(metrics: pa.Table, settings: Settings, *, rows: Sequence[Sequence[str]] | None = None,
               n_trials: int | None = None, refinements: int | None = None) -> pa.Table:
    """STATS_SCHEMA rows for every configured pair at every refinement of `settings.experiment`.

    `rows` (the experiment's (controller, map) rows), `n_trials` and `refinements` come from the
    experiment's config; when given, a pair naming an input the experiment never runs, a trial
    outside 0..n_trials-1, or a refinement set other than 1..refinements raises.
    """
    if S.EXPERIMENT not in metrics.column_names:
        raise ValueError(f"metrics table lacks column {S.EXPERIMENT!r}; it must follow METRICS_SCHEMA")
    found = sorted(set(metrics[S.EXPERIMENT].to_pylist()))
    if found != [settings.experiment]:
        raise ValueError(f"metrics table holds experiments {found}; expected only {settings.experiment!r} (stats.experiment)")
    if rows is not None:
        allowed = [tuple(r) for r in rows]
        for p in settings.pairs:
            for role, arm in (("A", p.a), ("B", p.b)):
                if (arm.controller, arm.map) not in allowed:
                    raise ValueError(f"pair {p.id!r} input {role} ({arm.controller}, {arm.map}) is not run by experiment "
                                     f"{settings.experiment!r}; allowed (controller, map) rows: {allowed}")
    for c in (S.TRIAL, S.CONTROLLER, S.MAP, S.REFINEMENT, S.DIVERGED, settings.metric):
        if c not in metrics.column_names:
            raise ValueError(f"metrics table lacks column {c!r}; it must follow METRICS_SCHEMA ({S.METRICS_SCHEMA.names})")
    present = sorted(set(metrics[S.REFINEMENT].to_pylist()))
    if not present:
        raise ValueError(f"metrics table of {settings.experiment!r} has no runs")
    if refinements is not None and present != list(range(1, refinements + 1)):
        raise ValueError(f"metrics table has refinements {present}; expected 1..{refinements} from the experiment's "
                         f"config (stale metrics?)")
    learner_of = dict(zip(metrics[S.TRIAL].to_pylist(), learners_of(metrics).tolist()))
    expected: list[tuple[int, int]] = []
    if n_trials is not None:
        outside = sorted(set(learner_of) - set(range(n_trials)))
        if outside:
            raise ValueError(f"metrics table has trials {outside} outside 0..{n_trials - 1} (experiment trials={n_trials})")
        # Refinement experiments give each task its own learner (learner == trial); a table
        # without learners is one learner.
        default = (lambda t: t) if S.LEARNER in metrics.column_names else (lambda t: 0)
        expected = [(learner_of.get(t, default(t)), t) for t in range(n_trials)]
    inputs = sorted(set(zip(metrics[S.CONTROLLER].to_pylist(), metrics[S.MAP].to_pylist())))
    for p in settings.pairs:
        for role, arm in (("A", p.a), ("B", p.b)):
            if (arm.controller, arm.map) not in inputs:
                raise ValueError(f"pair {p.id!r} input {role} ({arm.controller}, {arm.map}) has no runs in the metrics "
                                 f"table; inputs present: {inputs}")
    last = present[-1]
    out: list[dict] = []
    for r in present:
        for i, p in enumerate(settings.pairs):
            paired = align_by_trial(metrics, p.a, p.b, r, settings, expected)
            out += compare_paired(paired.a, paired.b, p.a, p.b, settings, bootstrap_rng(settings, i, r), pair_id=p.id,
                                  refinement=r, last_refinement=r == last, n_dropped=paired.n_dropped,
                                  dropped=paired.dropped_text(), units=(paired.learners, paired.trials))
    return pa.Table.from_pylist(out, schema=S.STATS_SCHEMA)
