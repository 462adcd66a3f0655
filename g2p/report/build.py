"""reports/report.md: the claims table, the side-by-side tables and the provenance, from the data.

`evaluate_claims(cfg, root)` runs every configured claim on the artifacts under `root`;
`render_report` turns the results into Markdown; `write_report` does both and writes the file
atomically. Nothing in the report is typed by hand: every number is read from data/metrics,
data/stats, data/runs, the config or the artifacts' metadata when the report is written.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from g2p import paths
from g2p.analysis.bootstrap import mean_diff
from g2p.analysis.population import group_rngs, per_map, percentile_of, population_summary
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import rebuild_command, write_text
from g2p.report import provenance
from g2p.report.checks import HOLDS, NOT_EVALUATED, NOT_HOLD, PARTLY, Check, format_value, tally, verdict
from g2p.report.claims import REGISTRY, SIDE_BY_SIDE, Context, Outcome, claim_rng, swapped_pvalues
from g2p.report.data import NotEvaluable, Study, Values, mean_sd, pair, values
from g2p.report.settings import Settings, load_settings

FIGURE_DIR = Path(paths.FIGURES)
# Where a published value falls among per-map means: the percentage of maps below it, ties half
# (scipy.stats.percentileofscore kind="mean").
PERCENTILE_KIND = "mean"
# Rules that are not stages of the study: the report itself and the robustness target (whose
# other seeds' studies keep their own benchmarks under data/robustness/seed_<s>, accounted for in
# reports/robustness.md).
NOT_STAGES = ("write_report", "seed_claims", "summarize_robustness")


@dataclass
class ClaimResult:
    """One row of the claims table."""

    id: str
    title: str
    paper: str
    published: str
    verdict: str
    outcome: Outcome | None
    reason: str = ""                          # why a claim was not evaluated
    figures: list[tuple[str, Path | None]] = field(default_factory=list)  # (name, png path or None)

    @property
    def checks(self) -> list[Check]:
        return self.outcome.checks if self.outcome else []

    @property
    def n_diverged(self) -> int:
        return sum(c.diverged for c in self.checks)


def evaluate_claims(cfg: Mapping[str, Any], root: str | Path, settings: Settings | None = None) -> list[ClaimResult]:
    """Every claim of report.claims, in order, on the artifacts under `root`."""
    settings = settings or load_settings(cfg)
    root = Path(root)
    study = Study(cfg, root)
    out = []
    for cc in settings.claims:
        spec = REGISTRY[cc.id]
        ctx = Context(study, settings.bootstrap, claim_rng(settings.bootstrap_seed, cc.id))
        figures = [(f, root / FIGURE_DIR / f"{f}.png") for f in cc.figures]
        figures = [(f, p if p.is_file() else None) for f, p in figures]
        published = spec.published(cfg, cc.params)
        try:
            outcome = spec.evaluate(ctx, cc.params)
        except NotEvaluable as exc:
            out.append(ClaimResult(cc.id, cc.title, cc.paper, published, NOT_EVALUATED, None, str(exc), figures))
            continue
        out.append(ClaimResult(cc.id, cc.title, cc.paper, published, verdict(outcome.checks), outcome, "", figures))
    return out


def raw_inputs(cfg: Mapping[str, Any], settings: Settings | None = None) -> list[str]:
    """Raw-log shards the configured claims read (relative paths), for the report rule's inputs."""
    settings = settings or load_settings(cfg)
    out: list[str] = []
    for cc in settings.claims:
        key = REGISTRY[cc.id].raw_key
        name = cc.params.get(key) if key else None
        if name and name in cfg.get("experiment", {}):
            from g2p.experiments.spec import source_shards

            own = Study(cfg, Path(".")).raw_paths(name)
            out += [str(p) for p in own if str(p) not in out]
            for i in range(len(own)):  # and the shards holding the runs it shares (g2p.artifacts.runs)
                for src, idx in source_shards(dict(cfg), name, i).items():
                    out += [p for p in (paths.run_shard(src, j) for j in idx) if p not in out]
    return out


def check_snapshot(params_cfg: Mapping[str, Any], snapshot: Mapping[str, Any]) -> None:
    """The job's config sections must equal data/config.yaml's (else the snapshot is stale)."""
    # task_modules is a job's only where its tasks need them (g2p.pipeline.stage_params): not compared
    stale = sorted(k for k, v in params_cfg.items() if k in snapshot and snapshot[k] != v and k != "task_modules")
    missing = sorted(k for k in params_cfg if k not in snapshot and k != "task_modules")
    if stale or missing:
        raise ValueError(f"data/config.yaml disagrees with this job's config in sections {stale + missing}: the "
                         f"snapshot is stale (edited by hand, or left by a run that ignored changed params, e.g. "
                         f"`--rerun-triggers mtime`). Rewrite it: {rebuild_command('config_snapshot')}")


def write_report_job(params_cfg: Mapping[str, Any], root: str | Path, out: str | Path) -> Path:
    """The report rule: read data/config.yaml at run time (it is not an input), check it, write."""
    snapshot = provenance.load_snapshot(Path(root))
    check_snapshot(params_cfg, snapshot)
    return write_report(snapshot, root, out)


# ---------------------------------------------------------------- Markdown


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ").strip()


def _verdict_md(v: str) -> str:
    return f"*{v}*" if v == NOT_EVALUATED else f"**{v}**"


def value_cell(r: ClaimResult) -> str:
    if r.outcome is None:
        return f"not evaluated: {r.reason}"
    o = r.outcome
    head = o.value_text or format_value(o.value, o.ci, o.units)
    return f"{head} — {o.label}"


def evidence_cell(r: ClaimResult) -> str:
    if r.outcome is None:
        return r.reason
    lines = [c.text() for c in r.outcome.checks] + list(r.outcome.notes)
    if r.n_diverged:
        lines.append(f"diverged runs: {r.n_diverged} (counted, left out of every mean)")
    return "<br>".join(_cell(x) for x in lines)


def figure_cell(r: ClaimResult, out_dir: Path) -> str:
    links = []
    for name, path in r.figures:
        if path is None:
            links.append(f"{name} (not made in this run)")
        else:
            rel = os.path.relpath(path, out_dir)
            pdf = Path(path).with_suffix(".pdf")
            links.append(f"[{name}]({rel})" + (f" ([pdf]({os.path.relpath(pdf, out_dir)}))" if pdf.is_file() else ""))
    return "<br>".join(links) if links else "no figure"


def claims_table(results: Sequence[ClaimResult], out_dir: Path) -> list[str]:
    lines = ["| # | claim | the paper | published | this simulation [CI] | verdict | evidence (checks) | figure |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for i, r in enumerate(results, 1):
        verdict_text = _verdict_md(r.verdict) + (f" ({tally(r.outcome.checks)})" if r.outcome is not None else "")
        cells = [str(i), f"{r.title} (`{r.id}`)", f"“{r.paper}”", r.published, value_cell(r), verdict_text,
                 evidence_cell(r), figure_cell(r, out_dir)]
        lines.append("| " + " | ".join(_cell(c) if j not in (6, 7) else c for j, c in enumerate(cells)) + " |")
    return lines


def _ms(x: np.ndarray, scale: float = 1.0) -> str:
    m, s = mean_sd(np.asarray(x) * scale)
    if not math.isfinite(m):
        return "n/a"
    return f"{m:.3g} ± {s:.2g}" if math.isfinite(s) else f"{m:.3g}"


def _pub_ms(pair_sd: Sequence[float], units: str) -> str:
    scale = math.pi / 180.0 if units == "deg" else 1.0
    m, s = (float(v) for v in pair_sd)
    tail = f" ({m:g} ± {s:g}°)" if units == "deg" else ""
    return f"{m * scale:.3g} ± {s * scale:.2g}{tail}"


def _pop_cells(table: pa.Table, settings: Settings) -> dict[str, str]:
    """Per controller: the population mean [interval] of its runs at the default condition, as
    summary.md has it (`population_summary`, the same generator per group)."""
    boot = settings.bootstrap
    rows = population_summary(table, boot.n_boot, boot.level, group_rngs(settings.bootstrap_seed)).to_pylist()
    out = {}
    for r in rows:
        if r["condition"] == "" and r["map"] == "main" and r["refinement"] == 0:
            ci = None if math.isnan(r["ci_low"]) else (r["ci_low"], r["ci_high"])
            out[r["controller"]] = "n/a" if math.isnan(r["mean"]) else format_value(r["mean"], ci, "")
    return out


def _placement(ctx: Context, value: float | None, v: Values) -> str:
    """Percentile of a published value among this run's per-map means, and whether it is central."""
    if value is None:
        return "not published"
    spread = per_map(v)
    if spread.n < 2:
        return f"{value:g} (one map: no population to place it in)"
    level = ctx.boot.level
    pct, (lo, hi), inside = percentile_of(float(value), spread.means, level, PERCENTILE_KIND)
    where = "inside" if inside else "outside"
    return f"{value:g}: percentile {pct:.0f} of {spread.n} per-map means, {where} their central {level * 100:g} % " \
           f"[{lo:.3g}, {hi:.3g}]"


def side_by_side(cfg: Mapping[str, Any], study: Study, settings: Settings) -> list[str]:
    """This run's population beside the published simulation and physical-system numbers (rad)."""
    ref = cfg.get("reference", {})
    phys = ref.get("physical", {})
    units = phys.get("units", "rad")
    sim = ref.get("simulation", {}).get("mean", {})
    ctx = Context(study, settings.bootstrap, claim_rng(settings.bootstrap_seed, SIDE_BY_SIDE))
    cache: dict[str, dict[str, str]] = {}  # one population summary per experiment, for both tables that show it

    def pop_cells(name: str) -> dict[str, str]:
        if name not in cache:
            cache[name] = _pop_cells(study.metrics(name), settings)
        return cache[name]

    lines = ["## Side by side with the published figures", "",
             "Errors in rad (the physical system's published degrees converted, the degrees in parentheses). "
             f"This run: the population mean over every map and task that finished, with its "
             f"{settings.bootstrap.level * 100:g} % crossed learners × tasks bootstrap interval (one level over "
             "tasks with a single map); diverged runs are counted and left out. The per-map spread is the sd of "
             "the per-map means (min..max). The published simulation means (the authors' 50-trial results) are "
             "placed among this run's per-map means: the percentage of maps whose mean is below the published "
             f"value (ties count half), and whether it lies inside the central {settings.bootstrap.level * 100:g} % "
             "of them (numpy quantiles).", "",
             "| task | this run OL | this run CL | per-map OL | per-map CL | maps × tasks (diverged) | published "
             "simulation OL | published simulation CL | physical OL | physical CL |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name in settings.side_by_side["tasks"]:
        try:
            table = study.metrics(name)
        except NotEvaluable:
            lines.append(f"| {name} | not in the config | | | | | | | | |")
            continue
        ol = values(table, controller="open", condition="")
        cl = values(table, controller="closed", condition="")
        n_div = ol.n_diverged + cl.n_diverged
        ps = [_placement(ctx, sim[c][name] if name in sim.get(c, {}) else None, v)
              for c, v in (("open", ol), ("closed", cl))]
        pp = [_pub_ms(phys["mean_sd"][c][name], units) if name in phys.get("mean_sd", {}).get(c, {})
              else "not published" for c in ("open", "closed")]
        cells = pop_cells(name)
        lines.append(f"| {name} | {cells.get('open', 'n/a')} | {cells.get('closed', 'n/a')} | {per_map(ol).text()} | "
                     f"{per_map(cl).text()} | {ol.n_learners} × {int(np.unique(ol.trials).size)} ({n_div}) | "
                     f"{ps[0]} | {ps[1]} | {pp[0]} | {pp[1]} |")
    lines += _inertia_table(cfg, study, ctx, pop_cells)
    lines += _period_table(cfg, study, settings, phys, units)
    lines += _refinement_table(cfg, study, settings)
    return lines


def inertia_twins(cfg: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(experiment on the default link inertia, its twin on another) pairs: evaluation experiments
    equal in task, task stream, task parameters, sweeps and plant but for `link_inertia`."""
    default = cfg.get("plant", {}).get("link_inertia")
    same = ("kind", "plant", "task", "task_stream", "task_params", "trial_sweep", "closed_sweep")
    exps = cfg.get("experiment", {})
    out = []
    for twin, e in sorted(exps.items(), key=lambda kv: kv[1].get("number", 0)):
        if e.get("kind") != "evaluation" or e.get("link_inertia", default) == default:
            continue
        base = [n for n, b in sorted(exps.items(), key=lambda kv: kv[1].get("number", 0))
                if b.get("link_inertia", default) == default and all(b.get(k) == e.get(k) for k in same)]
        if base:
            out.append((base[0], twin))
    return out


def _inertia_table(cfg: Mapping[str, Any], study: Study, ctx: Context,
                   pop_cells: Callable[[str], dict[str, str]]) -> list[str]:
    pairs = inertia_twins(cfg)
    if not pairs:
        return []
    default = cfg["plant"]["link_inertia"]
    lines = ["", "The published physics: link inertia (`plant.link_inertia`). Each pair below runs the same tasks "
                 f"on the default `{default}` inertia and on the twin experiment's, each with its own learners "
                 "babbled on that plant (same seed keys, so learner m of both is paired). The effect is the mean "
                 "paired difference twin − default over learners × tasks, with its crossed interval.", "",
             "| experiment (inertia) | OL [CI] | CL [CI] | per-map OL | per-map CL | effect on OL (twin − default) "
             "| effect on CL (twin − default) |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for base, twin in pairs:
        tables = {}
        for name in (base, twin):
            tables[name] = {c: values(study.metrics(name), controller=c, condition="") for c in ("open", "closed")}
        for name in (base, twin):
            inertia = cfg["experiment"][name].get("link_inertia", default)
            effect = ["—", "—"]
            if name == twin:
                effect = []
                for c in ("open", "closed"):
                    pr = pair(tables[twin][c], tables[base][c])
                    e = ctx.estimate(mean_diff, pr.learners, pr.trials, [pr.a, pr.b])
                    effect.append(f"{format_value(e.value, e.ci, 'rad', '+.3g')} ({pr.n} paired runs)" if pr.n
                                  else "no paired runs")
            t, cells = tables[name], pop_cells(name)
            lines.append(f"| {name} ({inertia}) | {cells.get('open', 'n/a')} | {cells.get('closed', 'n/a')} | "
                         f"{per_map(t['open']).text()} | {per_map(t['closed']).text()} | {effect[0]} | {effect[1]} |")
    return lines


def _period_table(cfg, study: Study, settings: Settings, phys: Mapping[str, Any], units: str) -> list[str]:
    name = settings.side_by_side["cycle_period"]
    cp = phys.get("cycle_period")
    if not cp:
        return []
    try:
        table = study.metrics(name)
    except NotEvaluable as exc:
        return ["", f"Error against cycle period: {exc}."]
    means = {}
    for c in ("open", "closed"):
        v = values(table, controller=c, condition="")
        f = v.finite()
        # Each period's mean over the maps that finished it; "diverged" when every map diverged.
        means[c] = {int(t): f.values[f.trials == t].mean() if (f.trials == t).any() else math.nan
                    for t in np.unique(v.trials)}
        n_maps = v.n_learners
    trials = np.asarray(sorted(means["open"]), dtype=int)
    period_of = dict(zip(table[S.TRIAL].to_pylist(), table[S.TASK_PERIOD].to_pylist()))  # compute_metrics' column
    periods = np.asarray([period_of[int(t)] for t in trials])
    scale = math.pi / 180.0 if units == "deg" else 1.0
    lines = ["", f"Error against cycle period (paper fig. 6): at each published period, this run's trial of the "
                 f"nearest period (its period shown; {trials.size} trials in this run), mean over {n_maps} map(s).",
             "", "| published period (s) | this run's period (s) | this run OL | this run CL | physical OL | physical CL |",
             "| --- | --- | --- | --- | --- | --- |"]
    for P, po, pc_ in zip(cp["period"], cp["open"], cp["closed"]):
        i = int(np.argmin(np.abs(periods - float(P))))
        o, c = (means[k].get(int(trials[i]), math.nan) for k in ("open", "closed"))
        o, c = ("diverged" if not math.isfinite(x) else f"{x:.3g}" for x in (o, c))
        deg = (lambda v: f"{v * scale:.3g} ({v:g}°)") if units == "deg" else (lambda v: f"{v:.3g}")
        lines.append(f"| {float(P):g} | {periods[i]:.3g} | {o} | {c} | {deg(float(po))} | {deg(float(pc_))} |")
    return lines


def _refinement_table(cfg, study: Study, settings: Settings) -> list[str]:
    out = []
    for name, rows in settings.published_simulation.items():
        try:
            table = study.metrics(name)
        except NotEvaluable as exc:
            out += ["", f"Refinement ({name}): {exc}."]
            continue
        refs = sorted(set(table[S.REFINEMENT].to_pylist()))
        out += ["", f"Learning from each experience ({name}, paper fig. 9): mean ± sd error at the first and the "
                    f"last refinement ({refs[0]} and {refs[-1]} in this run).", "",
                "| row | published first → last | this run first | this run last | n (diverged) |",
                "| --- | --- | --- | --- | --- |"]
        for _, spec in rows.items():
            ctrl, m = (str(v) for v in spec["row"])
            first = values(table, controller=ctrl, map=m, refinement=refs[0])
            last = values(table, controller=ctrl, map=m, refinement=refs[-1])
            out.append(f"| {ctrl} loop, {m} | {spec['first']:g} → {spec['last']:g} | {_ms(first.values[first.ok])} | "
                       f"{_ms(last.values[last.ok])} | {last.trials.size} ({first.n_diverged + last.n_diverged}) |")
    out += _pvalue_lines(cfg, study, settings)
    return out


def _pvalue_lines(cfg, study: Study, settings: Settings) -> list[str]:
    stats_cfg = cfg.get("stats") or {}
    try:
        table = study.stats()
    except NotEvaluable:
        return []
    labels = stats_cfg.get("labels", {})
    claim = next((c for c in settings.claims if c.id == "cl_map_better"), None)
    text_p = dict(claim.params.get("paper_text_p") or {}) if claim else {}
    lines = ["", "One-way ANOVA (scipy f_oneway) at the last refinement, the paper's test, beside the paired tests "
                 "(full table: [stats.md](stats.md)). Published p: the authors' stored results."]
    if claim and swapped_pvalues(cfg, claim.params):
        lines[-1] += (f" The paper's text says: “{claim.paper}”. The text swapped the two values (the authors' "
                      "stored results attach them the other way round: compare the two columns below), so each of "
                      "this run's p-values is compared with the stored value of its own pair.")
    lines += ["", "| comparison | published p | the paper's text | this run: ANOVA p | Wilcoxon p | paired t p "
                  "| n tasks (dropped) |", "| --- | --- | --- | --- | --- | --- | --- |"]
    rows = [r for r in table.to_pylist() if r[S.LAST_REFINEMENT]]
    for pr in stats_cfg.get("pairs", []):
        mine = {r[S.TEST]: r for r in rows if r[S.PAIR_ID] == pr["id"]}
        if not mine:
            continue

        def p(test: str, mine=mine) -> str:
            r = mine.get(test)
            return "not computed" if r is None or r[S.P_VALUE] is None or not math.isfinite(r[S.P_VALUE]) \
                else f"{r[S.P_VALUE]:.3e}"

        any_row = next(iter(mine.values()))
        pub = pr.get("published_anova_p")
        name = (f"{labels['controller'][pr['a']['controller']]} + {labels['map'][pr['a']['map']]} vs "
                f"{labels['controller'][pr['b']['controller']]} + {labels['map'][pr['b']['map']]}")
        said = f"{float(text_p[pr['id']]):.4e}" if pr["id"] in text_p else "—"
        lines.append(f"| {name} | {'not published' if pub is None else f'{float(pub):.4e}'} | {said} | "
                     f"{p('anova_f_oneway')} | "
                     f"{p('wilcoxon_signed_rank')} | {p('paired_t')} | {any_row[S.N_PAIRS]} ({any_row[S.N_DROPPED]}) |")
    return lines


def _learners(cfg: Mapping[str, Any]) -> int:
    return int(cfg.get("main_map", {}).get("learners", 1))


def _experiment_sizes(cfg: Mapping[str, Any]) -> str:
    parts = []
    for name, exp in sorted(cfg.get("experiment", {}).items(), key=lambda kv: kv[1].get("number", 0)):
        extra = f", {exp['refinements']} refinements" if exp.get("kind") == "refinement" else ""
        n = int(exp["trials"])
        parts.append(f"{exp.get('number', '?')}. {name} ({n} trial{'s' if n != 1 else ''}{extra})")
    return "; ".join(parts)


# What makes a study bigger or smaller than the protocol: a run that differs from the default config
# in any of these says so at the top of its report (the verdicts speak for the size that ran).
SIZE_KEYS = ("main_map.learners", "babbling.duration", "map.max_epochs")
EXPERIMENT_SIZE_KEYS = ("trials", "refinements", "babbling_durations", "closed_sweep", "trial_sweep")


def size_differences(cfg: Mapping[str, Any], default: Mapping[str, Any]) -> list[str]:
    """`key: this run's value (default: the default's)` for every size setting in which `cfg`
    differs from `default` (the config conf/ composes without overrides)."""
    def get(c: Any, dotted: str) -> Any:
        for part in dotted.split("."):
            c = c.get(part) if isinstance(c, Mapping) else None
        return c

    keys = list(SIZE_KEYS)
    for name in sorted(cfg.get("experiment", {})):
        keys += [f"experiment.{name}.{k}" for k in EXPERIMENT_SIZE_KEYS]
    return [f"`{k}` {get(cfg, k)!r} (default {get(default, k)!r})" for k in keys if get(cfg, k) != get(default, k)]


def _size_note(cfg: Mapping[str, Any]) -> list[str]:
    from g2p import config as g2p_config

    try:
        default = g2p_config.load()
    except g2p_config.ConfigError as exc:
        return [f"(This run's size could not be compared with the default config: {exc}.)", ""]
    diff = size_differences(cfg, default)
    if not diff:
        return []
    # The units a bootstrap resamples: the maps, an evaluation experiment's tasks (one task: none to
    # resample, its interval is over the maps), a refinement experiment's learners (its trials).
    units = [int(cfg["main_map"]["learners"])] + [
        int(e["trials"]) for e in cfg["experiment"].values() if e["kind"] == "refinement" or int(e["trials"]) > 1]
    few = min(units)
    small = (f" Some of its samples are as small as {few} unit{'s' if few != 1 else ''} (learners or tasks): a "
             f"bootstrap interval over so "
             f"few resamples the same few values, so it is narrower than the uncertainty it stands for; read these "
             f"verdicts as a check that every stage runs, not as evidence."
             if few < int(cfg["report"]["bootstrap"]["small_sample"]) else "")
    return ["**Not the default size.** This run differs from the config `conf/` composes without overrides (the "
            "published protocol) in " + "; ".join(diff) + ". Its numbers and verdicts speak for this smaller or "
            "different study, not for the published one." + small, ""]


def render_report(cfg: Mapping[str, Any], root: Path, results: Sequence[ClaimResult], settings: Settings,
                  out: Path) -> str:
    root = Path(root)
    out_dir = (root / out).parent if not Path(out).is_absolute() else Path(out).parent
    counts = {v: sum(r.verdict == v for r in results) for v in (HOLDS, PARTLY, NOT_HOLD, NOT_EVALUATED)}
    boot = settings.bootstrap
    lines = [
        "# Reproduction report: simple kinematic feedback in a tendon-driven leg (MuJoCo)", "",
        "Every number below was computed by `g2p.report` from this working directory's metrics "
        "(`data/metrics/`), statistics (`data/stats/`) and raw logs (`data/runs/`) when the report was written; "
        "thresholds are `conf/report/claims.yaml`.", "",
        f"Experiments in this run: {_experiment_sizes(cfg)}.", "",
        *_size_note(cfg),
        "## Claims", "",
        f"Verdicts: {counts[HOLDS]} hold, {counts[PARTLY]} partly, {counts[NOT_HOLD]} do not hold, "
        f"{counts[NOT_EVALUATED]} not evaluated. Beside each verdict, its checks by status (✓ passes, ≈ estimate "
        f"only, ✗ fails, – no data): a claim holds partly when a check fails or when one has no data.", "",
        *[f"- claim {i}, {r.title}: **{r.verdict}**" + (f" ({tally(r.outcome.checks)})" if r.outcome else "")
          for i, r in enumerate(results, 1)], "",
        f"Every estimate is a population estimate with a {boot.level * 100:g} % percentile bootstrap interval "
        f"({boot.n_boot} resamples, seed {settings.bootstrap_seed}). Evaluation experiments run every task under "
        f"each of {_learners(cfg)} independently babbled maps (learners × tasks, crossed): their intervals resample "
        "maps and tasks independently, one task draw shared by every resampled map (g2p.analysis.bootstrap."
        "crossed_bootstrap), and the per-map spread (sd of the per-map means, min..max) is given beside them. "
        "Refinement experiments give each task its own learner (nested): their intervals are one-level "
        "bootstraps over learners (scipy.stats.bootstrap, method='percentile'). Comparisons are paired by "
        "(map, task) where both inputs ran the same units. The switched-maps intervals and p-values are the "
        "statistics stage's. A check is ✓ when its estimate and whole interval "
        "are on the claimed side of its threshold, ≈ when only the estimate is (or diverged runs were left out "
        "of it), ✗ when the estimate is not, – when it has no data. A claim **holds** when every check is ✓, "
        "**does not hold** when every check is ✗, and holds **partly** otherwise.", "",
    ]
    lines += claims_table(results, out_dir)
    lines += [""] + side_by_side(cfg, Study(cfg, root), settings) + [""]
    lines += provenance.render(cfg, root, exclude=NOT_STAGES)
    return "\n".join(lines) + "\n"


def write_report(cfg: Mapping[str, Any], root: str | Path = ".", out: str | Path = "reports/report.md") -> Path:
    """Evaluate every claim on `root`'s artifacts and write the Markdown report (atomically)."""
    root = Path(root)
    settings = load_settings(cfg)
    results = evaluate_claims(cfg, root, settings)
    text = render_report(cfg, root, results, settings, Path(out))
    path = write_text(text, Path(out) if Path(out).is_absolute() else root / out)
    for r in results:
        print(f"{r.id}: {r.verdict}")
    return path

