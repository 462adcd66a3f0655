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
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from g2p.artifacts import schema as S
from g2p.report.checks import Bootstrap, Check, Interval, format_value, mean_diff, ratio_of_means
from g2p.report.data import NotEvaluable, Study, Values, pair, select, values

# Keeps the report's generators apart from the other streams derived from the root seed.
REPORT_STREAM = 31


@dataclass
class Context:
    """What a claim function may use: the study, a generator of its own, the bootstrap."""

    study: Study
    boot: Bootstrap
    rng: np.random.Generator

    def ci(self, stat: Callable[..., float], samples: Sequence[np.ndarray], paired: bool = True) -> Interval | None:
        return self.boot.interval(stat, samples, self.rng, paired=paired)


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
class ClaimDef:
    id: str
    evaluate: Callable[[Context, Mapping[str, Any]], Outcome]
    published: Callable[[Mapping[str, Any], Mapping[str, Any]], str]
    params: tuple[str, ...]
    raw_key: str | None = None  # the parameter naming an experiment whose raw logs the claim reads


REGISTRY: dict[str, ClaimDef] = {}


def register(cid: str, params: Sequence[str], published: Callable[[Mapping[str, Any], Mapping[str, Any]], str],
             raw_key: str | None = None):
    """Register a claim function under `cid`; `params` are the conf keys it requires, `raw_key`
    the one naming an experiment whose raw logs it reads (so the report rule depends on them)."""

    def deco(fn: Callable[[Context, Mapping[str, Any]], Outcome]):
        if cid in REGISTRY:
            raise ValueError(f"claim id {cid!r} is registered twice")
        if raw_key is not None and raw_key not in params:
            raise ValueError(f"claim {cid!r}: raw_key {raw_key!r} must be one of its params {list(params)}")
        REGISTRY[cid] = ClaimDef(cid, fn, published, tuple(params), raw_key)
        return fn

    return deco


def claim_rng(seed: int, cid: str) -> np.random.Generator:
    """The claim's own generator: adding or reordering claims leaves the others' intervals alone."""
    return np.random.default_rng([int(seed), REPORT_STREAM, zlib.crc32(cid.encode())])


# ---------------------------------------------------------------- helpers


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if np.size(x) else math.nan


def _na(label: str, why: str, op: str = ">", bound: float | Interval = 0.0, units: str = "rad") -> Check:
    return Check(label, math.nan, op, bound, units=units, note=why)


def _paired_check(ctx: Context, label: str, a: Values, b: Values, op: str, bound: float | Interval,
                  stat: Callable[[np.ndarray, np.ndarray], float] = mean_diff, units: str = "rad",
                  note: str = "") -> Check:
    """A check on stat(A, B) over the trials both ran, with the trial counts in the note."""
    pr = pair(a, b)
    if pr.n == 0:
        return _na(label, f"no trial ran under both inputs without diverging ({pr.n_diverged} diverged)", op, bound,
                   units)
    extra = f"n={pr.n}" + (f", {pr.n_missing} unpaired" if pr.n_missing else "") + (f"; {note}" if note else "")
    return Check(label, stat(pr.a, pr.b), op, bound, ctx.ci(stat, [pr.a, pr.b]), units, pr.n_diverged, extra)


def _worst(checks: Sequence[Check], largest: bool = False) -> Check | None:
    ok = [c for c in checks if math.isfinite(c.estimate)]
    if not ok:
        return None
    return (max if largest else min)(ok, key=lambda c: c.estimate)


def _open_closed(table, column: str = S.ERROR) -> tuple[Values, Values]:
    """The open- and the closed-loop runs without a sweep condition (one of each per trial)."""
    return (values(table, column, controller="open", condition=""),
            values(table, column, controller="closed", condition=""))


def _only(v: Values, trials: set[int]) -> Values:
    keep = np.asarray([int(t) in trials for t in v.trials], dtype=bool)
    return Values(v.trials[keep], v.values[keep], v.diverged[keep])


def _mean_sd_text(pair_sd: Sequence[float]) -> str:
    return f"{pair_sd[0]:g} ± {pair_sd[1]:g}"


# ---------------------------------------------------------------- claim 1: every task


def _pub_every_task(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    ref = cfg.get("reference", {})
    parts = []
    sim = ref.get("simulation", {}).get("mean", {})
    sim_tasks = [e for e in p["experiments"] if e in sim.get("open", {}) and e in sim.get("closed", {})]
    if sim_tasks:
        parts.append("published simulation (approx., rad): " + "; ".join(
            f"{e} OL {sim['open'][e]:g}, CL {sim['closed'][e]:g}" for e in sim_tasks))
    phys = ref.get("physical", {}).get("mean_sd", {})
    units = ref.get("physical", {}).get("units", "")
    ph_tasks = [e for e in p["experiments"] if e in phys.get("open", {}) and e in phys.get("closed", {})]
    if ph_tasks:
        parts.append(f"physical system (mean ± sd, {units}): " + "; ".join(
            f"{e} OL {_mean_sd_text(phys['open'][e])}, CL {_mean_sd_text(phys['closed'][e])}" for e in ph_tasks))
    return ". ".join(parts)


@register("closed_beats_open", params=("experiments", "margin"), published=_pub_every_task)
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


@register("error_vs_period", params=("experiment", "beyond_period", "plateau_band", "ratio_band", "ol_min_band",
                                     "smooth_trials"), published=_pub_period)
def error_vs_period(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    from g2p.experiments.spec import task_params

    name = p["experiment"]
    table = ctx.study.metrics(name)
    cfg = dict(ctx.study.cfg)
    t0 = float(p["beyond_period"])
    ol, cl = _open_closed(table)
    period = {int(t): float(task_params(cfg, name, int(t))["period"]) for t in set(ol.trials) | set(cl.trials)}
    long_cl = np.asarray([period[t] >= t0 for t in cl.trials], dtype=bool)
    checks = []

    short, long_ = cl.values[cl.ok & ~long_cl], cl.values[cl.ok & long_cl]
    lab = f"CL improves beyond {t0:g} s: mean CL error (T < {t0:g} s) − (T ≥ {t0:g} s)"
    div_cl = int(cl.diverged.sum())
    if short.size and long_.size:
        checks.append(Check(lab, _mean(short) - _mean(long_), ">", 0.0,
                            ctx.ci(lambda a, b: _mean(a) - _mean(b), [short, long_], paired=False), "rad", div_cl,
                            f"{short.size} short, {long_.size} long periods"))
    else:
        checks.append(_na(lab, f"{short.size} trials below and {long_.size} at or above {t0:g} s; need both"))

    band = tuple(float(v) for v in p["plateau_band"])
    lab = f"CL plateau: mean CL error, T ≥ {t0:g} s"
    n_div_long = int((cl.diverged & long_cl).sum())
    plateau = (Check(lab, _mean(long_), "in", band, ctx.ci(_mean, [long_]), "rad", n_div_long, f"n={long_.size}")
               if long_.size else _na(lab, f"no trial at or above {t0:g} s", "in", band))
    checks.append(plateau)

    long_set = {t for t in period if period[t] >= t0}
    ol_long, cl_long = _only(ol, long_set), _only(cl, long_set)
    checks.append(_paired_check(ctx, f"OL above CL, T ≥ {t0:g} s: mean OL − CL", ol_long, cl_long, ">", 0.0))
    rb = tuple(float(v) for v in p["ratio_band"])
    checks.append(_paired_check(ctx, f"OL about twice CL, T ≥ {t0:g} s: mean OL / mean CL", ol_long, cl_long, "in",
                                rb, stat=ratio_of_means, units="×"))

    mb = tuple(float(v) for v in p["ol_min_band"])
    lab = "OL minimum: period of the lowest OL error"
    t_ok = ol.trials[ol.ok]
    if t_ok.size:
        per = np.asarray([period[int(t)] for t in t_ok])
        order = np.argsort(per)
        width = int(p["smooth_trials"])
        smooth = _running_median(ol.values[ol.ok][order], width)
        checks.append(Check(lab, float(per[order][int(np.argmin(smooth))]), "in", mb, None, "s", ol.n_diverged,
                            f"one trial per period, so no interval; running median of {width}", ci_expected=False))
    else:
        checks.append(_na(lab, "no open-loop run finished", "in", mb, "s"))
    return Outcome(plateau.estimate, plateau.ci, "rad", f"CL mean error at periods ≥ {t0:g} s", checks)


# ---------------------------------------------------------------- claim 3: gantry


def _pub_sim_only(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    return "simulation only, words only (no published number beyond the quote)"


@register("gantry_contact", params=("experiment", "fail_ratio", "travel_ratio", "recover_error"),
          published=_pub_sim_only)
def gantry_contact(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    table = ctx.study.metrics(p["experiment"])
    ol, cl = _open_closed(table)
    fail = _paired_check(ctx, "OL cannot complete the cycle: mean OL / mean CL error", ol, cl, ">=",
                         float(p["fail_ratio"]), stat=ratio_of_means, units="×")
    # Travel is signed (a random cycle may push either way); how far the leg moves the chassis is |travel|.
    tol, tcl = (Values(v.trials, np.abs(v.values), v.diverged) for v in _open_closed(table, S.FORWARD_TRAVEL))
    travel = _paired_check(ctx, "OL does not clear the ground: mean |travel| OL / CL", tol, tcl, "<=",
                           float(p["travel_ratio"]), stat=ratio_of_means, units="×",
                           note=f"|travel| OL {_mean(tol.values[tol.ok]):.3g}, CL {_mean(tcl.values[tcl.ok]):.3g} m")
    good = cl.values[cl.ok]
    lab = "CL recovers: mean CL error"
    rec = (Check(lab, _mean(good), "<=", float(p["recover_error"]), ctx.ci(_mean, [good]), "rad", cl.n_diverged,
                 f"n={good.size}") if good.size else _na(lab, "no closed-loop run finished", "<=",
                                                         float(p["recover_error"])))
    return Outcome(fail.estimate, fail.ci, "×", "mean OL / mean CL error on the gantry", [fail, travel, rec])


# ---------------------------------------------------------------- claim 4: posture


def _one(n: int) -> str:
    return ", one trial as the experiment is designed, so no interval" if n == 1 else ""


def _hold_rmse(run, window: float) -> float:
    t = run[S.TIMESTAMP].to_numpy()
    keep = t > t[-1] - window
    errs = [np.sqrt(np.mean((run[d].to_numpy().astype(float)[keep] - run[q].to_numpy().astype(float)[keep]) ** 2))
            for d, q in zip(S.Q_DES, S.Q)]
    return float(np.mean(errs))


@register("posture_collapse", params=("experiment", "hold_window", "hold_error"), published=_pub_sim_only,
          raw_key="experiment")
def posture_collapse(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    from g2p.figures.posture import standing_chassis_height

    name = p["experiment"]
    exp = ctx.study.experiment(name)
    drop = float(exp["collapse_drop"])
    metrics = ctx.study.metrics(name)
    raw = ctx.study.raw(name)
    window = float(p["hold_window"])
    depth: dict[str, list[float]] = {"open": [], "closed": []}
    hold: list[float] = []
    diverged = {"open": 0, "closed": 0}
    standing_cache: dict[tuple[float, float], float] = {}
    for ctrl in ("open", "closed"):
        m = values(metrics, S.CHASSIS_DROP, controller=ctrl, condition="")
        for trial, div in zip(m.trials, m.diverged):
            if div:
                diverged[ctrl] += 1
                continue
            run = select(raw, controller=ctrl, trial=int(trial)).sort_by(S.FRAME_INDEX)
            if run.num_rows == 0:
                raise ValueError(f"raw logs of {name!r} have no {ctrl}-loop run of trial {trial}, but its metrics do")
            final = (float(run[S.Q_DES[0]][-1].as_py()), float(run[S.Q_DES[1]][-1].as_py()))
            if final not in standing_cache:
                standing_cache[final] = standing_chassis_height(ctx.study.cfg["plant"], exp["plant"], final)
            z_last = float(run[S.CHASSIS[1]][-1].as_py())
            depth[ctrl].append(standing_cache[final] - z_last)
            if ctrl == "closed":
                hold.append(_hold_rmse(run, window))
    checks = []
    for ctrl, op, words in (("open", ">", "OL collapses"), ("closed", "<=", "CL holds")):
        d = np.asarray(depth[ctrl])
        lab = f"{words}: chassis end below the standing height"
        checks.append(Check(lab, _mean(d), op, drop, ctx.ci(_mean, [d]), "m", diverged[ctrl],
                            f"n={d.size}{_one(d.size)}; threshold: experiment.{name}.collapse_drop", ci_expected=d.size > 1)
                      if d.size else
                      _na(lab, f"every {ctrl}-loop run diverged ({diverged[ctrl]})", op, drop, "m"))
    h = np.asarray(hold)
    lab = f"CL keeps the posture: angle RMSE over the last {window:g} s"
    checks.append(Check(lab, _mean(h), "<=", float(p["hold_error"]), ctx.ci(_mean, [h]), "rad", diverged["closed"],
                        f"n={h.size}{_one(h.size)}", ci_expected=h.size > 1) if h.size else _na(lab, "no closed-loop run finished", "<=",
                                                          float(p["hold_error"])))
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


def _curves(table, row: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(trials, refinements, errors[trial, refinement]) of one (controller, map) row; NaN if diverged."""
    rows = select(table, controller=str(row[0]), map=str(row[1]))
    refs = np.asarray(sorted(set(rows[S.REFINEMENT].to_pylist())), dtype=int)
    trials = np.asarray(sorted(set(rows[S.TRIAL].to_pylist())), dtype=int)
    out = np.full((trials.size, refs.size), np.nan)
    ti = {t: i for i, t in enumerate(trials.tolist())}
    ri = {r: j for j, r in enumerate(refs.tolist())}
    for t, r, e, d in zip(*(rows[c].to_pylist() for c in (S.TRIAL, S.REFINEMENT, S.ERROR, S.DIVERGED))):
        out[ti[t], ri[r]] = math.nan if d or e is None else e
    return trials, refs, out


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


@register("learning_plateau", params=("experiment", "open_row", "closed_row", "plateau_fraction", "plateau_abs",
                                      "plateau_by"), published=_pub_learning)
def learning_plateau(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    table = ctx.study.metrics(p["experiment"])
    t_ol, r_ol, e_ol = _curves(table, p["open_row"])
    t_cl, r_cl, e_cl = _curves(table, p["closed_row"])
    if not (r_ol.size and r_cl.size) or not np.array_equal(r_ol, r_cl) or not np.array_equal(t_ol, t_cl):
        raise ValueError(f"rows {p['open_row']} and {p['closed_row']} of {p['experiment']!r} must run the same "
                         f"trials and refinements; got trials {t_ol.tolist()} / {t_cl.tolist()}, refinements "
                         f"{r_ol.tolist()} / {r_cl.tolist()}")
    ok = np.all(np.isfinite(e_ol), axis=1) & np.all(np.isfinite(e_cl), axis=1)
    n_div = int((~np.isfinite(e_ol)).sum() + (~np.isfinite(e_cl)).sum())
    a, b = e_ol[ok], e_cl[ok]
    refs = r_ol
    frac, floor = float(p["plateau_fraction"]), float(p["plateau_abs"])

    def plateau(m: np.ndarray) -> float:
        return plateau_refinement(m.mean(axis=0), refs, frac, floor)

    checks = []
    note = f"{int(ok.sum())} learners, refinements {refs[0]}..{refs[-1]}"
    if n_div:
        note += "; learners with a diverged run are left out"
    for words, m in (("OL", a), ("CL", b)):
        first, last = m[:, 0], m[:, -1]
        lab = f"{words} error falls: mean error at refinement {refs[0]} − at {refs[-1]}"
        checks.append(Check(lab, mean_diff(first, last), ">", 0.0, ctx.ci(mean_diff, [first, last]), "rad", n_div,
                            f"{_mean(first):.3g} → {_mean(last):.3g} rad")
                      if m.shape[0] else _na(lab, "no learner finished every refinement"))
    by = float(p["plateau_by"])
    lab = "CL plateaus early: refinement from which the CL mean error stays flat"
    value, value_ci = (plateau(b), ctx.ci(plateau, [b])) if b.shape[0] else (math.nan, None)
    if not b.shape[0]:
        cl_check = _na(lab, "no learner finished every refinement", "<=", by, "refinements")
    elif refs[-1] <= by:
        # Every plateau found in so short a run is "by plateau_by": the check could not fail.
        cl_check = _na(lab, f"the run has refinements up to {refs[-1]} only, so a plateau by {by:g} cannot be "
                            f"told from the end of the run (this run: {value:g})", "<=", by, "refinements")
    else:
        cl_check = Check(lab, value, "<=", by, value_ci, "refinements", n_div, note)
    checks.append(cl_check)
    lab = "feedback accelerates learning: OL plateau refinement − CL plateau refinement"
    checks.append(Check(lab, plateau(a) - plateau(b), ">", 0.0, ctx.ci(lambda x, y: plateau(x) - plateau(y), [a, b]),
                        "refinements", n_div, note) if b.shape[0] else _na(lab, "no learner finished", ">", 0.0,
                                                                          "refinements"))
    return Outcome(value, value_ci, "refinements",
                   "refinement from which the CL mean error stays flat", checks)


# ---------------------------------------------------------------- claim 6: switched maps


def _pub_pvalues(cfg: Mapping[str, Any], p: Mapping[str, Any]) -> str:
    stats = cfg.get("stats", {})
    labels = stats.get("labels", {}).get("controller", {})
    parts = [f"{labels.get(pr['a']['controller'], pr['a']['controller'])}: p = {float(pr['published_anova_p']):.4e}"
             for pr in stats.get("pairs", []) if pr.get("published_anova_p") is not None]
    return "published one-way ANOVA at the last refinement: " + "; ".join(parts) if parts else _pub_none(cfg, p)


@register("cl_map_better", params=("test", "cl_map"), published=_pub_pvalues)
def cl_map_better(ctx: Context, p: Mapping[str, Any]) -> Outcome:
    stats_cfg = ctx.study.cfg.get("stats") or {}
    table = ctx.study.stats()
    alpha = float(stats_cfg["alpha"])
    labels = stats_cfg.get("labels", {}).get("controller", {})
    cl_map = str(p["cl_map"])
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
        checks.append(Check(f"{who}: one-sided p of {p['test']}, the {cl_map} lower", one, "<", alpha / 2.0, None, "",
                            int(r[S.N_DROPPED]), why, ci_expected=False))
        adv.append(checks[-2])
        texts.append(f"{who}: {checks[-2].estimate:+.3g} rad"
                     + (f" [{ci[0]:+.3g}, {ci[1]:+.3g}]" if ci else "") + f", p = {r[S.P_VALUE]:.3g}")
    if not checks:
        raise ValueError(f"no statistics pair compares the {cl_map!r} map (report.claims.cl_map_better.cl_map) "
                         f"with another; pairs present: {sorted(set(table[S.PAIR_ID].to_pylist()))}")
    worst = _worst(adv)
    return Outcome(worst.estimate if worst else math.nan, worst.ci if worst else None, "rad",
                   "smallest advantage of the CL-refined map (error with the other map − with it)", checks,
                   value_text="; ".join(texts))


# ---------------------------------------------------------------- claim 7: delay


@register("delay_robust", params=("experiment", "max_delay", "margin"), published=_pub_sim_only)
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


@register("pi_sensitivity", params=("experiment", "exponent_range", "satisfactory_ratio"), published=_pub_none)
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
