"""Beyond the paper: the study repeated over several root seeds, each claim restated across them.

`snakemake robustness` runs, for each seed of report.robustness.seeds, the study's metrics and
statistics with the user's overrides plus `seed=<s>` (babbling, maps and tasks all change). Each
seed's study is this same workflow loaded as a Snakemake module (`module_config`, prefix
`paths.robustness_root(s)`), so its jobs are jobs of the one DAG: scheduled, sharded and sent to
a cluster executor like the study's own (no Snakemake run inside a job). The config's own seed
is the study itself, not run twice. `write_seed_claims` evaluates every claim on one seed's
study (-> claims.parquet, CLAIMS_SCHEMA), and `write_robustness` restates each claim with its
verdict per seed, the across-seed mean of its value with a Student-t interval, and the range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from g2p import paths
from g2p.artifacts import schema as S
from g2p.artifacts.parquet import git_revision, provenance, read_meta, read_table, write_table, write_text
from g2p.config import MEMBER_KEY, config_hash
from g2p.report.build import ClaimResult, evaluate_claims, raw_inputs
from g2p.report.checks import FAIL, HOLDS, NA, NOT_EVALUATED, NOT_HOLD, PARTLY, PASS, POINT, format_value
from g2p.report.provenance import load_snapshot, stages
from g2p.report.settings import load_settings

# MEMBER_KEY (g2p.config): the Snakemake config key a seed's module carries (it loads no seed modules itself)
RULE_PREFIX = "robustness_seed_"  # a seed module's rules are named robustness_seed_<s>_<rule>


def seed_root(cfg: Mapping[str, Any], seed: int) -> str:
    """Where seed `seed`'s study lives: the study itself for the config's own seed, else its module's prefix."""
    return "." if int(seed) == int(cfg["seed"]) else paths.robustness_root(int(seed))


def module_seeds(cfg: Mapping[str, Any], seeds: Sequence[int]) -> list[int]:
    """The seeds that need a study of their own (all but the config's own seed)."""
    return [int(s) for s in seeds if int(s) != int(cfg["seed"])]


def module_name(seed: int) -> str:
    return f"{RULE_PREFIX}{int(seed)}"


def module_config(config: Mapping[str, Any], seed: int) -> dict:
    """The Snakemake config of seed `seed`'s module: the user's, with the root seed replaced."""
    return {**config, "overrides": seed_overrides(config.get("overrides", []), seed), MEMBER_KEY: True}


def seed_targets(cfg: Mapping[str, Any]) -> list[str]:
    """What the claims of one seed read (relative to its root): the config snapshot, every
    experiment's metrics, the statistics table, and the raw logs some claims read."""
    out = [paths.CONFIG_SNAPSHOT] + [paths.metrics(e) for e in sorted(cfg["experiment"])]
    stats = cfg.get("stats") or {}
    if stats.get("experiment") in cfg["experiment"]:
        out.append(paths.stats(stats["experiment"]))
    return out + [p for p in raw_inputs(cfg) if p not in out]


def seed_overrides(overrides: Sequence[str], seed: int) -> list[str]:
    """The user's overrides with the root seed replaced by `seed`."""
    keep = [str(o) for o in overrides if str(o).split("=", 1)[0].lstrip("+~") != "seed"]
    return keep + [f"seed={int(seed)}"]


def claims_to_table(results: Sequence[ClaimResult], seed: int) -> pa.Table:
    """CLAIMS_SCHEMA rows of one seed's claims."""
    rows = []
    for r in results:
        o = r.outcome
        statuses = [c.status for c in r.checks]
        ci = o.ci if o and o.ci else (math.nan, math.nan)
        rows.append({S.CLAIM_ID: r.id, S.CLAIM_TITLE: r.title, S.SEED: int(seed), S.VERDICT: r.verdict,
                     S.VALUE: float(o.value) if o else math.nan, S.CI_LOW: float(ci[0]), S.CI_HIGH: float(ci[1]),
                     S.UNITS: o.units if o else "", S.VALUE_LABEL: o.label if o else "",
                     S.N_CHECKS: len(statuses), S.N_PASS: statuses.count(PASS), S.N_POINT: statuses.count(POINT),
                     S.N_FAIL: statuses.count(FAIL), S.N_NA: statuses.count(NA), S.N_DIVERGED: r.n_diverged,
                     S.REASON: r.reason})
    return pa.Table.from_pylist(rows, schema=S.CLAIMS_SCHEMA)


def write_seed_claims(workdir: str | Path, seed: int, out: str | Path, *, overrides: Sequence[str] = (),
                      targets: Sequence[str] = ()) -> Path:
    """Evaluate every claim on the run in `workdir` (its data/config.yaml) and write its claims table,
    with the run's config hash, git revision, physics steps and summed job wall time as metadata."""
    workdir = Path(workdir)
    cfg = load_snapshot(workdir)
    if int(cfg["seed"]) != int(seed):
        raise RuntimeError(f"{str(workdir / 'data/config.yaml')!r} has seed {cfg['seed']}, expected {seed}")
    results = evaluate_claims(cfg, workdir)
    cost = stages(cfg, workdir)
    meta = provenance(config_hash(cfg), int(seed), {
        "overrides": list(overrides), "targets": list(targets), "git_revision": git_revision(),
        "physics_steps": sum(st.physics_steps or 0 for st in cost), "wall_s": round(sum(st.wall_s for st in cost), 3)})
    return write_table(claims_to_table(results, seed), out, meta)


def _across(verdicts: Sequence[str]) -> str:
    known = [v for v in verdicts if v != NOT_EVALUATED]
    if not known:
        return NOT_EVALUATED
    if all(v == HOLDS for v in known) and len(known) == len(verdicts):
        return HOLDS
    if all(v == NOT_HOLD for v in known) and len(known) == len(verdicts):
        return NOT_HOLD
    return PARTLY


def aggregate(tables: Sequence[pa.Table], level: float) -> list[dict[str, Any]]:
    """Per claim (first table's order): verdict per seed, across-seed verdict, value mean, t-interval, range."""
    if not tables:
        raise ValueError("aggregate needs at least one per-seed claims table")
    rows = [r for t in tables for r in t.to_pylist()]
    lacking = [c for c in S.CLAIMS_SCHEMA.names if c not in tables[0].column_names]
    if lacking:
        raise ValueError(f"claims table lacks columns {lacking}; it must follow CLAIMS_SCHEMA")
    seeds = sorted({int(r[S.SEED]) for r in rows})
    order = list(dict.fromkeys(r[S.CLAIM_ID] for r in tables[0].to_pylist()))
    out = []
    for cid in order:
        mine = {int(r[S.SEED]): r for r in rows if r[S.CLAIM_ID] == cid}
        missing = [s for s in seeds if s not in mine]
        if missing:
            raise ValueError(f"claim {cid!r} is missing from the claims tables of seeds {missing}; every seed must "
                             f"evaluate the same claims (rerun `snakemake robustness`)")
        v = np.asarray([mine[s][S.VALUE] for s in seeds], dtype=float)
        fin = v[np.isfinite(v)]
        mean = float(fin.mean()) if fin.size else math.nan
        ci = None
        if fin.size >= 2:
            from scipy import stats as sps  # lazily: the workflow's parse imports this module

            half = float(sps.t.ppf(0.5 + level / 2.0, fin.size - 1) * fin.std(ddof=1) / math.sqrt(fin.size))
            ci = (mean - half, mean + half)
        first = mine[seeds[0]]
        out.append({"claim_id": cid, "title": first[S.CLAIM_TITLE], "units": first[S.UNITS],
                    "value_label": first[S.VALUE_LABEL], "seeds": seeds,
                    "verdicts": [mine[s][S.VERDICT] for s in seeds], "verdict": _across([mine[s][S.VERDICT] for s in seeds]),
                    "mean": mean, "ci": ci, "min": float(fin.min()) if fin.size else math.nan,
                    "max": float(fin.max()) if fin.size else math.nan, "n_values": int(fin.size),
                    "diverged": int(sum(mine[s][S.N_DIVERGED] for s in seeds))})
    return out


def provenance_lines(claim_paths: Sequence[str | Path]) -> list[str]:
    """Per seed: the config hash, git revision, physics steps and summed job wall time of its run."""
    lines = ["", "## Provenance per seed", "",
             "| seed | claims table | config hash | git revision | physics steps | wall time, sum over jobs (s) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for p in claim_paths:
        m = read_meta(p)
        steps = int(m.get("g2p.physics_steps", 0))
        lines.append(f"| {m.get('g2p.seed', '?')} | `{p}` | `{m.get('g2p.config_hash', '')}` | "
                     f"`{m.get('g2p.git_revision', 'unknown')}` | {steps:,} | {float(m.get('g2p.wall_s', 'nan')):.1f} |")
    return lines


def render_robustness(agg: Sequence[Mapping[str, Any]], level: float, overrides: Sequence[str]) -> str:
    seeds = agg[0]["seeds"] if agg else []
    lines = ["# Robustness: every claim over several root seeds", "",
             f"The study's metrics and statistics were rerun for seeds {', '.join(map(str, seeds))} (babbling, maps "
             f"and tasks all drawn anew; overrides {list(overrides) or 'none'}), each in `data/robustness/seed_<s>` "
             "(the configured seed's study is the main study itself), "
             "and every claim of `reports/report.md` evaluated there with the same thresholds. Across seeds a claim "
             "holds when it holds for every seed, does not hold when it fails for every seed, and holds partly "
             f"otherwise. The interval is a {level * 100:g} % Student-t interval of the mean of the claim's value "
             "over seeds.", "",
             "| # | claim | verdict per seed | across seeds | value: mean [t interval] (range) | value | diverged runs |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for i, a in enumerate(agg, 1):
        per = ", ".join(f"{s}: {v}" for s, v in zip(a["seeds"], a["verdicts"]))
        if a["n_values"]:
            val = format_value(a["mean"], a["ci"], a["units"]) + f" ({a['min']:.3g}–{a['max']:.3g}; {a['n_values']} seeds)"
        else:
            val = "no value at any seed"
        lines.append(f"| {i} | {a['title']} (`{a['claim_id']}`) | {per} | **{a['verdict']}** | {val} | "
                     f"{a['value_label'] or '—'} | {a['diverged']} |")
    return "\n".join(lines) + "\n"


def write_robustness(cfg: Mapping[str, Any], claim_paths: Sequence[str | Path], out: str | Path,
                     overrides: Sequence[str] = ()) -> Path:
    """reports/robustness.md from the per-seed claims tables."""
    settings = load_settings(cfg)
    tables = [read_table(p) for p in claim_paths]
    text = render_robustness(aggregate(tables, settings.seeds_ci_level), settings.seeds_ci_level, overrides)
    text += "\n".join(provenance_lines(claim_paths)) + "\n"
    return write_text(text, out)
