"""Paired statistics of two (controller, map) inputs run on the same tasks (the statistics stage).

Experiment 10 runs every task under both inverse maps, so each comparison is paired: values are
matched by trial (task) index, never by row order, and a task that diverged or is missing under
either input is dropped from that pair and counted. For every pair and refinement this module
runs the paper's one-way ANOVA (scipy's f_oneway) beside the paired tests the design calls for
(Wilcoxon signed-rank, paired t), each with its effect size, plus a percentile-bootstrap
confidence interval of the mean paired difference A - B. Results go to Parquet (STATS_SCHEMA)
and to a Markdown table in which every row names both of its inputs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from scipy import stats as sps

from g2p.artifacts import schema as S
from g2p.artifacts.parquet import provenance, read_meta, read_table, write_table, write_text
from g2p.config import ConfigError, config_hash

ANOVA, WILCOXON, PAIRED_T = "anova_f_oneway", "wilcoxon_signed_rank", "paired_t"
TESTS = (ANOVA, WILCOXON, PAIRED_T)
EFFECT_SIZES = {ANOVA: "eta_squared", WILCOXON: "rank_biserial_r", PAIRED_T: "cohens_d_z"}
TEST_LABELS = {ANOVA: "one-way ANOVA (f_oneway)", WILCOXON: "Wilcoxon signed-rank", PAIRED_T: "paired t"}
EFFECT_LABELS = {"eta_squared": "η²", "rank_biserial_r": "rank-biserial r", "cohens_d_z": "Cohen's d_z"}
ZERO_METHODS = ("wilcox", "pratt", "zsplit")
WILCOXON_METHODS = ("auto", "exact", "asymptotic")
# Float per-run metrics a comparison may use (the others are counts, flags or labels).
METRIC_COLUMNS = (S.ERROR, S.RMSE_HIP, S.RMSE_KNEE, S.FORWARD_TRAVEL, S.CHASSIS_DROP)
# A sample standard deviation (ddof=1) needs two values: t, d_z and the ANOVA's within-group
# variance are undefined below this, and a one-task bootstrap has no spread.
MIN_PAIRS = 2
# Differences of inputs that differ by a constant still scatter by a few ulps of the inputs
# (subtraction rounds); within this relative band they count as constant, where t would be
# a meaningless huge number rather than infinity.
ROUNDING = 16 * np.finfo(float).eps
# Keeps the bootstrap generators apart from the other streams derived from the root seed.
BOOTSTRAP_STREAM = 21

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


@dataclass(frozen=True)
class Arm:
    """One input of a comparison: the runs of `controller` with inverse map `map`."""

    controller: str
    map: str


@dataclass(frozen=True)
class Pair:
    """Two inputs compared on the same tasks; differences are A - B."""

    id: str
    a: Arm
    b: Arm
    published_anova_p: float | None = None


@dataclass(frozen=True)
class Settings:
    """conf/stats, validated."""

    experiment: str
    metric: str
    alpha: float
    ci_level: float
    n_boot: int
    bootstrap_seed: int
    tests: tuple[str, ...]
    zero_method: str
    wilcoxon_method: str
    controller_labels: Mapping[str, str]
    map_labels: Mapping[str, str]
    pairs: tuple[Pair, ...]

    @classmethod
    def from_config(cls, stats: Mapping[str, Any]) -> Settings:
        """Validate the `stats` config section; ConfigError names the key and what is allowed."""
        need = ("experiment", "metric", "alpha", "ci_level", "n_boot", "bootstrap_seed", "tests", "wilcoxon",
                "labels", "pairs")
        missing = [k for k in need if k not in stats]
        if missing:
            raise ConfigError(f"config keys {['stats.' + k for k in missing]} are missing (conf/stats/default.yaml)")
        for key in ("alpha", "ci_level"):
            v = stats[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1:
                raise ConfigError(f"config key stats.{key}: {v!r}; allowed: a number strictly between 0 and 1")
        for key, low in (("n_boot", 1), ("bootstrap_seed", 0)):
            v = stats[key]
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ConfigError(f"config key stats.{key}: {v!r}; allowed: an integer >= {low}")
        if stats["metric"] not in METRIC_COLUMNS:
            raise ConfigError(f"config key stats.metric: {stats['metric']!r}; allowed: {list(METRIC_COLUMNS)}")
        tests = tuple(stats["tests"])
        bad = [t for t in tests if t not in TESTS]
        if not tests or bad or len(set(tests)) != len(tests):
            raise ConfigError(f"config key stats.tests: {list(tests)!r}; allowed: a non-empty list without repeats "
                              f"of {list(TESTS)}")
        w = stats["wilcoxon"]
        if w.get("zero_method") not in ZERO_METHODS:
            raise ConfigError(f"config key stats.wilcoxon.zero_method: {w.get('zero_method')!r}; allowed: {list(ZERO_METHODS)}")
        if w.get("method") not in WILCOXON_METHODS:
            raise ConfigError(f"config key stats.wilcoxon.method: {w.get('method')!r}; allowed: {list(WILCOXON_METHODS)}")
        labels = stats["labels"]
        for part in ("controller", "map"):
            lab = labels.get(part) if isinstance(labels, Mapping) else None
            if not isinstance(lab, Mapping) or not lab or not all(isinstance(v, str) and v for v in lab.values()):
                raise ConfigError(f"config key stats.labels.{part}: {lab!r}; allowed: a non-empty mapping of "
                                  f"{part} name -> description")
        pairs = []
        if not stats["pairs"]:
            raise ConfigError("config key stats.pairs is empty; allowed: a list of {id, a, b} pairs")
        for i, p in enumerate(stats["pairs"]):
            where = f"stats.pairs[{i}]"
            if not isinstance(p, Mapping) or not all(k in p for k in ("id", "a", "b")):
                raise ConfigError(f"config key {where}: {p!r}; allowed: a mapping with keys id, a, b")
            for r in ("a", "b"):
                if not isinstance(p[r], Mapping) or set(p[r]) != {"controller", "map"}:
                    raise ConfigError(f"config key {where}.{r}: {p[r]!r}; allowed: a mapping with keys controller, map")
            arms = [Arm(str(p[r].get("controller")), str(p[r].get("map"))) for r in ("a", "b")]
            pub = p.get("published_anova_p")
            pairs.append(Pair(str(p["id"]), arms[0], arms[1], None if pub is None else float(pub)))
        settings = cls(experiment=str(stats["experiment"]), metric=str(stats["metric"]), alpha=float(stats["alpha"]),
                       ci_level=float(stats["ci_level"]), n_boot=int(stats["n_boot"]),
                       bootstrap_seed=int(stats["bootstrap_seed"]), tests=tests, zero_method=w["zero_method"],
                       wilcoxon_method=w["method"], controller_labels=dict(labels["controller"]),
                       map_labels=dict(labels["map"]), pairs=tuple(pairs))
        ids = [p.id for p in pairs]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"config key stats.pairs: pair ids {ids} repeat; allowed: unique ids")
        for i, p in enumerate(pairs):
            try:
                settings.check_pair(p.a, p.b, p.id)
            except ValueError as exc:
                raise ConfigError(f"config key stats.pairs[{i}]: {exc}") from exc
        return settings

    def describe(self, arm: Arm, role: str = "input") -> str:
        """Words for an input, e.g. "closed loop + CL map"; an unknown controller or map raises."""
        if arm.controller not in self.controller_labels:
            raise ValueError(f"{role} {arm}: controller {arm.controller!r} is unknown; allowed controllers: "
                             f"{sorted(self.controller_labels)}")
        if arm.map not in self.map_labels:
            raise ValueError(f"{role} {arm}: map {arm.map!r} is unknown; allowed maps: {sorted(self.map_labels)}")
        return f"{self.controller_labels[arm.controller]} + {self.map_labels[arm.map]}"

    def check_pair(self, arm_a: Arm, arm_b: Arm, pair_id: str) -> tuple[str, str]:
        """Descriptions of both inputs; raises for an unknown label or an input compared with itself."""
        desc = self.describe(arm_a, f"input A of pair {pair_id!r}"), self.describe(arm_b, f"input B of pair {pair_id!r}")
        if arm_a == arm_b:
            raise ValueError(f"pair {pair_id!r} compares {desc[0]!r} with itself; inputs A and B must differ")
        return desc


def load_settings(cfg: Mapping[str, Any]) -> Settings:
    """Settings from a full (or `params_of`) config holding a `stats` section."""
    if "stats" not in cfg:
        raise ConfigError("config has no `stats` section; add `- stats: default` to conf/config.yaml defaults")
    return Settings.from_config(cfg["stats"])


def bootstrap_rng(settings: Settings, pair_index: int, refinement: int) -> np.random.Generator:
    """The generator of one (pair, refinement): independent of which others are computed."""
    return np.random.default_rng([settings.bootstrap_seed, BOOTSTRAP_STREAM, int(pair_index), int(refinement)])


def bootstrap_ci(d: np.ndarray, n_boot: int, level: float, rng: np.random.Generator) -> tuple[float, float]:
    """Percentile-bootstrap interval of mean(d): resample tasks with replacement `n_boot` times."""
    d = np.asarray(d, dtype=float)
    if d.ndim != 1 or d.size < MIN_PAIRS:
        raise ValueError(f"bootstrap_ci needs a 1-D array of at least {MIN_PAIRS} differences, got shape {d.shape}")
    means = d[rng.integers(0, d.size, size=(n_boot, d.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [tail, 1.0 - tail])
    return float(lo), float(hi)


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
                   last_refinement: bool = False, n_dropped: int = 0, dropped: str = "") -> list[dict]:
    """One STATS_SCHEMA row per configured test comparing paired samples `a` and `b`.

    `a[i]` and `b[i]` must be the same task under inputs `arm_a` and `arm_b` (align_by_trial
    builds them); both must be finite. Differences are A - B. Degenerate samples (fewer than
    MIN_PAIRS tasks, all differences zero, constant samples) give NaN results with the reason in
    the `outcome` column instead of an exception.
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
    ci = bootstrap_ci(d, settings.n_boot, settings.ci_level, rng) if n >= MIN_PAIRS else (math.nan, math.nan)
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


@dataclass(frozen=True)
class Paired:
    """Values of two inputs on the tasks both ran without diverging, in trial order."""

    trials: np.ndarray
    a: np.ndarray
    b: np.ndarray
    dropped: tuple[tuple[int, str], ...]  # (trial, why) for every task left out

    @property
    def n_dropped(self) -> int:
        return len(self.dropped)

    def dropped_text(self) -> str:
        return "; ".join(f"trial {t}: {why}" for t, why in self.dropped)


# (controller, map, refinement) -> {trial: (value, diverged)}
RunIndex = dict[tuple[str, str, int], dict[int, tuple[float, bool]]]


def index_runs(metrics: pa.Table, metric: str) -> RunIndex:
    """Every run's value of `metric` keyed by input and refinement, then trial.

    Raises for a missing column, a repeated (trial, controller, map, refinement) run, or a
    non-finite value on a run not marked diverged (the table would be inconsistent).
    """
    need = (S.TRIAL, S.CONTROLLER, S.MAP, S.REFINEMENT, S.DIVERGED, metric)
    missing = [c for c in need if c not in metrics.column_names]
    if missing:
        raise ValueError(f"metrics table lacks columns {missing}; it must follow METRICS_SCHEMA ({S.METRICS_SCHEMA.names})")
    cols = {c: metrics[c].to_pylist() for c in need}
    index: RunIndex = {}
    for trial, ctrl, m, r, div, v in zip(*(cols[c] for c in need)):
        runs = index.setdefault((ctrl, m, int(r)), {})
        if int(trial) in runs:
            raise ValueError(f"metrics table has trial {trial} of ({ctrl}, {m}) at refinement {r} more than once; "
                             f"each task must run once per input and refinement")
        value = math.nan if v is None else float(v)
        if not div and not math.isfinite(value):
            raise ValueError(f"metrics table: trial {trial} of ({ctrl}, {m}) at refinement {r} has {metric}={value} "
                             f"but is not marked diverged")
        runs[int(trial)] = (value, bool(div))
    return index


def _align(index: RunIndex, arm_a: Arm, arm_b: Arm, refinement: int, names: tuple[str, str],
           trials: Iterable[int] | None) -> Paired:
    runs_a = index.get((arm_a.controller, arm_a.map, refinement), {})
    runs_b = index.get((arm_b.controller, arm_b.map, refinement), {})
    universe = sorted(set(runs_a) | set(runs_b) | set(trials or ()))
    keep, a, b, dropped = [], [], [], []
    for t in universe:
        why = []
        for name, runs in ((names[0], runs_a), (names[1], runs_b)):
            if t not in runs:
                why.append(f"missing in {name}")
            elif runs[t][1]:
                why.append(f"diverged in {name}")
        if why:
            dropped.append((t, ", ".join(why)))
        else:
            keep.append(t)
            a.append(runs_a[t][0])
            b.append(runs_b[t][0])
    return Paired(np.asarray(keep, dtype=int), np.asarray(a, dtype=float), np.asarray(b, dtype=float), tuple(dropped))


def align_by_trial(metrics: pa.Table, arm_a: Arm, arm_b: Arm, refinement: int, settings: Settings,
                   trials: Iterable[int] | None = None) -> Paired:
    """Match the two inputs' runs at `refinement` by trial index (row order is irrelevant).

    A task is dropped, with the reason, when it diverged or is missing in either input;
    `trials` lists the tasks expected (e.g. range(n_trials)) so a task absent from both counts too.
    """
    names = settings.check_pair(arm_a, arm_b, "align_by_trial")
    return _align(index_runs(metrics, settings.metric), arm_a, arm_b, int(refinement), names, trials)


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
    index = index_runs(metrics, settings.metric)
    present = sorted({r for _, _, r in index})
    if not present:
        raise ValueError(f"metrics table of {settings.experiment!r} has no runs")
    if refinements is not None and present != list(range(1, refinements + 1)):
        raise ValueError(f"metrics table has refinements {present}; expected 1..{refinements} from the experiment's "
                         f"config (stale metrics?)")
    seen_trials = {t for runs in index.values() for t in runs}
    expected: list[int] = []
    if n_trials is not None:
        expected = list(range(n_trials))
        outside = sorted(seen_trials - set(expected))
        if outside:
            raise ValueError(f"metrics table has trials {outside} outside 0..{n_trials - 1} (experiment trials={n_trials})")
    inputs = sorted({(c, m) for c, m, _ in index})
    for p in settings.pairs:
        for role, arm in (("A", p.a), ("B", p.b)):
            if (arm.controller, arm.map) not in inputs:
                raise ValueError(f"pair {p.id!r} input {role} ({arm.controller}, {arm.map}) has no runs in the metrics "
                                 f"table; inputs present: {inputs}")
    last = present[-1]
    out: list[dict] = []
    for r in present:
        for i, p in enumerate(settings.pairs):
            paired = _align(index, p.a, p.b, r, settings.check_pair(p.a, p.b, p.id), expected)
            out += compare_paired(paired.a, paired.b, p.a, p.b, settings, bootstrap_rng(settings, i, r), pair_id=p.id,
                                  refinement=r, last_refinement=r == last, n_dropped=paired.n_dropped,
                                  dropped=paired.dropped_text())
    return pa.Table.from_pylist(out, schema=S.STATS_SCHEMA)


def _num(x: float | None, spec: str) -> str:
    return "n/a" if x is None or not math.isfinite(x) else format(x, spec)


def _table_lines(rows: list[dict], with_refinement: bool, ci_label: str) -> list[str]:
    head = ["pair"] + (["refinement"] if with_refinement else []) + [
        "input A", "input B", "n (dropped)", "mean A", "mean B", f"mean A − B [{ci_label} CI]", "test", "statistic", "p",
        "effect size", "p < α", "lower mean"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        effect = f"{EFFECT_LABELS[r[S.EFFECT_SIZE_NAME]]} = {_num(r[S.EFFECT_SIZE], '.3f')}"
        sig = "n/a" if r[S.SIGNIFICANT] is None else ("yes" if r[S.SIGNIFICANT] else "no")
        stat = _num(r[S.STATISTIC], ".4g") + ("" if r[S.OUTCOME] == OK else f" ({r[S.OUTCOME]})")
        cells = [r[S.PAIR_ID]] + ([str(r[S.REFINEMENT])] if with_refinement else []) + [
            r[S.INPUT_A], r[S.INPUT_B], f"{r[S.N_PAIRS]} ({r[S.N_DROPPED]})", _num(r[S.MEAN_A], ".4f"),
            _num(r[S.MEAN_B], ".4f"),
            f"{_num(r[S.MEAN_DIFFERENCE], '+.4f')} [{_num(r[S.CI_LOW], '+.4f')}, {_num(r[S.CI_HIGH], '+.4f')}]",
            TEST_LABELS[r[S.TEST]], stat, _num(r[S.P_VALUE], ".4e"), effect, sig, r[S.LOWER] or "n/a"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def format_report(table: pa.Table, settings: Settings, title: str) -> str:
    """Markdown: the last refinement, then every refinement; each row names input A and input B."""
    rows = table.to_pylist()
    last = [r for r in rows if r[S.LAST_REFINEMENT]]
    last_r = last[0][S.REFINEMENT] if last else "n/a"
    pct = f"{settings.ci_level * 100:g} %"
    lines = [
        f"# Statistics: {title} ({settings.metric}, rad)", "",
        "Each row compares input A with input B on the same tasks, matched by trial index. A task that "
        "diverged or is missing under either input is dropped from that comparison and counted in "
        "“n (dropped)”. Mean A − B is the mean paired difference; its interval is a "
        f"{pct} percentile bootstrap ({settings.n_boot} resamples of tasks, seed {settings.bootstrap_seed}). "
        "The ANOVA treats the two inputs as independent groups, as the paper did; the Wilcoxon "
        f"signed-rank (zero_method={settings.zero_method}) and paired t tests use the pairing. "
        "Effect sizes: η² (ANOVA), matched-pairs rank-biserial r (Wilcoxon; positive: A above B), "
        f"Cohen's d_z = mean(A − B) / sd(A − B) (paired t). “p < α” uses α = {settings.alpha:g}. "
        f"“lower mean” names the input with the lower mean {settings.metric}.", "",
        f"## Last refinement (r = {last_r})", "",
    ]
    lines += _table_lines(last, False, pct)
    published = [p for p in settings.pairs if p.published_anova_p is not None]
    if published:
        lines += ["", "Published one-way ANOVA p-values (paper, scipy f_oneway, last refinement) beside this run's:", ""]
        for p in published:
            mine = [r for r in last if r[S.PAIR_ID] == p.id and r[S.TEST] == ANOVA]
            here = _num(mine[0][S.P_VALUE], ".4e") if mine else "not computed"
            lines.append(f"- {settings.describe(p.a)} vs {settings.describe(p.b)}: published p = "
                         f"{p.published_anova_p:.4e}; this run p = {here}")
    lines += ["", "## Every refinement", ""]
    lines += _table_lines(rows, True, pct)
    drops = {(r[S.PAIR_ID], r[S.REFINEMENT]): r for r in rows if r[S.N_DROPPED]}
    if drops:
        lines += ["", "## Dropped tasks", ""]
        lines += [f"- {r[S.INPUT_A]} vs {r[S.INPUT_B]}, refinement {r[S.REFINEMENT]}: {r[S.DROPPED]}"
                  for r in drops.values()]
    outcomes = sorted({r[S.OUTCOME] for r in rows} - {OK})
    if outcomes:
        lines += ["", "## Results not computed", ""] + [f"- {o}: {OUTCOME_TEXT[o]}" for o in outcomes]
    return "\n".join(lines) + "\n"


def write_stats(cfg: Mapping[str, Any], metrics_path: str | Path, out_parquet: str | Path,
                out_markdown: str | Path) -> tuple[Path, Path]:
    """The statistics stage: pair_stats of the configured experiment, to Parquet and Markdown.

    `cfg` holds `stats` and `experiment.<stats.experiment>` (the rule's params).
    """
    settings = load_settings(cfg)
    exps = cfg.get("experiment", {})
    if settings.experiment not in exps:
        raise ConfigError(f"config key stats.experiment: {settings.experiment!r} is not a configured experiment; "
                          f"allowed: {sorted(exps)}")
    exp = exps[settings.experiment]
    metrics = read_table(metrics_path)
    table = pair_stats(metrics, settings, rows=exp.get("rows"), n_trials=int(exp["trials"]),
                       refinements=int(exp["refinements"]))
    meta = provenance(config_hash(cfg["stats"]), settings.bootstrap_seed,
                      {"sources": [str(metrics_path)], "experiment_config_hash": config_hash(exp),
                       "metrics_config_hash": read_meta(metrics_path).get("g2p.config_hash", "")})
    pq_path = write_table(table, out_parquet, meta)
    title = f"experiment {exp.get('number', '?')}, {exp.get('title', settings.experiment)}"
    md_path = write_text(format_report(table, settings, title), out_markdown)
    for r in table.filter(table[S.LAST_REFINEMENT]).to_pylist():
        print(f"refinement {r[S.REFINEMENT]} | {r[S.INPUT_A]} vs {r[S.INPUT_B]} | {r[S.TEST]}: "
              f"statistic={r[S.STATISTIC]:.4g} p={r[S.P_VALUE]:.4e} n={r[S.N_PAIRS]} dropped={r[S.N_DROPPED]} "
              f"({r[S.OUTCOME]})")
    return pq_path, md_path
