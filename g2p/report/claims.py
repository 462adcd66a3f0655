"""The paper's claims, each a small function of the metrics (and statistics) tables.

A claim function takes the `Context` (the study's tables, a seeded generator, the bootstrap) and
its parameters from conf/report/claims.yaml, and returns an `Outcome`: the headline value with
its interval, and the checks that decide the verdict (g2p.report.checks). A function raises
NotEvaluable when its experiment is not configured, and the claim is then reported as such.
Registering is one decorator: `@register(id, params=(...), published=fn)`; the matching entry
in conf/report/claims.yaml gives the thresholds, the quoted words and the figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from g2p import streams
from g2p.analysis.bootstrap import (
    Interval,
    Stat,
    diff_of_means,
    diff_of_sds,
    mean_diff,
    nanmean,
    one_level,
    one_level_rows,
    ratio_of_means,
)
from g2p.analysis.population import CROSSED, Estimate, estimate, per_map
from g2p.artifacts import schema as S
from g2p.config import ConfigError
from g2p.report import settings as conf
from g2p.report.checks import Bootstrap, Check, format_value
from g2p.report.data import NotEvaluable, Study, Values, pair, select, values


@dataclass
class Context:
    """What a claim function may use: the study, a generator of its own, the bootstrap."""

    study: Study
    boot: Bootstrap
    rng: np.random.Generator

    def estimate(self, stat: Stat, learners: np.ndarray, trials: np.ndarray, arrays: Sequence[np.ndarray]) -> Estimate:
        """`stat` of aligned per-unit arrays: crossed interval over learners × tasks, else one level."""
        return estimate(stat, learners, trials, arrays, self.boot.n_boot, self.boot.level, self.rng)

    def unpaired(self, stat: Stat, samples: Sequence[np.ndarray]) -> Interval | None:
        """One-level interval of `stat` of independent samples (different learners)."""
        return one_level(samples, stat, self.boot.n_boot, self.boot.level, self.rng, paired=False)

    def rows(self, n: int, stat_rows: Callable[[np.ndarray], np.ndarray]) -> Interval | None:
        """One-level interval of a statistic of whole units (e.g. a curve over refinements)."""
        return one_level_rows(n, stat_rows, self.boot.n_boot, self.boot.level, self.rng)


@dataclass
class Outcome:
    """A claim's result: the headline number (what `label` says), its interval, the checks."""

    value: float
    ci: Interval | None
    units: str
    label: str
    checks: list[Check]
    notes: list[str] = field(default_factory=list)
    value_text: str | None = None  # the table cell, when one number does not say it all


@dataclass(frozen=True)
class Needs:
    """What the experiment a claim's `experiment` parameter names must be for the claim to read its
    metrics as the claim means them (a delay claim pointed at the gain sweep would read gain
    exponents as delays). Checked when the settings load (`check_fit`)."""

    kind: str = "evaluation"
    plant: str | None = None
    trial_sweep: str | None = None  # its trial_sweep.param
    closed_sweep: str | None = None  # its closed_sweep.param
    keys: tuple[str, ...] = ()  # keys it must set
    new_task: bool | None = None  # a refinement study's new_task_each_refinement

    def misfit(self, exp: Mapping[str, Any]) -> str | None:
        """The first need `exp` does not meet, in words; None when it meets them all."""
        if exp.get("kind") != self.kind:
            got = str(exp.get("kind"))
            return f"is a{'n' if got[:1] in tuple('aeiou') else ''} {got} experiment, not a {self.kind} one"
        for key, want in (("trial_sweep", self.trial_sweep), ("closed_sweep", self.closed_sweep)):
            got = (exp.get(key) or {}).get("param")
            if want is not None and got != want:
                return f"has {key} param {got!r}, not {want!r}"
        if self.plant is not None and exp.get("plant") != self.plant:
            return f"runs on plant {exp.get('plant')!r}, not {self.plant!r}"
        missing = [k for k in self.keys if k not in exp]
        if missing:
            return f"sets no {missing}"
        if self.new_task is not None and bool(exp.get("new_task_each_refinement")) != self.new_task:
            return f"has new_task_each_refinement {exp.get('new_task_each_refinement')!r}, not {self.new_task}"
        return None


@dataclass(frozen=True)
class ClaimDef:
    id: str
    evaluate: Callable[[Context, Mapping[str, Any]], Outcome]
    published: Callable[[Mapping[str, Any], Mapping[str, Any]], str]
    params: tuple[str, ...]
    raw_key: str | None = None  # the parameter naming an experiment whose raw logs the claim reads
    # check(cfg, params, where) raises ConfigError naming a bad parameter value (g2p.report.settings)
    check: Callable[[Mapping[str, Any], Mapping[str, Any], str], None] | None = None
    needs: Needs | None = None  # what the experiment of its `experiment` parameter must be


REGISTRY: dict[str, ClaimDef] = {}
ROW_KEYS = ("row", "open_row", "closed_row")  # parameters naming one (controller, map) row of the experiment


def check_fit(cfg: Mapping[str, Any], cid: str, p: Mapping[str, Any], where: str) -> None:
    """Raise ConfigError when the experiment claim `cid` names is not one it can read (`Needs`),
    or its rows are not that experiment's rows. An experiment the overrides removed is not
    checked: the claim is then reported as not evaluated. (Babbling durations are not checked: a
    smaller study, the quick preset's, runs shorter ones, and the claim then says it has no data.)"""
    needs, name = REGISTRY[cid].needs, p.get("experiment")
    exps = cfg.get("experiment") or {}
    if needs is None or name not in exps:
        return
    exp = exps[name]
    why = needs.misfit(exp)
    if why:
        fits = sorted(n for n, e in exps.items() if needs.misfit(e) is None)
        raise ConfigError(f"config key {where}.experiment: {name!r} {why}; allowed: an experiment this claim can read "
                          f"({fits})")
    rows = [list(r) for r in exp.get("rows") or []]
    named = [(k, p[k]) for k in ROW_KEYS if k in p] + [(f"rows[{i}]", r) for i, r in enumerate(p.get("rows") or [])]
    for key, row in named:
        if list(row) not in rows:
            raise ConfigError(f"config key {where}.{key}: {list(row)} is not a row of experiment {name!r}; allowed: {rows}")


# Names under which other tables of the report draw from the claims' bootstrap stream: no claim
# may take one, so no two uses share a generator.
SIDE_BY_SIDE = "side_by_side"  # build.side_by_side, the published-figures table
NOT_CLAIM_IDS = (SIDE_BY_SIDE,)


def register(cid: str, params: Sequence[str], published: Callable[[Mapping[str, Any], Mapping[str, Any]], str],
             raw_key: str | None = None, check: Callable[[Mapping[str, Any], Mapping[str, Any], str], None] | None = None,
             needs: Needs | None = None):
    """Register a claim function under `cid`; `params` are the conf keys it requires, `raw_key`
    the one naming an experiment whose raw logs it reads (so the report rule depends on them),
    `check` validates the parameters' values when the settings load, `needs` what the experiment
    its `experiment` parameter names must be."""

    def deco(fn: Callable[[Context, Mapping[str, Any]], Outcome]):
        if cid in REGISTRY:
            raise ValueError(f"claim id {cid!r} is registered twice")
        if cid in NOT_CLAIM_IDS:
            raise ValueError(f"claim id {cid!r} is taken: the report's {cid} table draws its bootstrap from the "
                             f"claims' stream under that name (claim_rng); allowed: any other id")
        if raw_key is not None and raw_key not in params:
            raise ValueError(f"claim {cid!r}: raw_key {raw_key!r} must be one of its params {list(params)}")
        REGISTRY[cid] = ClaimDef(cid, fn, published, tuple(params), raw_key, check, needs)
        return fn

    return deco


def claim_rng(seed: int, cid: str) -> np.random.Generator:
    """The claim's own generator: adding or reordering claims leaves the others' intervals alone."""
    return streams.rng(int(seed), "claim_bootstrap", streams.stream_id(cid))


# ---------------------------------------------------------------- helpers


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if np.size(x) else math.nan


def _na(label: str, why: str, op: str = ">", bound: float | Interval = 0.0, units: str = "rad") -> Check:
    return Check(label, math.nan, op, bound, units=units, note=why)


def _n_text(e: Estimate, note: str = "") -> str:
    """The estimate's sample size, and `note` after it when there is one."""
    if e.design == CROSSED:
        n = f"{e.n_learners} maps × {e.n_tasks} tasks, crossed"
    else:
        n = f"n={e.n_tasks}" if e.n_learners <= 1 else f"n={e.n_learners} learners"
    return n + (f"; {note}" if note else "")


def _paired_check(ctx: Context, label: str, a: Values, b: Values, op: str, bound: float | Interval,
                  stat: Stat = mean_diff, units: str = "rad", note: str = "") -> Check:
    """A check on stat(A, B) over the units (learner, trial) both ran, with the counts in the note."""
    pr = pair(a, b)
    if pr.n == 0:
        return _na(label, f"no trial ran under both inputs without diverging ({pr.n_diverged} diverged)", op, bound,
                   units)
    e = ctx.estimate(stat, pr.learners, pr.trials, [pr.a, pr.b])
    extra = _n_text(e) + (f", {pr.n_missing} unpaired" if pr.n_missing else "") + (f"; {note}" if note else "")
    return Check(label, e.value, op, bound, e.ci, units, pr.n_diverged, extra)


def _mean_check(ctx: Context, label: str, v: Values, op: str, bound: float | Interval, units: str = "rad",
                note: str = "") -> Check:
    """A check on the population mean of one input's finished runs."""
    f = v.finite()
    if not f.trials.size:
        return _na(label, "no run finished", op, bound, units)
    e = ctx.estimate(nanmean, f.learners, f.trials, [f.values])
    extra = _n_text(e, note)
    return Check(label, e.value, op, bound, e.ci, units, v.n_diverged, extra, ci_expected=f.trials.size > 1)


def _worst(checks: Sequence[Check], largest: bool = False) -> Check | None:
    ok = [c for c in checks if math.isfinite(c.estimate)]
    if not ok:
        return None
    return (max if largest else min)(ok, key=lambda c: c.estimate)


def _open_closed(table, column: str = S.ERROR) -> tuple[Values, Values]:
    """The open- and the closed-loop runs without a sweep condition (one of each per unit)."""
    return (values(table, column, controller="open", condition=""),
            values(table, column, controller="closed", condition=""))


def _only(v: Values, trials: set[int]) -> Values:
    return v.keep(np.isin(v.trials, sorted(trials)))


def _mean_sd_text(pair_sd: Sequence[float]) -> str:
    return f"{pair_sd[0]:g} ± {pair_sd[1]:g}"


# ---------------------------------------------------------------- claim 1: every task


def _pub_every_task(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    ref = cfg.get("reference", {})
    parts = []
    sim = ref.get("simulation", {}).get("mean", {})
    sim_tasks = [e for e in p["experiments"] if e in sim.get("open", {}) and e in sim.get("closed", {})]
    if sim_tasks:
        approx = "approx., " if ref.get("simulation", {}).get("approximate") else ""
        parts.append(f"published simulation ({approx}{ref['simulation'].get('units', 'rad')}): " + "; ".join(
            f"{e} OL {sim['open'][e]:g}, CL {sim['closed'][e]:g}" for e in sim_tasks))
    phys = ref.get("physical", {}).get("mean_sd", {})
    units = ref.get("physical", {}).get("units", "")
    ph_tasks = [e for e in p["experiments"] if e in phys.get("open", {}) and e in phys.get("closed", {})]
    if ph_tasks:
        parts.append(f"physical system (mean ± sd, {units}): " + "; ".join(
            f"{e} OL {_mean_sd_text(phys['open'][e])}, CL {_mean_sd_text(phys['closed'][e])}" for e in ph_tasks))
    return ". ".join(parts)


def _check_every_task(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    conf.names(p["experiments"], f"{where}.experiments")
    conf.number(p["margin"], f"{where}.margin", 0.0)


@register("closed_beats_open", params=("experiments", "margin"), published=_pub_every_task, check=_check_every_task)
def closed_beats_open(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    margin = float(p["margin"])
    checks = []
    for name in p["experiments"]:
        label = f"{name}: mean OL − CL"
        try:
            table = ctx.study.metrics(name)
        except NotEvaluable as exc:
            checks.append(_na(label, str(exc), ">", margin))
            continue
        ol, cl = _open_closed(table)
        note = f"OL {_mean(ol.values[ol.ok]):.3g}, CL {_mean(cl.values[cl.ok]):.3g} rad"
        if ol.n_learners > 1:
            note += f"; OL {per_map(ol).text()}, CL {per_map(cl).text()}"
        pr = pair(ol, cl)
        if pr.n:  # "in all cases": how many single runs the mean speaks for
            note += f"; CL below OL in {int((pr.b < pr.a).sum())} of {pr.n} (map, task) runs"
        checks.append(_paired_check(ctx, label, ol, cl, ">", margin, note=note))
    worst = _worst(checks)
    if worst is None:
        return Outcome(math.nan, None, "rad", "smallest mean OL − CL error over tasks", checks)
    task = worst.label.split(":")[0]
    return Outcome(worst.estimate, worst.ci, "rad", "smallest mean OL − CL error over tasks", checks,
                   value_text=f"{format_value(worst.estimate, worst.ci, 'rad')} on {task}")


# ---------------------------------------------------------------- claim 2: cycle period


def _pub_none(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    return "words only (no published number beyond the quote)"


def _pub_period(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    phys = cfg.get("reference", {}).get("physical", {})
    cp = phys.get("cycle_period")
    if not cp:
        return _pub_none(cfg, p)
    units = phys.get("units", "")
    i_ol = int(np.argmin(cp["open"]))
    return (f"physical system ({units}): OL minimum {min(cp['open']):g} at {cp['period'][i_ol]:g} s; "
            f"CL {cp['closed'][0]:g} at {cp['period'][0]:g} s falling to {cp['closed'][-1]:g} at {cp['period'][-1]:g} s")


def _running_median(x: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return x
    half = width // 2
    return np.asarray([np.median(x[max(0, i - half): i + half + 1]) for i in range(x.size)])


def _check_period(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    conf.experiment(p["experiment"], f"{where}.experiment")
    if conf.number(p["beyond_period"], f"{where}.beyond_period", 0.0) == 0:
        raise ConfigError(f"config key {where}.beyond_period: {p['beyond_period']!r}; allowed: a period > 0 (s)")
    conf.band(p["plateau_band"], f"{where}.plateau_band", 0.0)
    conf.band(p["ratio_band"], f"{where}.ratio_band", 0.0)
    conf.band(p["ol_min_band"], f"{where}.ol_min_band", 0.0)
    conf.integer(p["smooth_trials"], f"{where}.smooth_trials", 1)
    conf.number(p["ol_flat_tolerance"], f"{where}.ol_flat_tolerance", 0.0)


def _fitted_change(span: float) -> Stat:
    """The least-squares slope of error (first array) against period (second) over the finite
    cells, × `span`: the fitted change of the error across the periods."""

    def stat(e: np.ndarray, x: np.ndarray, axis: int = -1) -> np.ndarray:
        e, x = np.asarray(e, float), np.asarray(x, float)
        ok = np.isfinite(e) & np.isfinite(x)
        with np.errstate(invalid="ignore", divide="ignore"):
            n = ok.sum(axis, keepdims=True)
            dx = np.where(ok, x - np.where(ok, x, 0.0).sum(axis, keepdims=True) / n, 0.0)
            de = np.where(ok, e - np.where(ok, e, 0.0).sum(axis, keepdims=True) / n, 0.0)
            return (dx * de).sum(axis) / (dx * dx).sum(axis) * span

    return stat


def _period_trend(ctx: Context, lab: str, v: Values, period: Mapping[int, float], op: str, bound: float) -> Check:
    """A check on the fitted change of `v`'s error across its tasks' periods (slope × span)."""
    f = v.finite()
    per = np.asarray([period[int(t)] for t in f.trials], dtype=float)
    if np.unique(per).size < 2:
        return _na(lab, f"{np.unique(per).size} distinct period(s) among the finished runs; need 2", op, bound)
    span = float(per.max() - per.min())
    e = ctx.estimate(_fitted_change(span), f.learners, f.trials, [f.values, per])
    return Check(lab, e.value, op, bound, e.ci, "rad", v.n_diverged,
                 f"slope × span ({per.min():.3g}..{per.max():.3g} s); {_n_text(e)}")


@register("error_vs_period", params=("experiment", "beyond_period", "plateau_band", "ratio_band", "ol_min_band",
                                     "smooth_trials", "ol_flat_tolerance"), published=_pub_period, check=_check_period,
          needs=Needs(trial_sweep="period"))
def error_vs_period(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    name = p["experiment"]
    table = ctx.study.metrics(name)
    t0 = float(p["beyond_period"])
    ol, cl = _open_closed(table)
    # Each trial's task period, from the metrics (compute_metrics' task_period column).
    period = dict(zip(table[S.TRIAL].to_pylist(), table[S.TASK_PERIOD].to_pylist()))
    checks = []

    f = cl.finite()
    long_f = np.asarray([period[int(t)] >= t0 for t in f.trials], dtype=bool)
    lab = f"CL improves beyond {t0:g} s: mean CL error (T < {t0:g} s) − (T ≥ {t0:g} s)"
    if long_f.any() and (~long_f).any():
        e = ctx.estimate(diff_of_means, f.learners, f.trials,
                         [np.where(~long_f, f.values, np.nan), np.where(long_f, f.values, np.nan)])
        checks.append(Check(lab, e.value, ">", 0.0, e.ci, "rad", cl.n_diverged,
                            f"{int(np.unique(f.trials[~long_f]).size)} short, {int(np.unique(f.trials[long_f]).size)} "
                            f"long periods; {_n_text(e)}"))
    else:
        checks.append(_na(lab, f"{int((~long_f).sum())} runs below and {int(long_f.sum())} at or above {t0:g} s; "
                               f"need both"))

    band = tuple(float(v) for v in p["plateau_band"])
    lab = f"CL plateau: mean CL error, T ≥ {t0:g} s"
    long_set = {t for t in period if period[t] >= t0}
    ol_long, cl_long = _only(ol, long_set), _only(cl, long_set)
    plateau = _mean_check(ctx, lab, cl_long, "in", band) if long_set else \
        _na(lab, f"no trial at or above {t0:g} s", "in", band)
    checks.append(plateau)

    checks.append(_paired_check(ctx, f"OL above CL, T ≥ {t0:g} s: mean OL − CL", ol_long, cl_long, ">", 0.0))
    rb = tuple(float(v) for v in p["ratio_band"])
    checks.append(_paired_check(ctx, f"OL about twice CL, T ≥ {t0:g} s: mean OL / mean CL", ol_long, cl_long, "in",
                                rb, stat=ratio_of_means, units="×"))

    mb = tuple(float(v) for v in p["ol_min_band"])
    lab = "OL minimum: period of the lowest OL error"
    fo = ol.finite()
    if fo.trials.size:
        # The population's curve: each period's mean over the maps that finished it.
        t_ok = np.unique(fo.trials)
        curve = np.asarray([fo.values[fo.trials == t].mean() for t in t_ok])
        per = np.asarray([period[int(t)] for t in t_ok])
        order = np.argsort(per)
        width = int(p["smooth_trials"])
        smooth = _running_median(curve[order], width)
        checks.append(Check(lab, float(per[order][int(np.argmin(smooth))]), "in", mb, None, "s", ol.n_diverged,
                            f"one task per period, so no interval; mean over {fo.n_learners} map(s), running median "
                            f"of {width}", ci_expected=False))
    else:
        checks.append(_na(lab, "no open-loop run finished", "in", mb, "s"))
    # "plateaus [...] quickly and then continues to reduce slowly"; the open loop's "error does
    # not improve as the cycle periods lengthen" (a fall within ol_flat_tolerance is no improvement).
    checks.append(_period_trend(ctx, f"CL keeps falling slowly, T ≥ {t0:g} s: fitted change of CL error", cl_long,
                                period, "<", 0.0))
    flat = float(p["ol_flat_tolerance"])
    checks.append(_period_trend(ctx, f"OL does not improve with longer periods, T ≥ {t0:g} s: fitted change of OL "
                                     f"error", ol_long, period, ">=", -flat))
    return Outcome(plateau.estimate, plateau.ci, "rad", f"CL mean error at periods ≥ {t0:g} s", checks)


# ---------------------------------------------------------------- claim 3: gantry


def _pub_sim_only(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    return "simulation only, words only (no published number beyond the quote)"


def _check_numbers(*keys: str) -> Callable[[Mapping[str, Any], Mapping[str, Any], str], None]:
    """A claim's `experiment` and its non-negative number parameters `keys`."""

    def check(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
        conf.experiment(p["experiment"], f"{where}.experiment")
        for k in keys:
            conf.number(p[k], f"{where}.{k}", 0.0)

    return check


@register("gantry_contact", params=("experiment", "fail_ratio", "travel_ratio", "recover_error"),
          published=_pub_sim_only, check=_check_numbers("fail_ratio", "travel_ratio", "recover_error"),
          needs=Needs(plant="gantry"))
def gantry_contact(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    table = ctx.study.metrics(p["experiment"])
    ol, cl = _open_closed(table)
    fail = _paired_check(ctx, "OL cannot complete the cycle: mean OL / mean CL error", ol, cl, ">=",
                         float(p["fail_ratio"]), stat=ratio_of_means, units="×")
    # Travel is signed (a random cycle may push either way); how far the leg moves the chassis is |travel|.
    tol, tcl = (Values(v.learners, v.trials, np.abs(v.values), v.diverged)
                for v in _open_closed(table, S.FORWARD_TRAVEL))
    travel = _paired_check(ctx, "OL does not clear the ground: mean |travel| OL / CL", tol, tcl, "<=",
                           float(p["travel_ratio"]), stat=ratio_of_means, units="×",
                           note=f"|travel| (the chassis's x displacement over a run, either way) OL "
                                f"{_mean(tol.values[tol.ok]):.3g}, CL {_mean(tcl.values[tcl.ok]):.3g} m")
    rec = _mean_check(ctx, "CL recovers: mean CL error", cl, "<=", float(p["recover_error"]))
    return Outcome(fail.estimate, fail.ci, "×", "mean OL / mean CL error on the gantry", [fail, travel, rec])


# ---------------------------------------------------------------- claim 4: posture


def _one(n: int) -> str:
    return "one run (one map, one trial), so no interval; " if n == 1 else ""


@register("posture_collapse", params=("experiment", "hold_error"), published=_pub_sim_only,
          check=_check_numbers("hold_error"), needs=Needs(keys=("collapse_drop", "hold_window")))
def posture_collapse(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    """From the metric columns compute_metrics writes: below_standing (the chassis end below its
    standing height at the final desired angles) and hold_error (over experiment.<name>.hold_window)."""
    name = p["experiment"]
    exp = ctx.study.experiment(name)
    drop = float(exp["collapse_drop"])
    window = float(exp["hold_window"])
    metrics = ctx.study.metrics(name)
    checks = []
    for ctrl, op, words in (("open", ">", "OL collapses"), ("closed", "<=", "CL holds")):
        v = values(metrics, S.BELOW_STANDING, controller=ctrl, condition="")
        f = v.finite()
        # the paper's sentence is about every leg: how many single runs cross the threshold
        count = f"; {int((f.values > drop).sum())} of {f.values.size} runs end beyond it" if f.values.size > 1 else ""
        checks.append(_mean_check(ctx, f"{words}: chassis end below the standing height", v, op, drop, "m",
                                  f"{_one(int(v.ok.sum()))}threshold: experiment.{name}.collapse_drop{count}"))
    h = values(metrics, S.HOLD_ERROR, controller="closed", condition="")
    checks.append(_mean_check(ctx, f"CL keeps the posture: angle RMSE over the last {window:g} s", h, "<=",
                              float(p["hold_error"]), note=_one(int(h.ok.sum())).rstrip("; ")))
    o, c = checks[0], checks[1]
    text = (f"end below standing: OL {o.estimate:.3g} m, CL {c.estimate:.3g} m (collapse beyond {drop:g} m)"
            if math.isfinite(o.estimate) and math.isfinite(c.estimate) else None)
    return Outcome(o.estimate, o.ci, "m", "OL chassis end below the standing height", checks, value_text=text)


# ---------------------------------------------------------------- claim 5: learning


def _pub_learning(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    pub = cfg.get("report", {}).get("published_simulation", {}).get(p["experiment"], {})
    parts = [f"{'OL' if k == 'open' else 'CL'} with the {v['row'][1]} {v['first']:g} → {v['last']:g} rad"
             for k, v in pub.items()]
    return "published simulation (fig. 9, approx.): " + "; ".join(parts) if parts else _pub_none(cfg, p)


def _curves(table, row: Sequence[str], **match: Any) -> tuple[list[tuple[int, int]], np.ndarray, np.ndarray]:
    """(units, refinements, errors[unit, refinement]) of one (controller, map) row; NaN if diverged.

    A unit is (learner, trial); in a refinement experiment each trial is its own learner.
    """
    rows = select(table, controller=str(row[0]), map=str(row[1]), **match)
    refs = np.asarray(sorted(set(rows[S.REFINEMENT].to_pylist())), dtype=int)
    ri = {r: j for j, r in enumerate(refs.tolist())}
    by_unit: dict[tuple[int, int], np.ndarray] = {}
    for r in refs.tolist():
        v = values(rows, S.ERROR, refinement=r)
        for m, t, e, d in zip(v.learners.tolist(), v.trials.tolist(), v.values, v.diverged):
            by_unit.setdefault((m, t), np.full(refs.size, np.nan))[ri[r]] = math.nan if d else e
    units = sorted(by_unit)
    out = np.asarray([by_unit[u] for u in units], dtype=float).reshape(len(units), refs.size)
    return units, refs, out


def plateau_refinement(curve: np.ndarray, refs: np.ndarray, fraction: float, floor: float) -> float:
    """First refinement from which the curve stays within max(fraction * range, floor) of its last value."""
    c = np.asarray(curve, dtype=float)
    if c.size == 0 or not np.all(np.isfinite(c)):
        return math.nan
    tol = max(fraction * float(np.ptp(c)), floor)
    inside = np.abs(c - c[-1]) <= tol
    j = c.size - 1
    while j > 0 and inside[j - 1]:
        j -= 1
    return float(refs[j])


def _check_learning(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    _check_numbers("plateau_fraction", "plateau_abs", "plateau_by")(cfg, p, where)
    conf.row(p["open_row"], f"{where}.open_row")
    conf.row(p["closed_row"], f"{where}.closed_row")


@register("learning_plateau", params=("experiment", "open_row", "closed_row", "plateau_fraction", "plateau_abs",
                                      "plateau_by"), published=_pub_learning, check=_check_learning,
          needs=Needs(kind="refinement"))
def learning_plateau(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    table = ctx.study.metrics(p["experiment"])
    t_ol, r_ol, e_ol = _curves(table, p["open_row"])
    t_cl, r_cl, e_cl = _curves(table, p["closed_row"])
    if not (r_ol.size and r_cl.size) or not np.array_equal(r_ol, r_cl) or t_ol != t_cl:
        raise ValueError(f"rows {p['open_row']} and {p['closed_row']} of {p['experiment']!r} must run the same "
                         f"(learner, trial) units and refinements; got {t_ol} / {t_cl}, refinements "
                         f"{r_ol.tolist()} / {r_cl.tolist()}")
    ok = np.all(np.isfinite(e_ol), axis=1) & np.all(np.isfinite(e_cl), axis=1)
    n_div = int((~np.isfinite(e_ol)).sum() + (~np.isfinite(e_cl)).sum())
    a, b = e_ol[ok], e_cl[ok]
    units = np.asarray(t_ol, dtype=int).reshape(-1, 2)[ok]
    refs = r_ol
    frac, floor = float(p["plateau_fraction"]), float(p["plateau_abs"])

    def plateau(m: np.ndarray, curve: Callable[[np.ndarray], np.ndarray]) -> float:
        return plateau_refinement(curve(m), refs, frac, floor)

    def mean_curve(m: np.ndarray) -> np.ndarray:
        return m.mean(axis=0)

    def sd_curve(m: np.ndarray) -> np.ndarray:
        return m.std(axis=0, ddof=1) if m.shape[0] > 1 else np.full(m.shape[1], np.nan)

    def boot(fn: Callable[[np.ndarray], float]) -> Interval | None:
        return ctx.rows(b.shape[0], lambda idx: np.asarray([fn(i) for i in idx], dtype=float))

    checks = []
    note = f"{int(ok.sum())} learners (one per task), refinements {refs[0]}..{refs[-1]}"
    if n_div:
        note += "; learners with a diverged run are left out"
    for words, m in (("OL", a), ("CL", b)):
        first, last = m[:, 0], m[:, -1]
        lab = f"{words} error falls: mean error at refinement {refs[0]} − at {refs[-1]}"
        if m.shape[0]:
            e = ctx.estimate(mean_diff, units[:, 0], units[:, 1], [first, last])
            checks.append(Check(lab, e.value, ">", 0.0, e.ci, "rad", n_div,
                                f"{_mean(first):.3g} → {_mean(last):.3g} rad; {_n_text(e)}"))
        else:
            checks.append(_na(lab, "no learner finished every refinement"))
    by = float(p["plateau_by"])
    # The paper: "both the mean and the standard deviation of the error plateau after only ~6
    # refinements": the sd curve is checked with the same rule and threshold as the mean curve.
    value, value_ci = math.nan, None
    for words, curve in (("mean", mean_curve), ("sd", sd_curve)):
        lab = f"CL {words} plateaus early: refinement from which the {words} of the CL error across learners stays flat"
        est = plateau(b, curve) if b.shape[0] else math.nan
        ci = boot(lambda i, curve=curve: plateau(b[i], curve)) if b.shape[0] else None
        if words == "mean":
            value, value_ci = est, ci
        if not b.shape[0]:
            checks.append(_na(lab, "no learner finished every refinement", "<=", by, "refinements"))
        elif refs[-1] <= by:
            # Every plateau found in so short a run is "by plateau_by": the check could not fail.
            checks.append(_na(lab, f"the run has refinements up to {refs[-1]} only, so a plateau by {by:g} cannot be "
                                   f"told from the end of the run (this run: {est:g})", "<=", by, "refinements"))
        else:
            checks.append(Check(lab, est, "<=", by, ci, "refinements", n_div, note))
    lab = "feedback accelerates learning: OL plateau refinement − CL plateau refinement (mean curves)"
    if b.shape[0] and refs[-1] <= by:
        # As the CL checks above: in so short a run neither plateau can be told from the end of the run.
        checks.append(_na(lab, f"the run has refinements up to {refs[-1]} only, so neither curve's plateau can be "
                               f"told from the end of the run", ">", 0.0, "refinements"))
    elif b.shape[0]:
        both = np.concatenate([a, b], axis=1)
        k = a.shape[1]
        checks.append(Check(lab, plateau(a, mean_curve) - plateau(b, mean_curve), ">", 0.0,
                            boot(lambda i: plateau(both[i][:, :k], mean_curve) - plateau(both[i][:, k:], mean_curve)),
                            "refinements", n_div, note))
    else:
        checks.append(_na(lab, "no learner finished", ">", 0.0, "refinements"))
    notes = [f"a curve has plateaued from the first refinement after which it stays within max(plateau_fraction = "
             f"{frac:g} × its range, plateau_abs = {floor:g} rad) of its value at the last refinement; the rule and "
             f"plateau_by = {by:g} apply to both the CL mean curve and the CL sd curve, as the paper says both plateau"]
    # A run that ends by plateau_by cannot show where the curve flattens: its headline says so
    # rather than print a number its own checks call "no data".
    short = bool(b.shape[0]) and refs[-1] <= by
    text = f"n/a (the run ends at refinement {refs[-1]}, not after plateau_by = {by:g})" if short else None
    return Outcome(value, value_ci, "refinements",
                   "refinement from which the CL mean error stays flat", checks, notes, text)


# ---------------------------------------------------------------- claim 6: switched maps


def swapped_pvalues(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> list[str]:
    """Pair ids whose published p-value (the authors' stored results) differs from the paper's text."""
    text = p.get("paper_text_p") or {}
    return [pr["id"] for pr in cfg.get("stats", {}).get("pairs", [])
            if pr["id"] in text and pr.get("published_anova_p") is not None
            and float(text[pr["id"]]) != float(pr["published_anova_p"])]


def _pub_pvalues(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    stats = cfg.get("stats", {})
    labels = stats.get("labels", {}).get("controller", {})
    parts = [f"{labels.get(pr['a']['controller'], pr['a']['controller'])}: p = {float(pr['published_anova_p']):.4e}"
             for pr in stats.get("pairs", []) if pr.get("published_anova_p") is not None]
    if not parts:
        return _pub_none(cfg, p)
    out = "published one-way ANOVA at the last refinement (the authors' stored results): " + "; ".join(parts)
    swapped = swapped_pvalues(cfg, p)
    if swapped:
        who = {pr["id"]: labels.get(pr["a"]["controller"], pr["a"]["controller"]) for pr in stats["pairs"]}
        said = " and ".join(f"p = {float(p['paper_text_p'][pid]):.4e} to the {who[pid]} pair" for pid in swapped)
        out += (f". The paper's text (quoted) attaches {said}: it swapped the two values; this run is compared "
                "with the stored results")
    return out


def _check_pvalues(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    text = p["paper_text_p"]
    ids = [pr["id"] for pr in cfg.get("stats", {}).get("pairs", [])]
    if not isinstance(text, Mapping) or not set(text) <= set(ids):
        raise ConfigError(f"config key {where}.paper_text_p: {text!r}; allowed: a mapping of stats.pairs ids {ids} "
                          f"to the p-value the paper's text attaches to that pair")
    for pid, v in text.items():
        if conf.number(v, f"{where}.paper_text_p.{pid}", 0.0) > 1:
            raise ConfigError(f"config key {where}.paper_text_p.{pid}: {v!r}; allowed: a p-value in [0, 1]")


def _check_cl_map(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    _check_pvalues(cfg, p, where)
    tests = (cfg.get("stats") or {}).get("tests") or []
    if p["test"] not in tests:
        raise ConfigError(f"config key {where}.test: {p['test']!r} is not a test the statistics stage runs; "
                          f"allowed: one of stats.tests {list(tests)}")
    conf.controllers(p["sd_controllers"], f"{where}.sd_controllers")
    study = (cfg.get("experiment") or {}).get((cfg.get("stats") or {}).get("experiment"))
    if study is not None and study.get("rows"):  # the maps the statistics compare (stats.experiment is checked on its own)
        maps = sorted({str(r[1]) for r in study.get("rows") or []})
        if p["cl_map"] not in maps:
            raise ConfigError(f"config key {where}.cl_map: {p['cl_map']!r} is not a map of experiment "
                              f"{cfg['stats']['experiment']}'s rows; allowed: {maps}")


def _sd_check(ctx: Context, r: Mapping[str, Any], cl_map: str, who: str) -> Check:
    """The spread across tasks at the stats row's refinement: sd with the other map − with the CL
    map, paired over the units both ran (the paper: "smaller mean and standard deviation")."""
    table = ctx.study.metrics(ctx.study.cfg["stats"]["experiment"])
    other = r[S.MAP_B] if r[S.MAP_A] == cl_map else r[S.MAP_A]
    ctrl, ref = r[S.CONTROLLER_A], int(r[S.REFINEMENT])
    a, b = (values(table, ctx.study.cfg["stats"]["metric"], controller=ctrl, map=m, refinement=ref)
            for m in (other, cl_map))
    return _paired_check(ctx, f"{who}: sd of the error across tasks with the other map − with the {cl_map}", a, b,
                         ">", 0.0, stat=diff_of_sds, note=f"refinement {ref}")


@register("cl_map_better", params=("test", "cl_map", "paper_text_p", "sd_controllers"), published=_pub_pvalues,
          check=_check_cl_map)
def cl_map_better(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    stats_cfg = ctx.study.cfg.get("stats") or {}
    table = ctx.study.stats()
    alpha = float(stats_cfg["alpha"])
    labels = stats_cfg.get("labels", {}).get("controller", {})
    cl_map = str(p["cl_map"])
    published = {pr["id"]: float(pr["published_anova_p"]) for pr in stats_cfg.get("pairs", [])
                 if pr.get("published_anova_p") is not None}
    rows = [r for r in table.to_pylist() if r[S.LAST_REFINEMENT] and r[S.TEST] == p["test"]]
    if not rows:
        raise ValueError(f"statistics table has no last-refinement rows of test {p['test']!r}; tests present: "
                         f"{sorted(set(table[S.TEST].to_pylist()))}")
    checks, texts, adv = [], [], []
    for r in rows:
        if cl_map not in (r[S.MAP_A], r[S.MAP_B]):
            continue
        sign = -1.0 if r[S.MAP_A] == cl_map else 1.0  # advantage = error with the other map − with the CL map
        est = sign * r[S.MEAN_DIFFERENCE]
        lo, hi = sorted((sign * r[S.CI_LOW], sign * r[S.CI_HIGH]))
        ci = (lo, hi) if math.isfinite(lo) and math.isfinite(hi) else None
        who = labels.get(r[S.CONTROLLER_A], r[S.CONTROLLER_A])
        note = f"n={r[S.N_PAIRS]} tasks at refinement {r[S.REFINEMENT]}"
        checks.append(Check(f"{who}: error with the other map − with the {cl_map}", est, ">", 0.0, ci, "rad",
                            int(r[S.N_DROPPED]), note))
        # Significance supports the claim only in its direction: the one-sided p (the CL map
        # lower) is p/2 or 1 - p/2 of the two-sided p, and p < alpha in the claimed direction
        # is one-sided p < alpha/2 (every configured test is symmetric in A and B).
        two = r[S.P_VALUE]
        one = (two / 2.0 if est > 0 else 1.0 - two / 2.0) if two is not None and math.isfinite(two) else math.nan
        why = r[S.OUTCOME] if r[S.OUTCOME] != "ok" else f"two-sided p = {two:.3g}"
        pub = published.get(r[S.PAIR_ID])
        if pub is not None:
            why += f"; published p = {pub:.4e} (the authors' stored results)"
        checks.append(Check(f"{who}: one-sided p of {p['test']}, the {cl_map} lower", one, "<", alpha / 2.0, None, "",
                            int(r[S.N_DROPPED]), why, ci_expected=False))
        advantage = checks[-2]
        adv.append(advantage)
        if r[S.CONTROLLER_A] in p["sd_controllers"] and r[S.CONTROLLER_A] == r[S.CONTROLLER_B]:
            checks.append(_sd_check(ctx, r, cl_map, who))
        texts.append(f"{who}: {advantage.estimate:+.3g}" + (f" [{ci[0]:+.3g}, {ci[1]:+.3g}]" if ci else "")
                     + f" rad, p = {r[S.P_VALUE]:.3g}")
    if not checks:
        raise ValueError(f"no statistics pair compares the {cl_map!r} map (report.claims.cl_map_better.cl_map) "
                         f"with another; pairs present: {sorted(set(table[S.PAIR_ID].to_pylist()))}")
    worst = _worst(adv)
    return Outcome(worst.estimate if worst else math.nan, worst.ci if worst else None, "rad",
                   "smallest advantage of the CL-refined map (error with the other map − with it)", checks,
                   value_text="; ".join(texts))


# ---------------------------------------------------------------- claim 7: delay


@register("delay_robust", params=("experiment", "max_delay", "margin"), published=_pub_sim_only,
          check=_check_numbers("max_delay", "margin"), needs=Needs(closed_sweep="delay"))
def delay_robust(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    table = ctx.study.metrics(p["experiment"])
    dt = ctx.study.dt
    ol = values(table, controller="open", condition="")
    closed = select(table, controller="closed")
    steps = sorted({float(v) for v in closed[S.CONDITION_VALUE].to_pylist() if v is not None and math.isfinite(v)})
    limit = float(p["max_delay"])
    covered = [d for d in steps if d * dt <= limit + 1e-9 * max(1.0, limit)]
    checks = []
    for d in covered:
        cl = values(closed, controller="closed", condition_value=d)
        checks.append(_paired_check(ctx, f"delay {d * dt * 1e3:g} ms ({d:g} steps): mean OL − CL", ol, cl, ">",
                                    float(p["margin"]),
                                    note=f"CL {_mean(cl.values[cl.ok]):.3g} rad"))
    if not checks:
        checks.append(_na(f"delays up to {limit * 1e3:g} ms", f"the experiment runs no delay up to {limit:g} s "
                                                              f"(delays in steps: {steps})"))
    beyond = [d for d in steps if d not in covered]
    notes = [f"delays beyond {limit * 1e3:g} ms not covered by the claim: {[f'{d * dt * 1e3:g} ms' for d in beyond]}"] \
        if beyond else []
    worst = _worst(checks)
    return Outcome(worst.estimate if worst else math.nan, worst.ci if worst else None, "rad",
                   f"smallest mean OL − CL over delays ≤ {limit * 1e3:g} ms", checks, notes)


# ---------------------------------------------------------------- claim 8: PI gains


def _check_gains(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    _check_numbers("satisfactory_ratio")(cfg, p, where)
    conf.band(p["exponent_range"], f"{where}.exponent_range")


@register("pi_sensitivity", params=("experiment", "exponent_range", "satisfactory_ratio"), published=_pub_none,
          check=_check_gains, needs=Needs(closed_sweep="gain_exponent"))
def pi_sensitivity(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    table = ctx.study.metrics(p["experiment"])
    ol = values(table, controller="open", condition="")
    closed = select(table, controller="closed")
    ks = sorted({float(v) for v in closed[S.CONDITION_VALUE].to_pylist() if v is not None and math.isfinite(v)})
    lo, hi = (float(v) for v in p["exponent_range"])
    covered = [k for k in ks if lo <= k <= hi]
    ratio = float(p["satisfactory_ratio"])
    checks = []
    for k in covered:
        cl = values(closed, controller="closed", condition_value=k)
        checks.append(_paired_check(ctx, f"gains × 2^{k:g}: mean CL / mean OL error", cl, ol, "<=", ratio,
                                    stat=ratio_of_means, units="×"))
    if not covered or covered[0] > lo or covered[-1] < hi:
        checks.append(_na(f"gain exponents {lo:g}..{hi:g} covered", f"the experiment runs exponents {ks}",
                          "<=", ratio, "×"))
    good = [k for k, c in zip(covered, checks) if c.status != "fail" and math.isfinite(c.estimate)]
    notes = [f"satisfactory (estimate ≤ {ratio:g}) at k = {', '.join(f'{k:g}' for k in good) or 'none'} "
             f"of {', '.join(f'{k:g}' for k in covered)}"]
    worst = _worst(checks, largest=True)
    return Outcome(worst.estimate if worst else math.nan, worst.ci if worst else None, "×",
                   "largest CL / OL error ratio over the gains", checks, notes)


# ---------------------------------------------------------------- claims 9-11: refinement studies


def _rows_of(p: Mapping[str, Any]) -> list[tuple[str, str]]:
    return [(str(r[0]), str(r[1])) for r in p["rows"]]


def _row_label(row: Sequence[str]) -> str:
    return f"{'OL' if row[0] == 'open' else 'CL'} with the {row[1]}"


def _check_same_task(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    conf.experiment(p["experiment"], f"{where}.experiment")
    conf.rows(p["rows"], f"{where}.rows")
    conf.number(p["margin"], f"{where}.margin", 0.0)
    conf.number(p["late_rise_max"], f"{where}.late_rise_max", 0.0)
    conf.fraction(p["late_window"], f"{where}.late_window")


def _complete(units: list, refs: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, str | None, str]:
    """A row's learners without a diverged run: their (learner, trial) units and error curves, the
    number of diverged runs, why no slope can be fitted (None when one can: three refinements and
    one learner; `_late_rise` also needs two in its late window) and the checks' note."""
    ok = np.all(np.isfinite(e), axis=1) if refs.size else np.zeros(0, bool)
    n_div = int((~np.isfinite(e)).sum())
    u, good = np.asarray(units, int).reshape(-1, 2)[ok], e[ok]
    why = (None if refs.size >= 3 and good.shape[0] else
           f"{refs.size} refinements and {good.shape[0]} learners without a diverged run; need 3 and 1")
    note = "learners with a diverged run left out" if n_div else ""  # the count is the estimate's (_n_text)
    return u, good, n_div, why, note


def _late_words(window: float) -> str:
    """The late refinements in words: the last half (the default), all, the last 20 %."""
    return ("the last half" if window == 0.5 else "all" if window == 1 else f"the last {window * 100:g} %") + " of the refinements"


def _late_rise(ctx: Context, row: Sequence[str], units: list, refs: np.ndarray, e: np.ndarray,
               rise_max: float, window: float) -> Check:
    """The fitted rise of a row's error over the late refinements, the last `window` of them
    (late_window; 0.5: the last half, the middle one included when their number is odd): the mean
    over the learners without a diverged run of the least-squares slope there × its span, <= rise_max."""
    lab = f"{_row_label(row)}: fitted rise of error over {_late_words(window)}"
    u, good, n_div, why, note = _complete(units, refs, e)
    start = refs.size - math.ceil(refs.size * window - 1e-9)  # 1e-9: 0.07 × 100 is 7.000000000000001, i.e. 7
    if why is None and refs.size - start < 2:
        why = f"{_late_words(window)} ({refs.size} in all) hold {refs.size - start}; a slope needs 2"
    if why:
        return _na(lab, why, "<=", rise_max)
    late = refs[start:]
    est = ctx.estimate(nanmean, u[:, 0], u[:, 1], [_slopes(good[:, start:], late) * float(late[-1] - late[0])])
    return Check(lab, est.value, "<=", rise_max, est.ci, "rad", n_div, _n_text(est, note), ci_expected=good.shape[0] > 1)


@register("same_task_improves", params=("experiment", "rows", "margin", "late_rise_max", "late_window"),
          published=_pub_none,
          check=_check_same_task, needs=Needs(kind="refinement", new_task=False))
def same_task_improves(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    """Experiment 6: for each row, the error at the last refinement is below the first, paired over
    learners, and it does not climb back over the late refinements (late_window; each experience
    improves the map: a late rise is not "improving with the data coming from each experience")."""
    table = ctx.study.metrics(p["experiment"])
    margin, rise_max, window = float(p["margin"]), float(p["late_rise_max"]), float(p["late_window"])
    checks = []
    for row in _rows_of(p):
        units, refs, e = _curves(table, row)
        lab = f"{_row_label(row)}: mean error at the first refinement − at the last"
        if not refs.size:
            checks.append(_na(lab, f"the experiment has no runs of row {list(row)}", ">", margin))
            checks.append(_late_rise(ctx, row, units, refs, e, rise_max, window))
            continue
        first = Values(*np.asarray(units, int).reshape(-1, 2).T, e[:, 0], ~np.isfinite(e[:, 0]))
        last = Values(*np.asarray(units, int).reshape(-1, 2).T, e[:, -1], ~np.isfinite(e[:, -1]))
        checks.append(_paired_check(ctx, lab, first, last, ">", margin,
                                    note=f"refinement {refs[0]} → {refs[-1]}: {_mean(first.finite().values):.3g} → "
                                         f"{_mean(last.finite().values):.3g} rad"))
        checks.append(_late_rise(ctx, row, units, refs, e, rise_max, window))
    worst = _worst(checks[0::2])
    return Outcome(worst.estimate if worst else math.nan, worst.ci if worst else None, "rad",
                   "smallest drop in mean error from the first to the last refinement over rows", checks,
                   ["paired over learners (one learner per task, so a one-level bootstrap over learners)",
                    f"rise over {_late_words(window)} = fitted slope × its span; at most {rise_max:g} rad counts as no rise"])


def _slopes(e: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """Per unit (row of e) the least-squares slope of error against refinement."""
    x = refs.astype(float) - refs.mean()
    return (e - e.mean(axis=1, keepdims=True)) @ x / float(x @ x)


def _check_new_task(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    conf.experiment(p["experiment"], f"{where}.experiment")
    conf.rows(p["rows"], f"{where}.rows")
    conf.number(p["late_rise_max"], f"{where}.late_rise_max", 0.0)
    conf.fraction(p["late_window"], f"{where}.late_window")


@register("new_task_generalizes", params=("experiment", "rows", "late_rise_max", "late_window"), published=_pub_none,
          check=_check_new_task, needs=Needs(kind="refinement", new_task=True))
def new_task_generalizes(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    """Experiment 7: every refinement meets a task never seen; the error still falls (slope < 0)
    and does not rise over the late refinements (late_window; fitted rise <= late_rise_max)."""
    table = ctx.study.metrics(p["experiment"])
    rise_max, window = float(p["late_rise_max"]), float(p["late_window"])
    checks = []
    for row in _rows_of(p):
        units, refs, e = _curves(table, row)
        u, good, n_div, why, note = _complete(units, refs, e)
        lab = f"{_row_label(row)}: slope of error over refinements (rad per refinement)"
        if why:
            checks += [_na(lab, why, "<", 0.0, "rad/refinement"), _late_rise(ctx, row, units, refs, e, rise_max, window)]
            continue
        est = ctx.estimate(nanmean, u[:, 0], u[:, 1], [_slopes(good, refs)])
        checks.append(Check(lab, est.value, "<", 0.0, est.ci, "rad/refinement", n_div, _n_text(est, note),
                            ci_expected=good.shape[0] > 1))
        checks.append(_late_rise(ctx, row, units, refs, e, rise_max, window))
    worst = _worst(checks[0::2], largest=True)
    return Outcome(worst.estimate if worst else math.nan, worst.ci if worst else None, "rad/refinement",
                   "largest (least negative) slope of error over refinements on new tasks, over rows", checks,
                   [f"rise over {_late_words(window)} = fitted slope × its span; at most {rise_max:g} rad counts as no rise"])


def _check_babbling(cfg: Mapping[str, Any], p: Mapping[str, Any], where: str) -> None:
    conf.experiment(p["experiment"], f"{where}.experiment")
    conf.row(p["row"], f"{where}.row")
    short = conf.number(p["short_babbling"], f"{where}.short_babbling", 0.0)
    if conf.number(p["long_babbling"], f"{where}.long_babbling", 0.0) <= short:
        raise ConfigError(f"config key {where}.long_babbling: {p['long_babbling']!r}; allowed: a duration (s) longer "
                          f"than short_babbling ({short:g})")
    for key in ("max_error", "margin"):
        conf.number(p[key], f"{where}.{key}", 0.0)


@register("short_babbling_suffices", params=("experiment", "row", "short_babbling", "long_babbling", "max_error",
                                             "margin"), published=_pub_none, check=_check_babbling,
          needs=Needs(kind="refinement"))
def short_babbling_suffices(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    """Experiment 9: after short babbling the row's error at the last refinement is small and not
    worse than after long babbling by more than `margin` (different learners: unpaired)."""
    table = ctx.study.metrics(p["experiment"])
    row = (str(p["row"][0]), str(p["row"][1]))
    short, long_ = float(p["short_babbling"]), float(p["long_babbling"])
    rows = select(table, controller=row[0], map=row[1])
    durations = sorted({float(v) for v in rows[S.CONDITION_VALUE].to_pylist()})
    refs = sorted(set(rows[S.REFINEMENT].to_pylist()))
    lab_err = f"{_row_label(row)}, {short:g} s babbling: mean error at the last refinement"
    lab_gap = f"{_row_label(row)}: mean error after {short:g} s − after {long_:g} s babbling, last refinement"
    missing = [d for d in (short, long_) if d not in durations]
    if not refs or short in missing:
        why = f"the experiment runs babbling durations {durations} s; the claim needs {short:g} s"
        return Outcome(math.nan, None, "rad", lab_err, [_na(lab_err, why, "<=", float(p["max_error"])),
                                                        _na(lab_gap, why, "<=", float(p["margin"]))])
    at = {d: values(rows, S.ERROR, condition_value=d, refinement=refs[-1]) for d in durations}
    err = _mean_check(ctx, lab_err, at[short], "<=", float(p["max_error"]), note=f"refinement {refs[-1]}")
    if long_ in missing:
        gap = _na(lab_gap, f"the experiment runs babbling durations {durations} s; the claim needs {long_:g} s",
                  "<=", float(p["margin"]))
    else:
        a, b = at[short].finite().values, at[long_].finite().values
        gap = Check(lab_gap, float(a.mean() - b.mean()) if a.size and b.size else math.nan, "<=", float(p["margin"]),
                    ctx.unpaired(diff_of_means, [a, b]), "rad", at[short].n_diverged + at[long_].n_diverged,
                    f"{a.size} and {b.size} learners (each its own babbling: unpaired)")
    return Outcome(err.estimate, err.ci, "rad", lab_err, [err, gap])
