"""The statistics stage: each test against scipy and by hand, pairing by trial, dropping, report."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pyarrow as pa
import pytest
from scipy import stats as sps

from g2p.analysis import bootstrap as bs
from g2p.analysis import population as pop
from g2p.analysis import stats as st
from g2p.analysis import stats_report as sr
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import read_meta, read_table
from g2p.config import ConfigError, load

INPUTS = (("open", "ol_map"), ("closed", "cl_map"), ("open", "cl_map"), ("closed", "ol_map"))
# Mean offsets of each input above the task's own difficulty: the closed pair differs a little,
# the open pair a lot, so a p-value attached to the wrong pair would show.
OFFSET = {("open", "ol_map"): 0.0, ("open", "cl_map"): 0.05, ("closed", "cl_map"): -0.04, ("closed", "ol_map"): -0.035}
CLOSED_PAIR, OPEN_PAIR = "closed_loop_cl_map_vs_ol_map", "open_loop_ol_map_vs_cl_map"


@pytest.fixture(scope="module")
def cfg() -> dict:
    return load(["preset=quick", "stats.n_boot=2000"])


@pytest.fixture(scope="module")
def settings(cfg) -> st.Settings:
    return st.load_settings(cfg)


def values(n_trials: int, n_ref: int, seed: int = 7) -> dict[tuple[str, str], np.ndarray]:
    """Synthetic errors, shape (refinements, trials), per (controller, map); task difficulty is shared."""
    rng = np.random.default_rng(seed)
    task = rng.uniform(0.1, 0.3, size=n_trials)
    return {k: task[None, :] + OFFSET[k] + rng.normal(0.0, 0.01, size=(n_ref, n_trials)) for k in INPUTS}


def metrics_table(vals: dict[tuple[str, str], np.ndarray], diverged: set = frozenset(), missing: set = frozenset(),
                  experiment: str = "switched_maps") -> pa.Table:
    """A switched_maps metrics table (METRICS_SCHEMA); keys of `diverged`/`missing`: (ctrl, map, r, trial)."""
    rows = []
    for (ctrl, m), v in vals.items():
        for r in range(v.shape[0]):
            for t in range(v.shape[1]):
                key = (ctrl, m, r + 1, t)
                if key in missing:
                    continue
                div = key in diverged
                err = math.nan if div else float(v[r, t])
                rows.append({S.EXPERIMENT: experiment, S.TRIAL: t, S.LEARNER: t, S.CONTROLLER: ctrl, S.CONDITION: "babbling=60s",
                             S.CONDITION_VALUE: 60.0, S.MAP: m, S.REFINEMENT: r + 1, S.PLANT: "in_air",
                             S.RMSE_HIP: err, S.RMSE_KNEE: err, S.ERROR: err, S.N_FRAMES: 1000,
                             S.FORWARD_TRAVEL: math.nan if div else 0.0, S.CHASSIS_DROP: math.nan if div else 0.0,
                             S.DIVERGED: div, S.DIVERGENCE_REASON: "non-finite state" if div else ""})
    return pa.Table.from_pylist(rows, schema=S.METRICS_SCHEMA)


def by_test(rows: list[dict]) -> dict[str, dict]:
    return {r[S.TEST]: r for r in rows}


CL, OL_CLOSED = st.Arm("closed", "cl_map"), st.Arm("closed", "ol_map")


def compare(a, b, settings, seed=0, **kw):
    return by_test(st.compare_paired(a, b, CL, OL_CLOSED, settings, np.random.default_rng(seed), pair_id="p",
                                     refinement=1, **kw))


def test_each_test_matches_scipy(settings):
    rng = np.random.default_rng(1)
    a = rng.normal(0.2, 0.05, 20)
    b = a + rng.normal(0.02, 0.03, 20)
    rows = compare(a, b, settings)
    f = sps.f_oneway(a, b)
    w = sps.wilcoxon(a - b)
    t = sps.ttest_rel(a, b)
    assert rows["anova_f_oneway"][S.STATISTIC] == pytest.approx(f.statistic, rel=1e-12)
    assert rows["anova_f_oneway"][S.P_VALUE] == pytest.approx(f.pvalue, rel=1e-12)
    assert rows["wilcoxon_signed_rank"][S.STATISTIC] == pytest.approx(w.statistic)
    assert rows["wilcoxon_signed_rank"][S.P_VALUE] == pytest.approx(w.pvalue, rel=1e-12)
    assert rows["paired_t"][S.STATISTIC] == pytest.approx(t.statistic, rel=1e-12)
    assert rows["paired_t"][S.P_VALUE] == pytest.approx(t.pvalue, rel=1e-12)
    # Effect sizes from their definitions: eta^2 = F df1 / (F df1 + df2); for two-sided scipy
    # reports T = min(R+, R-), so |r| = 1 - 2 T / (n (n + 1) / 2) without zeros or ties.
    n = a.size
    assert rows["anova_f_oneway"][S.EFFECT_SIZE] == pytest.approx(f.statistic / (f.statistic + 2 * n - 2))
    assert abs(rows["wilcoxon_signed_rank"][S.EFFECT_SIZE]) == pytest.approx(1 - 2 * w.statistic / (n * (n + 1) / 2))
    assert rows["wilcoxon_signed_rank"][S.EFFECT_SIZE] < 0  # A is below B on most tasks
    d = a - b
    assert rows["paired_t"][S.EFFECT_SIZE] == pytest.approx(d.mean() / d.std(ddof=1))
    assert rows["paired_t"][S.EFFECT_SIZE] == pytest.approx(t.statistic / math.sqrt(n))
    for r in rows.values():
        assert r[S.N_PAIRS] == n and r[S.OUTCOME] == st.OK
        assert r[S.MEAN_DIFFERENCE] == pytest.approx(d.mean())
        assert r[S.SIGNIFICANT] == (r[S.P_VALUE] < settings.alpha)
        assert r[S.LOWER] == "closed loop + CL map"


def test_values_by_hand(settings):
    # a - b = (1, 2, 2): mean 5/3, sd 1/sqrt(3), so t = 5 on 2 df and p = 1 - 5/sqrt(27)
    # (the t(2) CDF is 1/2 + t / (2 sqrt(t^2 + 2))); groups (1,2,3) vs (0,0,1): F = 6.25, eta^2 = 25/41.
    rows = compare([1.0, 2.0, 3.0], [0.0, 0.0, 1.0], settings)
    assert rows["paired_t"][S.STATISTIC] == pytest.approx(5.0)
    assert rows["paired_t"][S.P_VALUE] == pytest.approx(1 - 5 / math.sqrt(27))
    assert rows["paired_t"][S.EFFECT_SIZE] == pytest.approx(5 / math.sqrt(3))
    assert rows["anova_f_oneway"][S.STATISTIC] == pytest.approx(6.25)
    assert rows["anova_f_oneway"][S.EFFECT_SIZE] == pytest.approx(25 / 41)
    assert rows["wilcoxon_signed_rank"][S.EFFECT_SIZE] == pytest.approx(1.0)  # A above B on every task
    assert rows["paired_t"][S.MEAN_DIFFERENCE] == pytest.approx(5 / 3)
    assert rows["paired_t"][S.LOWER] == "closed loop + OL map"


def test_rank_biserial_zero_methods():
    d = np.array([0.0, 1.0, -2.0, 3.0])
    # wilcox: ranks of (1, 2, 3) -> R+ = 4, R- = 2; pratt: ranks of (0, 1, 2, 3) = (1..4), R+ = 6, R- = 3;
    # zsplit: as pratt with the zero's rank 1 split -> R+ = 6.5, R- = 3.5 over 10.
    assert st.rank_biserial(d, "wilcox") == pytest.approx(2 / 6)
    assert st.rank_biserial(d, "pratt") == pytest.approx(3 / 9)
    assert st.rank_biserial(d, "zsplit") == pytest.approx(3 / 10)


def test_pairing_is_by_trial_not_row_order(settings):
    vals = values(12, 3)
    table = metrics_table(vals)
    shuffled = table.take(np.random.default_rng(3).permutation(table.num_rows))
    assert shuffled[S.TRIAL].to_pylist() != table[S.TRIAL].to_pylist()
    one, two = st.pair_stats(table, settings), st.pair_stats(shuffled, settings)
    assert one.to_pylist() == two.to_pylist()
    # And the pairing is the trial's own: the paired t equals scipy on the trial-matched arrays.
    row = [r for r in two.to_pylist() if r[S.PAIR_ID] == OPEN_PAIR and r[S.REFINEMENT] == 2 and r[S.TEST] == "paired_t"][0]
    ref = sps.ttest_rel(vals[("open", "ol_map")][1], vals[("open", "cl_map")][1])
    assert row[S.P_VALUE] == pytest.approx(ref.pvalue, rel=1e-12)
    assert row[S.INPUT_A] == "open loop + OL map" and row[S.INPUT_B] == "open loop + CL map"


def test_each_p_value_belongs_to_its_pair(settings):
    # The open pair differs by 0.05 rad, the closed pair by 0.005: their paired-t p-values must
    # equal scipy on their own inputs, in the configured A/B orientation.
    vals = values(15, 2)
    res = st.pair_stats(metrics_table(vals), settings).to_pylist()
    for r in res:
        a = vals[(r[S.CONTROLLER_A], r[S.MAP_A])][r[S.REFINEMENT] - 1]
        b = vals[(r[S.CONTROLLER_B], r[S.MAP_B])][r[S.REFINEMENT] - 1]
        if r[S.TEST] == "paired_t":
            assert r[S.P_VALUE] == pytest.approx(sps.ttest_rel(a, b).pvalue, rel=1e-12)
    last = {(r[S.PAIR_ID], r[S.TEST]): r for r in res if r[S.LAST_REFINEMENT]}
    assert {r[S.REFINEMENT] for r in last.values()} == {2}
    assert len(last) == 2 * len(settings.tests)
    assert last[(CLOSED_PAIR, "paired_t")][(S.CONTROLLER_A)] == "closed"
    assert last[(CLOSED_PAIR, "paired_t")][S.MAP_A] == "cl_map" and last[(CLOSED_PAIR, "paired_t")][S.MAP_B] == "ol_map"
    assert last[(OPEN_PAIR, "paired_t")][S.MEAN_DIFFERENCE] == pytest.approx(-0.05, abs=0.01)
    assert last[(CLOSED_PAIR, "paired_t")][S.MEAN_DIFFERENCE] == pytest.approx(-0.005, abs=0.01)
    assert last[(OPEN_PAIR, "paired_t")][S.LOWER] == "open loop + OL map"


def test_diverged_and_missing_runs_are_dropped_and_counted(settings):
    vals = values(10, 3)
    table = metrics_table(vals, diverged={("closed", "ol_map", 3, 2)}, missing={("closed", "cl_map", 3, 7)})
    res = st.pair_stats(table, settings, n_trials=10, refinements=3).to_pylist()
    closed = by_test([r for r in res if r[S.PAIR_ID] == CLOSED_PAIR and r[S.REFINEMENT] == 3])
    keep = [t for t in range(10) if t not in (2, 7)]
    a, b = vals[("closed", "cl_map")][2, keep], vals[("closed", "ol_map")][2, keep]
    for r in closed.values():
        assert (r[S.N_PAIRS], r[S.N_DROPPED]) == (8, 2)
        assert "trial 2: diverged in closed loop + OL map" in r[S.DROPPED]
        assert "trial 7: missing in closed loop + CL map" in r[S.DROPPED]
    assert closed["wilcoxon_signed_rank"][S.P_VALUE] == pytest.approx(sps.wilcoxon(a - b).pvalue, rel=1e-12)
    assert closed["anova_f_oneway"][S.P_VALUE] == pytest.approx(sps.f_oneway(a, b).pvalue, rel=1e-12)
    assert closed["paired_t"][S.MEAN_A] == pytest.approx(a.mean())
    others = [r for r in res if not (r[S.PAIR_ID] == CLOSED_PAIR and r[S.REFINEMENT] == 3)]
    assert all(r[S.N_DROPPED] == 0 and r[S.N_PAIRS] == 10 for r in others)
    # A task absent from both inputs counts once it is expected.
    res = st.pair_stats(metrics_table(values(10, 3)), settings, n_trials=11).to_pylist()
    assert all(r[S.N_DROPPED] == 1 and r[S.DROPPED] == "trial 10: missing in closed loop + CL map, missing in "
               "closed loop + OL map" for r in res if r[S.PAIR_ID] == CLOSED_PAIR)


def test_align_by_trial_returns_matched_arrays(settings):
    vals = values(6, 1)
    table = metrics_table(vals, diverged={("open", "cl_map", 1, 0)})
    paired = st.align_by_trial(table.take(np.arange(table.num_rows)[::-1]), st.Arm("open", "ol_map"),
                               st.Arm("open", "cl_map"), 1, settings)
    assert paired.trials.tolist() == [1, 2, 3, 4, 5]
    np.testing.assert_array_equal(paired.a, vals[("open", "ol_map")][0, 1:])
    np.testing.assert_array_equal(paired.b, vals[("open", "cl_map")][0, 1:])
    assert paired.dropped == ((0, 0, "diverged in open loop + CL map"),)


def test_one_level_bootstrap_is_scipys_percentile_interval():
    rng = np.random.default_rng(5)
    d = rng.normal(0.3, 1.0, 200)
    lo, hi = bs.one_level([d], bs.nanmean, 4000, 0.95, np.random.default_rng(11))
    ref = sps.bootstrap((d,), np.mean, n_resamples=4000, method="percentile", rng=np.random.default_rng(11))
    assert (lo, hi) == pytest.approx((ref.confidence_interval.low, ref.confidence_interval.high), rel=1e-12)
    # The percentile interval of a mean of 200 normal values is close to mean +- 1.96 se.
    se = d.std(ddof=0) / math.sqrt(d.size)
    assert lo == pytest.approx(d.mean() - 1.96 * se, abs=0.15 * se * 1.96)
    assert hi == pytest.approx(d.mean() + 1.96 * se, abs=0.15 * se * 1.96)
    assert bs.one_level([d], bs.nanmean, 4000, 0.95, np.random.default_rng(12)) != (lo, hi)
    narrow = bs.one_level([d], bs.nanmean, 4000, 0.5, np.random.default_rng(11))
    assert lo < narrow[0] < narrow[1] < hi
    # Paired: one set of indices for both samples, so a constant shift has a zero-width interval.
    assert bs.one_level([d, d - 0.25], bs.mean_diff, 500, 0.95, np.random.default_rng(1)) == pytest.approx((0.25, 0.25))
    assert bs.one_level([d[:1]], bs.nanmean, 100, 0.95, np.random.default_rng(1)) is None
    with pytest.raises(ValueError, match="equal lengths"):
        bs.one_level([d, d[:5]], bs.mean_diff, 100, 0.95, np.random.default_rng(1))


def test_crossed_bootstrap_by_hand():
    # 2 learners x 2 tasks: a resample draws (learner rows) and (task columns) independently, so
    # each of the 4 x 4 = 16 equally likely (row pair, column pair) draws gives the mean of the
    # selected cells. Rows r and columns c of y = [[0, 1], [2, 4]]: the 16 means are enumerated.
    y = np.array([[0.0, 1.0], [2.0, 4.0]])
    means = sorted(y[np.ix_(r, c)].mean() for r in ((0, 0), (0, 1), (1, 0), (1, 1))
                   for c in ((0, 0), (0, 1), (1, 0), (1, 1)))
    assert means[0] == 0.0 and means[-1] == 4.0 and np.mean(means) == pytest.approx(y.mean())
    lo, hi = bs.crossed_bootstrap(y, bs.nanmean, 200_000, 0.5, np.random.default_rng(0))
    want = np.quantile(means * 1, [0.25, 0.75])  # quantiles of the exact bootstrap distribution
    assert (lo, hi) == pytest.approx(tuple(want), abs=0.05)
    assert bs.crossed_point(y, bs.nanmean) == pytest.approx(1.75)
    # One task draw shared by the resampled learners: with no learner effect and a strong task
    # effect, the interval is as wide as a bootstrap over tasks alone, not sqrt(L) narrower.
    rng = np.random.default_rng(3)
    task = rng.normal(0.0, 1.0, 30)
    grid = np.tile(task, (10, 1)) + rng.normal(0.0, 1e-6, (10, 30))
    c = bs.crossed_bootstrap(grid, bs.nanmean, 4000, 0.95, np.random.default_rng(4))
    t = bs.one_level([task], bs.nanmean, 4000, 0.95, np.random.default_rng(4))
    assert (c[1] - c[0]) == pytest.approx(t[1] - t[0], rel=0.15)
    # NaN cells (diverged runs) are left out of every mean, never averaged.
    holes = y.copy()
    holes[1, 1] = np.nan
    assert bs.crossed_point(holes, bs.nanmean) == pytest.approx(1.0)
    assert bs.crossed_bootstrap(y[:1], bs.nanmean, 10, 0.95, np.random.default_rng(0)) is None


def test_nansd_is_numpys_sample_sd_of_the_finite_cells():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(7, 40))
    x[rng.random(x.shape) < 0.2] = np.nan
    x[3, 1:] = np.nan  # one finite cell: no sd
    want = np.array([np.std(r[np.isfinite(r)], ddof=1) if np.isfinite(r).sum() > 1 else np.nan for r in x])
    np.testing.assert_allclose(bs.nansd(x), want, rtol=1e-12)
    assert np.isnan(bs.nansd(x)[3])
    np.testing.assert_allclose(bs.diff_of_sds(x, 2 * x), -want, rtol=1e-12)


def test_crossed_bootstrap_covers_the_population_mean():
    # 1000 synthetic studies: 8 learners x 15 tasks with learner, task and interaction effects.
    rng = np.random.default_rng(2026)
    n_studies, n_l, n_t, mu = 1000, 8, 15, 0.4
    hits = 0
    for _ in range(n_studies):
        y = (mu + rng.normal(0, 0.06, (n_l, 1)) + rng.normal(0, 0.08, (1, n_t)) + rng.normal(0, 0.04, (n_l, n_t)))
        lo, hi = bs.crossed_bootstrap(y, bs.nanmean, 400, 0.95, rng)
        hits += lo <= mu <= hi
    assert 0.92 <= hits / n_studies <= 0.98, hits / n_studies


def test_population_estimate_picks_the_design():
    learners, trials = np.repeat([0, 1, 2], 4), np.tile(np.arange(4), 3)
    v = np.arange(12, dtype=float)
    e = pop.estimate(bs.nanmean, learners, trials, [v], 500, 0.95, np.random.default_rng(0))
    assert (e.design, e.n_learners, e.n_tasks) == (pop.CROSSED, 3, 4) and e.value == pytest.approx(5.5)
    nested = pop.estimate(bs.nanmean, np.arange(6), np.arange(6), [v[:6]], 500, 0.95, np.random.default_rng(0))
    assert nested.design == pop.NESTED and nested.ci[0] < 2.5 < nested.ci[1]
    spread = pop.per_map(st.Values(learners, trials, v, np.zeros(12, bool)))
    assert spread.means.tolist() == [1.5, 5.5, 9.5] and spread.sd == pytest.approx(4.0)
    assert (spread.min, spread.max) == (1.5, 9.5)
    pct, (lo, hi), inside = pop.percentile_of(5.5, spread.means, 0.95, "mean")
    assert pct == pytest.approx(50.0) and inside and lo == pytest.approx(1.5 + 0.025 * 8)
    assert not pop.percentile_of(12.0, spread.means, 0.95, "mean")[2]


def test_population_summary_per_group():
    # Two groups: a crossed one (3 maps x 4 tasks) and a nested one (each task its own learner),
    # with one diverged run counted and left out of the mean.
    rows = []
    for m in range(3):
        for t in range(4):
            rows.append((t, m, "open", "", 0.3 + 0.1 * m + 0.01 * t, m == 2 and t == 3))
    rows += [(t, t, "closed", "babbling=60s", 0.1 + 0.01 * t, False) for t in range(5)]
    table = pa.Table.from_pylist([
        {S.EXPERIMENT: "x", S.TRIAL: t, S.LEARNER: m, S.CONTROLLER: c, S.CONDITION: cond, S.CONDITION_VALUE: math.nan,
         S.MAP: "main", S.REFINEMENT: 0, S.PLANT: "in_air", S.RMSE_HIP: e, S.RMSE_KNEE: e,
         S.ERROR: math.nan if div else e, S.N_FRAMES: 10, S.FORWARD_TRAVEL: 0.0, S.CHASSIS_DROP: 0.0, S.DIVERGED: div,
         S.DIVERGENCE_REASON: "x" if div else ""} for t, m, c, cond, e, div in rows], schema=S.METRICS_SCHEMA)
    out = {r["controller"]: r for r in pop.population_summary(table, 500, 0.95, lambda key: np.random.default_rng(1))
           .to_pylist()}
    crossed, nested = out["open"], out["closed"]
    assert (crossed["design"], crossed["n_learners"], crossed["n_tasks"], crossed["n_runs"], crossed["n_diverged"]) == \
        (pop.CROSSED, 3, 4, 12, 1)
    ok = [e for t, m, c, _, e, div in rows if c == "open" and not div]
    assert crossed["mean"] == pytest.approx(np.mean(ok))
    per_map = [np.mean([e for t, m, c, _, e, div in rows if c == "open" and m == k and not div]) for k in range(3)]
    assert crossed["map_sd"] == pytest.approx(np.std(per_map, ddof=1))
    assert (crossed["map_min"], crossed["map_max"]) == (pytest.approx(min(per_map)), pytest.approx(max(per_map)))
    assert crossed["ci_low"] < crossed["mean"] < crossed["ci_high"]
    assert (nested["design"], nested["n_learners"], nested["n_tasks"]) == (pop.NESTED, 5, 5)
    assert nested["mean"] == pytest.approx(0.12)
    # A table without the learner column is one learner: one level over tasks.
    one = pop.population_summary(table.drop_columns([S.LEARNER]).filter(pa.compute.equal(table[S.LEARNER], 0)),
                                 500, 0.95, lambda key: np.random.default_rng(1)).to_pylist()
    assert {r["design"] for r in one} == {pop.NESTED} and {r["n_learners"] for r in one} == {1}


def test_the_same_runs_get_the_same_interval_under_any_name():
    # delay 0 shares cyclical's closed loop, and at refinement 1 a CL-map run and an OL-map run are
    # the same computation: each table names them apart, yet one sample draws one interval.
    # A different sample draws another.
    rng = np.random.default_rng(3)
    err = {(m, t): 0.1 + 0.02 * m + 0.01 * rng.uniform() for m in range(3) for t in range(6)}
    groups = [("cyclical", "closed", "", "main"), ("delay", "closed", "delay=0", "main"), ("delay", "closed", "delay=2", "main"),
              ("switched_maps", "closed", "", "cl_map"), ("switched_maps", "closed", "", "ol_map")]
    rows = []
    for exp, c, cond, mp in groups:
        bump = 0.05 if cond == "delay=2" else 0.0
        rows += [{S.EXPERIMENT: exp, S.TRIAL: t, S.LEARNER: m, S.CONTROLLER: c, S.CONDITION: cond,
                  S.CONDITION_VALUE: math.nan, S.MAP: mp, S.REFINEMENT: 1, S.PLANT: "in_air", S.RMSE_HIP: e,
                  S.RMSE_KNEE: e, S.ERROR: e + bump, S.N_FRAMES: 10, S.FORWARD_TRAVEL: 0.0, S.CHASSIS_DROP: 0.0,
                  S.DIVERGED: False, S.DIVERGENCE_REASON: ""} for (m, t), e in err.items()]
    table = pa.Table.from_pylist(rows, schema=S.METRICS_SCHEMA)
    out = {(r[S.EXPERIMENT], r[S.CONDITION], r[S.MAP]): (r["ci_low"], r["ci_high"])
           for r in pop.population_summary(table, 300, 0.95, pop.group_rngs(2019)).to_pylist()}
    same = {out[("cyclical", "", "main")], out[("delay", "delay=0", "main")], out[("switched_maps", "", "cl_map")],
            out[("switched_maps", "", "ol_map")]}
    assert len(same) == 1, out
    lo, hi = out[("delay", "delay=2", "main")]
    assert (lo - 0.05, hi - 0.05) != pytest.approx(next(iter(same)), abs=1e-12)  # another sample, another draw


def test_bootstrap_in_pair_stats_is_seeded(settings):
    table = metrics_table(values(12, 2))
    one, two = st.pair_stats(table, settings).to_pylist(), st.pair_stats(table, settings).to_pylist()
    assert [(r[S.CI_LOW], r[S.CI_HIGH]) for r in one] == [(r[S.CI_LOW], r[S.CI_HIGH]) for r in two]
    for r in one:
        assert r[S.CI_LOW] <= r[S.MEAN_DIFFERENCE] <= r[S.CI_HIGH]
        assert r[S.N_BOOT] == 2000 and r[S.CI_LEVEL] == 0.95
    other = st.pair_stats(table, replace(settings, bootstrap_seed=settings.bootstrap_seed + 1)).to_pylist()
    assert [r[S.CI_LOW] for r in other] != [r[S.CI_LOW] for r in one]
    assert [r[S.P_VALUE] for r in other] == [r[S.P_VALUE] for r in one]


def test_degenerate_inputs_give_outcomes_not_crashes(settings):
    one = compare([0.2], [0.1], settings)
    assert all(r[S.OUTCOME] == st.TOO_FEW and math.isnan(r[S.P_VALUE]) and r[S.SIGNIFICANT] is None
               for r in one.values())
    assert math.isnan(one["paired_t"][S.CI_LOW]) and one["paired_t"][S.N_PAIRS] == 1
    none = compare([], [], settings)
    assert all(r[S.OUTCOME] == st.TOO_FEW and r[S.N_PAIRS] == 0 and r[S.LOWER] == "" for r in none.values())
    same = compare([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], settings)
    assert same["paired_t"][S.OUTCOME] == st.ALL_ZERO and same["wilcoxon_signed_rank"][S.OUTCOME] == st.ALL_ZERO
    assert math.isnan(same["paired_t"][S.STATISTIC]) and same["paired_t"][S.LOWER] == "neither (equal means)"
    # Identical groups are still a valid ANOVA: F = 0, p = 1.
    assert same["anova_f_oneway"][S.OUTCOME] == st.OK
    assert same["anova_f_oneway"][S.STATISTIC] == pytest.approx(0.0) and same["anova_f_oneway"][S.P_VALUE] == pytest.approx(1.0)
    assert (same["paired_t"][S.CI_LOW], same["paired_t"][S.CI_HIGH]) == (0.0, 0.0)
    # exactly, where scipy's sums of squares leave a residue of either sign (p = NaN on some draws)
    draws = [np.random.default_rng(s).uniform(0, 1, 50) for s in range(40)]
    assert any(math.isnan(sps.f_oneway(x, x.copy()).pvalue) for x in draws)
    for x in draws:
        r = compare(x, x.copy(), settings)["anova_f_oneway"]
        assert (r[S.STATISTIC], r[S.P_VALUE], r[S.EFFECT_SIZE], r[S.OUTCOME]) == (0.0, 1.0, 0.0, st.OK)
    shifted = compare([0.1, 0.2, 0.3], [0.0, 0.1, 0.2], settings)
    assert shifted["paired_t"][S.OUTCOME] == st.CONSTANT_DIFF and math.isnan(shifted["paired_t"][S.EFFECT_SIZE])
    flat = compare([0.2, 0.2, 0.2], [0.1, 0.1, 0.1], settings)
    assert flat["anova_f_oneway"][S.OUTCOME] == st.ZERO_WITHIN
    # Every run of one input diverged at a refinement: n = 0 there, with every task counted.
    table = metrics_table(values(4, 2), diverged={("closed", "ol_map", 2, t) for t in range(4)})
    res = [r for r in st.pair_stats(table, settings).to_pylist() if r[S.PAIR_ID] == CLOSED_PAIR and r[S.REFINEMENT] == 2]
    assert all(r[S.N_PAIRS] == 0 and r[S.N_DROPPED] == 4 and r[S.OUTCOME] == st.TOO_FEW for r in res)


def test_markdown_names_both_inputs_in_every_row(settings):
    table = st.pair_stats(metrics_table(values(8, 3), diverged={("open", "cl_map", 3, 1)}), settings)
    md = sr.format_report(table, settings, "experiment 10, switched maps")
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith(("| pair", "| ---"))]
    assert len(rows) == 2 * len(settings.tests) * 4  # last refinement, then refinements 1..3
    pairs = {CLOSED_PAIR: ("closed loop + CL map", "closed loop + OL map"),
             OPEN_PAIR: ("open loop + OL map", "open loop + CL map")}
    for ln in rows:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        a, b = pairs[cells[0]]
        assert a in cells and b in cells
        assert cells[-1] in (a, b)  # which input is lower
    last = {(r[S.PAIR_ID], r[S.TEST]): r for r in table.to_pylist() if r[S.LAST_REFINEMENT]}
    anova = last[(CLOSED_PAIR, "anova_f_oneway")]
    assert f"this run p = {anova[S.P_VALUE]:.4e}" in md
    assert "published p = 3.0927e-04" in md and "published p = 1.0234e-07" in md
    assert "trial 1: diverged in open loop + CL map" in md
    # how the Wilcoxon p was computed (scipy's rule for method=auto), and that A − B follows each pair's order
    assert "signed-rank (zero_method=wilcox, method=auto: the exact null distribution for n ≤ 50 without ties" in md
    assert "each pair's A and B are in its configured order (stats.pairs)" in md


def test_write_stats_end_to_end(cfg, tmp_path):
    from g2p.artifacts.parquet import provenance, write_table

    metrics = tmp_path / "metrics" / "switched_maps.parquet"
    write_table(metrics_table(values(5, 3)), metrics, provenance("abc", 0))
    exp = {**cfg["experiment"]["switched_maps"], "trials": 5, "refinements": 3}
    job_cfg = {"stats": cfg["stats"], "experiment": {"switched_maps": exp}}
    pq_path, md_path = sr.write_stats(job_cfg, metrics, tmp_path / "stats.parquet", tmp_path / "stats.md")
    out = read_table(pq_path)
    assert out.schema.equals(S.STATS_SCHEMA, check_metadata=False)
    assert out.num_rows == 3 * 2 * len(cfg["stats"]["tests"])
    meta = read_meta(pq_path)
    assert meta["g2p.seed"] == str(cfg["stats"]["bootstrap_seed"]) and meta["g2p.metrics_config_hash"] == "abc"
    assert str(metrics) in meta["g2p.sources"]
    assert md_path.read_text().startswith("# Statistics: experiment 10, Switched inverse maps")
    with pytest.raises(ValueError, match=r"refinements \[1, 2, 3\]; expected 1..4"):
        sr.write_stats({**job_cfg, "experiment": {"switched_maps": {**exp, "refinements": 4}}}, metrics,
                       tmp_path / "x.parquet", tmp_path / "x.md")


def test_bad_inputs_raise_clear_errors(cfg, settings):
    with pytest.raises(ValueError, match=r"map 'xl_map' is unknown; allowed maps: \['cl_map', 'ol_map'\]"):
        st.compare_paired([0.1, 0.2], [0.1, 0.3], CL, st.Arm("closed", "xl_map"), settings, np.random.default_rng(0),
                          pair_id="p", refinement=1)
    with pytest.raises(ValueError, match=r"controller 'half' is unknown"):
        settings.describe(st.Arm("half", "cl_map"))
    with pytest.raises(ValueError, match=r"has 3 values but input B \(closed loop \+ OL map\) has 2.*equal length"):
        compare([0.1, 0.2, 0.3], [0.1, 0.2], settings)
    with pytest.raises(ValueError, match=r"non-finite values at positions \[1\]"):
        compare([0.1, math.nan, 0.3], [0.1, 0.2, 0.3], settings)
    with pytest.raises(ValueError, match=r"with itself"):
        st.compare_paired([0.1, 0.2], [0.1, 0.3], CL, CL, settings, np.random.default_rng(0), pair_id="p", refinement=1)
    bad_pair = {**cfg["stats"], "pairs": [{"id": "x", "a": {"controller": "closed", "map": "cl_map"},
                                           "b": {"controller": "closed", "map": "mid_map"}}]}
    with pytest.raises(ConfigError, match=r"stats.pairs\[0\].*'mid_map' is unknown"):
        st.Settings.from_config(bad_pair)
    for key, value in (("alpha", 1.5), ("ci_level", 0), ("n_boot", 0), ("tests", ["anova", "paired_t"]),
                       ("metric", "trial")):
        with pytest.raises(ConfigError, match=rf"stats.{key}: .*allowed"):
            st.Settings.from_config({**cfg["stats"], key: value})
    with pytest.raises(ConfigError, match=r"stats.wilcoxon.zero_method"):
        st.Settings.from_config({**cfg["stats"], "wilcoxon": {"zero_method": "drop", "method": "auto"}})
    with pytest.raises(ValueError, match=r"holds experiments \['refine_same_task'\]"):
        st.pair_stats(metrics_table(values(3, 1), experiment="refine_same_task"), settings)
    dup = metrics_table(values(3, 1))
    with pytest.raises(ValueError, match=r"\(open, ol_map\) at refinement 1: .*more than once"):
        st.pair_stats(pa.concat_tables([dup, dup.slice(0, 1)]), settings)
    with pytest.raises(ValueError, match=r"input B \(closed, ol_map\) has no runs"):
        st.pair_stats(metrics_table({k: v for k, v in values(3, 1).items() if k != ("closed", "ol_map")}), settings)
    with pytest.raises(ValueError, match=r"not run by experiment"):
        st.pair_stats(metrics_table(values(3, 1)), settings, rows=[["open", "ol_map"], ["closed", "cl_map"]])
    with pytest.raises(ValueError, match=r"trials \[2\] outside 0..1"):
        st.pair_stats(metrics_table(values(3, 1)), settings, n_trials=2)
