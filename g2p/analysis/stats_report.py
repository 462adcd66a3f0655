"""Markdown of the statistics stage (reports/stats.md) and the stage itself (write_stats)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa

from g2p.analysis.bootstrap import METHOD
from g2p.analysis.stats import OK, OUTCOME_TEXT, pair_stats
from g2p.analysis.stats_settings import ANOVA, EFFECT_LABELS, TEST_LABELS, Settings, load_settings
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import provenance, read_meta, write_table, write_text
from g2p.config import ConfigError, config_hash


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


def published_lines(table: pa.Table, settings: Settings) -> list[str]:
    """This run's ANOVA p-value of each pair beside the published one (the authors' stored results)."""
    published = [p for p in settings.pairs if p.published_anova_p is not None]
    if not published:
        return []
    last = {r[S.PAIR_ID]: r for r in table.to_pylist() if r[S.LAST_REFINEMENT] and r[S.TEST] == ANOVA}
    lines = ["", "Published one-way ANOVA p-values (scipy f_oneway, last refinement; the authors' stored results, "
                 "which the paper's text attaches the other way round: see reports/report.md) beside this run's:", ""]
    for p in published:
        mine = last.get(p.id)
        here = _num(mine[S.P_VALUE], ".4e") if mine else "not computed"
        lines.append(f"- {settings.describe(p.a)} vs {settings.describe(p.b)}: published p = "
                     f"{p.published_anova_p:.4e}; this run p = {here}")
    return lines


def _wilcoxon_method(method: str) -> str:
    """How scipy.stats.wilcoxon computed p under stats.wilcoxon.method (its rule for "auto", scipy 1.15+)."""
    if method == "auto":
        return ("method=auto: the exact null distribution for n ≤ 50 without ties or zero differences, a "
                "permutation test for n ≤ 13 with them, else the normal approximation")
    return f"method={method}"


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
        f"{pct} {METHOD} bootstrap (scipy.stats.bootstrap, method='{METHOD}', {settings.n_boot} paired resamples of "
        f"the tasks, seed {settings.bootstrap_seed}; each task has its own learner, so one level; had some task run "
        "under several learners, the crossed learners × tasks bootstrap of g2p.analysis.bootstrap would be used). "
        "The ANOVA treats the two inputs as independent groups, as the paper did; the Wilcoxon "
        f"signed-rank (zero_method={settings.zero_method}, {_wilcoxon_method(settings.wilcoxon_method)}) and paired t "
        "tests use the pairing. Effect sizes: η² (ANOVA), matched-pairs rank-biserial r (Wilcoxon; positive: A above B), "
        f"Cohen's d_z = mean(A − B) / sd(A − B) (paired t). “p < α” uses α = {settings.alpha:g}. "
        f"“lower mean” names the input with the lower mean {settings.metric}: each pair's A and B are in its "
        "configured order (stats.pairs), so the same finding may read as a negative A − B in one pair and a "
        "positive one in another.", "",
        f"## Last refinement (r = {last_r})", "",
    ]
    lines += _table_lines(last, False, pct)
    lines += published_lines(table, settings)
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
    from g2p.analysis.tables import read_metrics

    metrics = read_metrics(metrics_path, settings.experiment)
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
